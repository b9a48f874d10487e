polyelastic_module(probe
  SOURCES linear_response.cpp packing_moduli.cpp ti_probes.cpp
  DEPS polyelastic::micro polyelastic::elasticity polyelastic::io)
