# Packings between snapshots, LAMMPS files and VTK (export-vtk, convert, simulate --vtk/--from).
polyelastic_module(interop
  SOURCES packing_files.cpp export_vtk.cpp
  DEPS polyelastic::vis polyelastic::io polyelastic::dem)
