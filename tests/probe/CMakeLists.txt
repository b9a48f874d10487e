polyelastic_test(probe SOURCES test_linear_response.cpp test_packing_moduli.cpp test_ti_probes.cpp DEPS polyelastic::probe)
