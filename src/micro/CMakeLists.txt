polyelastic_module(micro
  SOURCES microstructure.cpp
  DEPS polyelastic::geometry)
