# VTK XML writer (no VTK library): depends only on shapes and the contact network.
polyelastic_module(vis
  SOURCES vtk.cpp
  DEPS polyelastic::geometry polyelastic::micro polyelastic::common)
