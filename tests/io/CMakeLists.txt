polyelastic_test(io SOURCES test_lammps_dump.cpp DEPS polyelastic::io polyelastic::probe)
