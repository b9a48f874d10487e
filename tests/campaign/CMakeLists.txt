polyelastic_test(campaign
  SOURCES test_validate.cpp test_stability.cpp
  DEPS polyelastic::campaign polyelastic_fit_synthetic polyelastic::elasticity nlohmann_json::nlohmann_json)
# test_validate.cpp runs the real executable (fit, then validate).
add_dependencies(test_campaign polyelastic)
target_compile_definitions(test_campaign PRIVATE POLYELASTIC_EXE="$<TARGET_FILE:polyelastic>")
