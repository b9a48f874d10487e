# Farming independent runs over MPI ranks (optional: built without MPI it is
# one serial rank). POLYELASTIC_MPI=OFF forces the serial build.
option(POLYELASTIC_MPI "Use MPI for campaign farming when found" ON)
polyelastic_module(farm
  SOURCES farm.cpp
  DEPS polyelastic::common)
if(POLYELASTIC_MPI)
  find_package(MPI COMPONENTS CXX QUIET)
endif()
if(MPI_CXX_FOUND)
  target_link_libraries(polyelastic_farm PUBLIC MPI::MPI_CXX)
  target_compile_definitions(polyelastic_farm PRIVATE POLYELASTIC_HAVE_MPI=1)
  message(STATUS "farm: MPI found (${MPI_CXX_LIBRARY_VERSION_STRING})")
else()
  message(STATUS "farm: MPI not found or disabled: serial farming only")
endif()
