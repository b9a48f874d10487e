polyelastic_test(dem
  SOURCES test_contact_law.cpp test_engine.cpp test_neighbor_list.cpp test_snapshot.cpp
          test_isotropic.cpp test_fire.cpp
  DEPS polyelastic::dem)
polyelastic_test(triaxial SOURCES test_triaxial.cpp DEPS polyelastic::dem)
# Polyhedral scenes of the engine (issue 5).
polyelastic_test(dem_polyhedra SOURCES test_polyhedra.cpp DEPS polyelastic::dem)
