polyelastic_module(fit
  SOURCES fit.cpp joint.cpp two_stage.cpp
  DEPS polyelastic::model Ceres::ceres nlohmann_json::nlohmann_json)
