polyelastic_test(elasticity SOURCES test_voigt.cpp DEPS polyelastic::elasticity)
