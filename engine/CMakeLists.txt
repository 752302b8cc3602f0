# Numerical core: header-only templates, no I/O and no MPI.
add_library(engine_core INTERFACE)
add_library(sph::core ALIAS engine_core)
target_include_directories(engine_core INTERFACE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(engine_core INTERFACE Eigen3::Eigen OpenMP::OpenMP_CXX)

# Scene files: parsing, validation, --set overrides, resolved.toml.
add_library(engine_scene STATIC scene/schema.cpp scene/validation.cpp scene/overrides.cpp
                                scene/writer.cpp)
add_library(sph::scene ALIAS engine_scene)
target_include_directories(engine_scene PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(engine_scene PUBLIC tomlplusplus::tomlplusplus fmt::fmt PRIVATE project_warnings)

# I/O layer: the only code that touches HDF5.
add_library(engine_io STATIC io/hdf5.cpp io/series.cpp io/snapshots.cpp io/summary.cpp
                             io/checkpoint.cpp io/boundary.cpp io/view_script.cpp)
add_library(sph::io ALIAS engine_io)
target_include_directories(engine_io PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_include_directories(engine_io PRIVATE ${HDF5_C_INCLUDE_DIRS} ${HDF5_INCLUDE_DIRS})
target_link_libraries(engine_io PUBLIC fmt::fmt PRIVATE ${HDF5_C_LIBRARIES} ${HDF5_LIBRARIES} MPI::MPI_CXX project_warnings)

# Parallel layer: the only code that calls MPI (the communicator); ORB, halo and migration
# are headers over its interface.
add_library(engine_parallel STATIC parallel/mpi_communicator.cpp)
add_library(sph::parallel ALIAS engine_parallel)
target_include_directories(engine_parallel PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(engine_parallel PUBLIC engine_core fmt::fmt PRIVATE MPI::MPI_CXX project_warnings)

# Simulation driver: scene -> particles and boundaries, time loop, probes.
add_library(engine_sim STATIC sim/simulation.cpp sim/checkpoint.cpp geometry/tank.cpp geometry/flume.cpp)
add_library(sph::sim ALIAS engine_sim)
target_include_directories(engine_sim PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(engine_sim PUBLIC engine_core engine_scene engine_io engine_parallel fmt::fmt PRIVATE project_warnings)

# sph --version: the project's version and `git describe`, refreshed at every build.
add_custom_target(sph_version
  COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${PROJECT_SOURCE_DIR} -DVERSION=${PROJECT_VERSION}
          -DOUT=${CMAKE_CURRENT_BINARY_DIR}/generated/sph_version.hpp -P ${CMAKE_CURRENT_SOURCE_DIR}/app/version.cmake
  BYPRODUCTS ${CMAKE_CURRENT_BINARY_DIR}/generated/sph_version.hpp VERBATIM)
add_executable(sph app/main.cpp)
add_dependencies(sph sph_version)
target_include_directories(sph PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/generated)
target_link_libraries(sph PRIVATE engine_sim engine_parallel CLI11::CLI11 project_warnings)
