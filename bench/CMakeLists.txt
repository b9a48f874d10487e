# Google Benchmark programs (Release builds); figures go to bench/RESULTS.md.
add_executable(bench_invert bench_invert.cpp)
target_link_libraries(bench_invert PRIVATE polyelastic::inverse benchmark::benchmark GSL::gsl polyelastic_warnings)
add_executable(bench_linear_response bench_linear_response.cpp)
target_link_libraries(bench_linear_response PRIVATE polyelastic::probe polyelastic::io benchmark::benchmark polyelastic_warnings)
