polyelastic_test(vis SOURCES test_vtk.cpp
  DEPS polyelastic::vis polyelastic::io nlohmann_json::nlohmann_json)
