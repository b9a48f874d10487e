add_library(polyelastic_fit_synthetic STATIC synthetic.cpp)
target_link_libraries(polyelastic_fit_synthetic PUBLIC polyelastic::model PRIVATE polyelastic_warnings)
polyelastic_test(fit
  SOURCES test_trajectory.cpp test_fit.cpp test_fit_statistics.cpp test_model_error.cpp
  DEPS polyelastic::fit polyelastic_fit_synthetic)
# Writes the shipped synthetic example trajectories of data/examples (see docs/formats.md).
add_executable(make_synthetic_trajectories make_synthetic_trajectories.cpp)
target_link_libraries(make_synthetic_trajectories PRIVATE polyelastic_fit_synthetic polyelastic_warnings)
target_compile_definitions(make_synthetic_trajectories PRIVATE
  POLYELASTIC_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
