polyelastic_module(inverse
  SOURCES inverse.cpp measurements.cpp output.cpp run.cpp trend.cpp
  DEPS polyelastic::model GSL::gsl nlohmann_json::nlohmann_json)
