add_executable(polyelastic
  polyelastic.cpp
  cmd_emt.cpp)
target_link_libraries(polyelastic PRIVATE
  polyelastic::elasticity
  polyelastic::model
  CLI11::CLI11
  polyelastic_warnings)
target_sources(polyelastic PRIVATE cmd_invert.cpp)
target_link_libraries(polyelastic PRIVATE polyelastic::inverse)
