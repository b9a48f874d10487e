polyelastic_test(geometry
  SOURCES test_periodic_cell.cpp test_convex_polyhedron.cpp test_polyhedron_contact.cpp
  DEPS polyelastic::geometry)
# Contacts fed to micro::analyze (micro depends on geometry, so a separate binary).
polyelastic_test(geometry_micro SOURCES test_polyhedron_points.cpp DEPS polyelastic::micro)
