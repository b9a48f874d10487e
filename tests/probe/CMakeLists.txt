polyelastic_test(probe SOURCES test_linear_response.cpp DEPS polyelastic::probe)
