# OpenMP (linear response 1 vs 2 threads) and the MPI farming layer.
polyelastic_test(scaleout SOURCES test_threads.cpp test_farm.cpp DEPS polyelastic::probe polyelastic::io polyelastic::farm)
add_executable(farm_check farm_check.cpp)
target_link_libraries(farm_check PRIVATE polyelastic::farm polyelastic_warnings)
add_test(NAME farm_serial COMMAND farm_check ${CMAKE_CURRENT_BINARY_DIR}/farm-serial 7 1)
if(POLYELASTIC_MPI)
  find_package(MPI COMPONENTS CXX QUIET)
endif()
if(MPI_CXX_FOUND AND MPIEXEC_EXECUTABLE)
  # Two ranks on whatever cores there are; root allowed (CI containers run as root).
  add_test(NAME farm_mpi_2ranks
           COMMAND ${MPIEXEC_EXECUTABLE} --oversubscribe ${MPIEXEC_NUMPROC_FLAG} 2
                   $<TARGET_FILE:farm_check> ${CMAKE_CURRENT_BINARY_DIR}/farm-mpi 7 2)
  set_tests_properties(farm_mpi_2ranks PROPERTIES TIMEOUT 120
    ENVIRONMENT "OMPI_ALLOW_RUN_AS_ROOT=1;OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1;OMPI_MCA_rmaps_base_oversubscribe=1")
endif()
# Branch farm: calibrate --from-packings (LAMMPS dumps of data/packings), and
# calibrate farmed over 2 MPI ranks against the one-process campaign
# (calibrate_mpi.sh; skipped, with a message, without mpirun or an MPI build).
polyelastic_test(farm_campaign SOURCES test_from_packings.cpp DEPS polyelastic::campaign polyelastic::io)
if(MPI_CXX_FOUND AND MPIEXEC_EXECUTABLE)
  set(_farm_mpiexec ${MPIEXEC_EXECUTABLE})
else()
  set(_farm_mpiexec mpirun-absent-or-polyelastic-built-without-MPI)
endif()
add_test(NAME calibrate_mpi_2ranks
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/calibrate_mpi.sh $<TARGET_FILE:polyelastic> ${_farm_mpiexec})
set_tests_properties(calibrate_mpi_2ranks PROPERTIES TIMEOUT 900 SKIP_RETURN_CODE 77)
