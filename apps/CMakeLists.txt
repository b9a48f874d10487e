# One executable; each subcommand lives in its own cmd_<name>.cpp and calls one
# library function (see commands.hpp).
add_executable(polyelastic
  polyelastic.cpp
  cmd_emt.cpp
  cmd_fit.cpp
  cmd_invert.cpp
  cmd_moduli.cpp
  cmd_simulate.cpp
  cmd_validate.cpp
  cmd_calibrate.cpp
  cmd_report.cpp
  cmd_export_vtk.cpp
  cmd_convert.cpp
  cmd_plot.cpp)
target_link_libraries(polyelastic PRIVATE
  polyelastic::elasticity
  polyelastic::model
  polyelastic::fit
  polyelastic::inverse
  polyelastic::probe
  polyelastic::dem
  polyelastic::campaign
  polyelastic::interop
  polyelastic::plot
  nlohmann_json::nlohmann_json
  CLI11::CLI11
  polyelastic_warnings)
