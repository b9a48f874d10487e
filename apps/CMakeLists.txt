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
