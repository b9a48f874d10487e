# Tests that run the built `polyelastic` executable (exit status and output).
polyelastic_test(app_emt SOURCES test_cmd_emt.cpp
  DEPS polyelastic::elasticity nlohmann_json::nlohmann_json)
target_compile_definitions(test_app_emt PRIVATE POLYELASTIC_EXE="$<TARGET_FILE:polyelastic>")
add_dependencies(test_app_emt polyelastic)
polyelastic_test(app_triaxial SOURCES test_cmd_triaxial.cpp DEPS polyelastic::model nlohmann_json::nlohmann_json)
target_compile_definitions(test_app_triaxial PRIVATE POLYELASTIC_EXE="$<TARGET_FILE:polyelastic>")
add_dependencies(test_app_triaxial polyelastic)
polyelastic_test(app_contact_normal SOURCES test_cmd_contact_normal.cpp DEPS nlohmann_json::nlohmann_json)
target_compile_definitions(test_app_contact_normal PRIVATE POLYELASTIC_EXE="$<TARGET_FILE:polyelastic>")
add_dependencies(test_app_contact_normal polyelastic)
polyelastic_test(app_preload SOURCES test_cmd_preload.cpp DEPS nlohmann_json::nlohmann_json)
target_compile_definitions(test_app_preload PRIVATE POLYELASTIC_EXE="$<TARGET_FILE:polyelastic>")
add_dependencies(test_app_preload polyelastic)
