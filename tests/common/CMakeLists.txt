polyelastic_test(common SOURCES test_csv.cpp DEPS polyelastic::common)
