polyelastic_module(model
  SOURCES model.cpp calibration.cpp trajectory.cpp
  DEPS polyelastic::elasticity nlohmann_json::nlohmann_json)
