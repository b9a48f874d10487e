polyelastic_module(dem
  SOURCES engine.cpp neighbor_list.cpp servo.cpp protocol.cpp snapshot.cpp fire.cpp
  DEPS polyelastic::geometry polyelastic::micro)
# OpenMP is optional: the force and neighbour loops use it when found.
find_package(OpenMP QUIET)
if(OpenMP_CXX_FOUND)
  target_link_libraries(polyelastic_dem PUBLIC OpenMP::OpenMP_CXX)
endif()
# Triaxial protocol, dynamic strain probes and packing moduli (branch triaxial).
target_sources(polyelastic_dem PRIVATE triaxial.cpp strain_probe.cpp packing.cpp)
target_link_libraries(polyelastic_dem PUBLIC polyelastic::probe polyelastic::model)
target_sources(polyelastic_dem PRIVATE detection.cpp)
