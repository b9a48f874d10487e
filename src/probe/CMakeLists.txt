polyelastic_module(probe
  SOURCES linear_response.cpp packing_moduli.cpp
  DEPS polyelastic::micro polyelastic::elasticity polyelastic::io)
