find_package(Threads REQUIRED)
polyelastic_module(campaign
  SOURCES validate.cpp calibrate.cpp report.cpp stability.cpp
  DEPS polyelastic::inverse polyelastic::fit polyelastic::dem nlohmann_json::nlohmann_json Threads::Threads)
# Branch farm: MPI farming of the runs (farm) and --from-packings (interop readers).
target_link_libraries(polyelastic_campaign PUBLIC polyelastic::farm polyelastic::interop)
