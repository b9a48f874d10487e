polyelastic_test(campaign
  SOURCES test_validate.cpp test_stability.cpp test_calibrate.cpp test_stability_dem.cpp
  DEPS polyelastic::campaign polyelastic_fit_synthetic polyelastic::elasticity nlohmann_json::nlohmann_json)
# test_validate.cpp and test_calibrate.cpp run the real executable.
add_dependencies(test_campaign polyelastic)
target_compile_definitions(test_campaign PRIVATE POLYELASTIC_EXE="$<TARGET_FILE:polyelastic>")
# A tiny campaign killed for real (SIGINT, SIGTERM, SIGKILL at several moments)
# and resumed must give the uninterrupted campaign's trajectories and calibration.
add_test(NAME campaign.kill_resume
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/kill_resume.sh $<TARGET_FILE:polyelastic>)
set_tests_properties(campaign.kill_resume PROPERTIES TIMEOUT 300)
