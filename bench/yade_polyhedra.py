# YADE (Debian package yade 2023.02a, CGAL Polyhedra module) on the same scene
# as bench/poly_engine_scene: the particles of a polyelastic snapshot (shape,
# positions, orientations, periodic cell) as sharp YADE polyhedra, frictional
# volumetric law, NewtonIntegrator, STEPS steps timed.
#   yade -x -n bench/yade_polyhedra.py SNAPSHOT SHAPE_FILE STEPS
import sys, time
import numpy as np
from scipy.spatial import ConvexHull
from yade import polyhedra_utils

snap, shape_file, steps = sys.argv[1], sys.argv[2], int(sys.argv[3])
pts = np.array([[float(t) for t in l.split()[:3]] for l in open(shape_file)
                if l.strip() and not l.startswith('#')])
hull = ConvexHull(pts)
# centroid and volume of the solid (tetrahedra from an interior point)
c0 = pts.mean(axis=0)
vol, cen = 0.0, np.zeros(3)
for s in hull.simplices:
    a, b, c = pts[s]
    v = abs(np.dot(a - c0, np.cross(b - c0, c - c0))) / 6
    vol += v
    cen += v * (a + b + c + c0) / 4
cen /= vol
scale = (np.pi / 6 / vol) ** (1 / 3)  # equal-volume diameter 1
body = [(p - cen) * scale for p in pts]

lines = open(snap).read().split('\n')
k = 0
while not lines[k].startswith('cell'):
    k += 1
h = [float(t) for t in lines[k].split()[1:]]
while not lines[k].startswith('particles'):
    k += 1
n = int(lines[k].split()[1])
rows = [lines[k + 1 + i].split() for i in range(n)]

O.periodic = True
O.cell.hSize = Matrix3(*h)
mat = PolyhedraMat(young=1e7, poisson=0.3, density=1000, frictionAngle=0.29)
O.materials.append(mat)
for r in rows:
    b = polyhedra_utils.polyhedra(mat, v=[Vector3(*p) for p in body])
    b.state.pos = Vector3(float(r[2]), float(r[3]), float(r[4]))
    b.state.ori = Quaternion(float(r[17]), float(r[18]), float(r[19]), float(r[20]))
    O.bodies.append(b)
O.engines = [
    ForceResetter(),
    InsertionSortCollider([Bo1_Polyhedra_Aabb()], verletDist=0.05),
    InteractionLoop([Ig2_Polyhedra_Polyhedra_PolyhedraGeom()],
                    [Ip2_PolyhedraMat_PolyhedraMat_PolyhedraPhys()],
                    [Law2_PolyhedraGeom_PolyhedraPhys_Volumetric()]),
    NewtonIntegrator(damping=0.3),
]
O.dt = 0.2 * polyhedra_utils.PWaveTimeStep()
O.run(5, True)
t0, c0 = time.time(), time.process_time()
O.run(steps, True)
dt, dc = time.time() - t0, time.process_time() - c0
nint = sum(1 for i in O.interactions if i.isReal)
# CPU time of the process as well: the machine is shared, wall time overstates the cost.
print("yade polyhedra N=%d steps=%d: %.3f s wall, %.3f s CPU, %d real interactions, particle-steps/s %.4g, "
      "particle-steps/s (CPU) %.4g" % (n, steps, dt, dc, nint, n * steps / dt, n * steps / dc))
