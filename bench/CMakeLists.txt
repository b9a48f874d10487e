# Google Benchmark programs (Release builds); figures go to bench/RESULTS.md.
add_executable(bench_invert bench_invert.cpp)
target_link_libraries(bench_invert PRIVATE polyelastic::inverse benchmark::benchmark GSL::gsl polyelastic_warnings)
add_executable(bench_linear_response bench_linear_response.cpp)
target_link_libraries(bench_linear_response PRIVATE polyelastic::probe polyelastic::io benchmark::benchmark polyelastic_warnings)
# Sphero-polyhedron contact detection (geometry/polyhedron_contact.hpp).
add_executable(bench_polyhedron_contact bench_polyhedron_contact.cpp)
target_link_libraries(bench_polyhedron_contact PRIVATE polyelastic::geometry benchmark::benchmark polyelastic_warnings)
target_compile_definitions(bench_polyhedron_contact PRIVATE POLYELASTIC_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
# dem: peer comparison driver for bench/bench_vs_lammps.sh (plain executable).
add_executable(dem_scene dem_scene.cpp)
target_link_libraries(dem_scene PRIVATE polyelastic::dem polyelastic_warnings)
# dem, polyhedral scenes: throughput and narrow-phase share (bench/bench_poly_engine.sh).
add_executable(poly_engine_scene poly_engine_scene.cpp)
target_link_libraries(poly_engine_scene PRIVATE polyelastic::dem polyelastic_warnings)
# OpenMP: linear response 1 vs 2 threads (branch interop).
add_executable(bench_scaleout bench_scaleout.cpp)
target_link_libraries(bench_scaleout PRIVATE polyelastic::probe polyelastic::io benchmark::benchmark polyelastic_warnings)
# Branch farm: bench/support/packings.hpp (the packing list shared by bench_linear_response and
# bench_scaleout); bench_scaleout also times the engine and the neighbour build, 1 vs 2 threads.
target_include_directories(bench_linear_response PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_include_directories(bench_scaleout PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(bench_scaleout PRIVATE polyelastic::dem)
