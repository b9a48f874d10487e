# Google Benchmark programs (Release builds); figures go to bench/RESULTS.md.
# dem: peer comparison driver for bench/bench_vs_lammps.sh (plain executable).
add_executable(dem_scene dem_scene.cpp)
target_link_libraries(dem_scene PRIVATE polyelastic::dem polyelastic_warnings)
