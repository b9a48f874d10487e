polyelastic_test(elasticity SOURCES test_voigt.cpp test_emt.cpp DEPS polyelastic::elasticity)
