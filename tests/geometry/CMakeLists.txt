polyelastic_test(geometry SOURCES test_periodic_cell.cpp DEPS polyelastic::geometry)
