polyelastic_module(probe
  SOURCES linear_response.cpp
  DEPS polyelastic::micro polyelastic::elasticity)
