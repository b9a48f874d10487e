polyelastic_module(io
  SOURCES lammps_dump.cpp
  DEPS polyelastic::micro)
# Writing LAMMPS dumps and data files (branch interop).
target_sources(polyelastic_io PRIVATE lammps_write.cpp)
