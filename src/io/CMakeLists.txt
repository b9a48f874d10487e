polyelastic_module(io
  SOURCES lammps_dump.cpp
  DEPS polyelastic::micro)
