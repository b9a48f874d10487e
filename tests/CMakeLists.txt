include(GoogleTest)

# polyelastic_test(<name> SOURCES ... DEPS ...): one GoogleTest binary per module.
function(polyelastic_test name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS" ${ARGN})
  add_executable(test_${name} ${ARG_SOURCES})
  target_link_libraries(test_${name} PRIVATE ${ARG_DEPS} GTest::gtest_main polyelastic_warnings)
  target_compile_definitions(test_${name} PRIVATE
    POLYELASTIC_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  # tests/support: helpers shared by several test binaries (support/run_exe.hpp).
  target_include_directories(test_${name} PRIVATE ${PROJECT_SOURCE_DIR}/tests)
  gtest_discover_tests(test_${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
endfunction()

add_subdirectory(common)
add_subdirectory(elasticity)
add_subdirectory(model)
add_subdirectory(geometry)
add_subdirectory(micro)
add_subdirectory(apps)
add_subdirectory(inverse)

add_subdirectory(fit)
add_subdirectory(probe)
add_subdirectory(io)
add_subdirectory(campaign)
add_subdirectory(dem)
add_subdirectory(vis)
add_subdirectory(interop)
add_subdirectory(plot)
add_subdirectory(scaleout)
