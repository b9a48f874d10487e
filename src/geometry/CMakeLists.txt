# Header-only so far (periodic_cell.hpp); shapes and polyhedra add sources here.
add_library(polyelastic_geometry INTERFACE)
add_library(polyelastic::geometry ALIAS polyelastic_geometry)
target_include_directories(polyelastic_geometry INTERFACE ${PROJECT_SOURCE_DIR}/include)
target_link_libraries(polyelastic_geometry INTERFACE polyelastic::common Eigen3::Eigen)
