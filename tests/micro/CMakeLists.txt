polyelastic_test(micro SOURCES test_microstructure.cpp DEPS polyelastic::micro)
