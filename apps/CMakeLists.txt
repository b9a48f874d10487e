add_executable(polyelastic
  polyelastic.cpp
  cmd_emt.cpp
  cmd_simulate.cpp)
target_link_libraries(polyelastic PRIVATE
  polyelastic::elasticity
  polyelastic::model
  polyelastic::dem
  nlohmann_json::nlohmann_json
  CLI11::CLI11
  polyelastic_warnings)
target_sources(polyelastic PRIVATE cmd_invert.cpp)
target_link_libraries(polyelastic PRIVATE polyelastic::inverse)
# fit: trajectories -> calibration (polyelastic::fit)
target_sources(polyelastic PRIVATE cmd_fit.cpp)
target_link_libraries(polyelastic PRIVATE polyelastic::fit)
target_sources(polyelastic PRIVATE cmd_moduli.cpp)
target_link_libraries(polyelastic PRIVATE polyelastic::probe nlohmann_json::nlohmann_json)
