# Reads VTK XML PolyData files with VTK's own reader (python3-vtk9) and prints
# one JSON object per file: counts, every point/cell data array, the points,
# and the cells' point ids. Used by tests/vis to check polyelastic's writer.
import json
import sys

from vtkmodules.vtkIOXML import vtkXMLPolyDataReader


def values(a):
    # Without numpy (not a dependency): component by component.
    nc = a.GetNumberOfComponents()
    return [a.GetComponent(t, c) for t in range(a.GetNumberOfTuples()) for c in range(nc)]


def arrays(data):
    out = {}
    for k in range(data.GetNumberOfArrays()):
        a = data.GetArray(k)
        out[a.GetName()] = {"components": a.GetNumberOfComponents(),
                            "type": a.GetDataTypeAsString(),
                            "type_size": a.GetDataTypeSize(),
                            "values": values(a)}
    return out


def cells(array):
    conn = [int(v) for v in values(array.GetConnectivityArray())]
    off = [int(v) for v in values(array.GetOffsetsArray())]
    return [conn[off[k]:off[k + 1]] for k in range(len(off) - 1)]


result = {}
for path in sys.argv[1:]:
    r = vtkXMLPolyDataReader()
    r.SetFileName(path)
    r.Update()
    if r.GetErrorCode() != 0:
        print(json.dumps({"error": path}))
        sys.exit(1)
    pd = r.GetOutput()
    pts = pd.GetPoints()
    result[path] = {
        "points": values(pts.GetData()) if pts else [],
        "n_points": pd.GetNumberOfPoints(),
        "n_cells": pd.GetNumberOfCells(),
        "n_verts": pd.GetNumberOfVerts(),
        "n_lines": pd.GetNumberOfLines(),
        "n_polys": pd.GetNumberOfPolys(),
        "point_data": arrays(pd.GetPointData()),
        "cell_data": arrays(pd.GetCellData()),
        "field_data": arrays(pd.GetFieldData()),
        "lines": cells(pd.GetLines()),
        "polys": cells(pd.GetPolys()),
    }
print(json.dumps(result))
