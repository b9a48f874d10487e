polyelastic_test(inverse
  SOURCES test_inverse.cpp test_measurements.cpp test_cli.cpp test_lab.cpp test_model_error.cpp
  DEPS polyelastic::inverse GSL::gsl)
# test_cli.cpp runs the real executable.
add_dependencies(test_inverse polyelastic)
target_compile_definitions(test_inverse PRIVATE POLYELASTIC_EXE="$<TARGET_FILE:polyelastic>")
