# Modules in dependency order: each depends only on those above it.
add_subdirectory(common)
add_subdirectory(elasticity)
add_subdirectory(model)
add_subdirectory(geometry)
add_subdirectory(micro)
add_subdirectory(dem)
