polyelastic_module(campaign
  SOURCES validate.cpp
  DEPS polyelastic::inverse polyelastic::fit nlohmann_json::nlohmann_json)
