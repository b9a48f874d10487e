polyelastic_test(plot SOURCES test_plot.cpp DEPS polyelastic::plot)
target_compile_definitions(test_plot PRIVATE POLYELASTIC_EXE="$<TARGET_FILE:polyelastic>")
add_dependencies(test_plot polyelastic)
