cmake_minimum_required(VERSION 3.20)
project(polyelastic VERSION 0.1.0 LANGUAGES CXX)

# One executable, one static library per module (see ARCHITECTURE.md). Every
# dependency is a Debian package found with find_package; nothing is vendored
# or downloaded at configure time.
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(POLYELASTIC_BUILD_TESTS "Build the GoogleTest suite" ON)
option(POLYELASTIC_BUILD_BENCH "Build the Google Benchmark programs" ON)
option(POLYELASTIC_NATIVE "Compile with -march=native (benchmarks on this machine only)" OFF)

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(Ceres REQUIRED)
find_package(GSL REQUIRED)
find_package(CLI11 CONFIG REQUIRED)
find_package(nlohmann_json 3.2 REQUIRED)

# Warnings are on and kept clean for every project target.
add_library(polyelastic_warnings INTERFACE)
target_compile_options(polyelastic_warnings INTERFACE -Wall -Wextra -Wpedantic -Wshadow -Wnon-virtual-dtor)
if(POLYELASTIC_NATIVE)
  target_compile_options(polyelastic_warnings INTERFACE -march=native)
endif()

# polyelastic_module(<name> SOURCES ... DEPS ...): a static library for one module,
# aliased polyelastic::<name>, with the public headers in include/.
function(polyelastic_module name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS" ${ARGN})
  add_library(polyelastic_${name} STATIC ${ARG_SOURCES})
  add_library(polyelastic::${name} ALIAS polyelastic_${name})
  target_include_directories(polyelastic_${name} PUBLIC ${PROJECT_SOURCE_DIR}/include)
  target_link_libraries(polyelastic_${name} PUBLIC ${ARG_DEPS} PRIVATE polyelastic_warnings)
endfunction()

add_subdirectory(src)
add_subdirectory(apps)

if(POLYELASTIC_BUILD_TESTS)
  find_package(GTest REQUIRED)
  enable_testing()
  add_subdirectory(tests)
endif()

if(POLYELASTIC_BUILD_BENCH)
  find_package(benchmark QUIET)
  if(benchmark_FOUND)
    add_subdirectory(bench)
  else()
    message(STATUS "Google Benchmark not found: bench/ is not built")
  endif()
endif()
