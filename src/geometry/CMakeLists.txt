# Periodic cell (header only), convex polyhedra and sphero-polyhedron contacts.
polyelastic_module(geometry
  SOURCES convex_polyhedron.cpp polyhedron_contact.cpp
  DEPS polyelastic::common Eigen3::Eigen)
# Shipped shapes, for shape_by_name(); the CLI may pass another directory.
target_compile_definitions(polyelastic_geometry PRIVATE
  POLYELASTIC_SHAPE_DIR="${PROJECT_SOURCE_DIR}/data/shapes")
