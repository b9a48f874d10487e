polyelastic_module(probe
  SOURCES linear_response.cpp packing_moduli.cpp ti_probes.cpp
  DEPS polyelastic::micro polyelastic::elasticity polyelastic::io)
# OpenMP (optional): the six conjugate-gradient solves run in parallel (branch interop).
find_package(OpenMP QUIET)
if(OpenMP_CXX_FOUND)
  target_link_libraries(polyelastic_probe PUBLIC OpenMP::OpenMP_CXX)
endif()
