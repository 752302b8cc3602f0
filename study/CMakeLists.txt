# study: the design-study orchestrator. It links the engine's scene parser (to resolve and
# canonicalise scenes for case ids), never its physics; runs go through `mpirun sph`.
add_library(study_core STATIC
  src/keys.cpp src/rules.cpp src/design.cpp src/case_id.cpp src/store.cpp src/engine_lock.cpp src/runner.cpp
  src/study.cpp src/report.cpp src/series.cpp src/pictures.cpp)
add_library(study::core ALIAS study_core)
target_include_directories(study_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_include_directories(study_core PRIVATE ${HDF5_C_INCLUDE_DIRS} ${HDF5_INCLUDE_DIRS})
target_link_libraries(study_core PUBLIC engine_scene tomlplusplus::tomlplusplus fmt::fmt SQLite::SQLite3
                      PRIVATE ${HDF5_C_LIBRARIES} ${HDF5_LIBRARIES} MPI::MPI_CXX project_warnings)
target_compile_definitions(study_core PRIVATE STUDY_GNUPLOT="gnuplot")

add_executable(study src/main.cpp)
target_link_libraries(study PRIVATE study_core CLI11::CLI11 project_warnings)
target_compile_definitions(study PRIVATE STUDY_SPH_BINARY="$<TARGET_FILE:sph>"
                           STUDY_MPIRUN="${MPIEXEC_EXECUTABLE}" STUDY_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_dependencies(study sph)
