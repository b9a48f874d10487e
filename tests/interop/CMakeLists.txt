# LAMMPS round trip (needs /usr/bin/lmp; skipped without) and the export-vtk /
# convert / simulate --vtk --from commands through the executable.
polyelastic_test(interop SOURCES test_lammps_roundtrip.cpp test_cli.cpp
  DEPS polyelastic::interop nlohmann_json::nlohmann_json)
target_compile_definitions(test_interop PRIVATE POLYELASTIC_EXE="$<TARGET_FILE:polyelastic>")
add_dependencies(test_interop polyelastic)
