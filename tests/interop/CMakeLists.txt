# LAMMPS round trip (needs /usr/bin/lmp; skipped without) and the export-vtk /
# convert / simulate --vtk --from commands through the executable.
polyelastic_test(interop SOURCES test_lammps_roundtrip.cpp test_cli.cpp
  DEPS polyelastic::interop nlohmann_json::nlohmann_json)
target_compile_definitions(test_interop PRIVATE POLYELASTIC_EXE="$<TARGET_FILE:polyelastic>")
add_dependencies(test_interop polyelastic)
# simulate isotropic stopped by a real SIGINT and resumed with --resume.
add_test(NAME interop.isotropic_resume
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/isotropic_resume.sh $<TARGET_FILE:polyelastic>)
set_tests_properties(interop.isotropic_resume PROPERTIES TIMEOUT 120)
# simulate triaxial stopped by a real SIGINT while loading, then resumed.
add_test(NAME interop.triaxial_interrupt
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/triaxial_interrupt.sh $<TARGET_FILE:polyelastic>)
set_tests_properties(interop.triaxial_interrupt PROPERTIES TIMEOUT 120)
