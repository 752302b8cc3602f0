find_package(GTest REQUIRED)
include(GoogleTest)

# Unit tests of the numerical core and of the scene/I-O layers.
file(GLOB UNIT_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/unit/*.cpp)
add_executable(unit_tests ${UNIT_SOURCES})
target_link_libraries(unit_tests PRIVATE engine_sim GTest::gtest_main project_warnings)
target_include_directories(unit_tests PRIVATE ${HDF5_C_INCLUDE_DIRS} ${HDF5_INCLUDE_DIRS})
target_link_libraries(unit_tests PRIVATE ${HDF5_C_LIBRARIES} ${HDF5_LIBRARIES})
# The parallel HDF5 build's hdf5.h includes mpi.h (test_io.cpp reads files back with it).
target_link_libraries(unit_tests PRIVATE MPI::MPI_CXX)
target_compile_definitions(unit_tests PRIVATE SPH_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                           SPH_BINARY="$<TARGET_FILE:sph>")
add_dependencies(unit_tests sph)
gtest_discover_tests(unit_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS unit)

# Physical validation: small real scenes run in-process through the simulation library.
file(GLOB INTEGRATION_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/integration/*.cpp)
add_executable(integration_tests ${INTEGRATION_SOURCES})
target_link_libraries(integration_tests PRIVATE engine_sim GTest::gtest_main project_warnings)
target_compile_definitions(integration_tests PRIVATE SPH_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                           SPH_BINARY="$<TARGET_FILE:sph>")
target_include_directories(integration_tests PRIVATE ${HDF5_C_INCLUDE_DIRS} ${HDF5_INCLUDE_DIRS})
target_link_libraries(integration_tests PRIVATE ${HDF5_C_LIBRARIES} ${HDF5_LIBRARIES} MPI::MPI_CXX)
add_dependencies(integration_tests sph)
gtest_discover_tests(integration_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS integration TIMEOUT 900)

# make bench (not a test: speed is measured, never asserted).
add_executable(bench bench/bench.cpp)
target_link_libraries(bench PRIVATE engine_sim project_warnings)
set_target_properties(bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/bench)

# MPI launch harness. Open MPI refuses to run as root without --allow-run-as-root, and more
# ranks than cores need --oversubscribe; tests (and later the MPI suite) get both from here.
execute_process(COMMAND id -u OUTPUT_VARIABLE SPH_UID OUTPUT_STRIP_TRAILING_WHITESPACE)
cmake_host_system_information(RESULT SPH_CORES QUERY NUMBER_OF_PHYSICAL_CORES)
function(sph_mpi_command out ranks)
  set(cmd ${MPIEXEC_EXECUTABLE} ${MPIEXEC_NUMPROC_FLAG} ${ranks})
  if(SPH_UID STREQUAL "0")
    list(APPEND cmd --allow-run-as-root)
  endif()
  if(ranks GREATER SPH_CORES)
    list(APPEND cmd --oversubscribe)
  endif()
  set(${out} ${cmd} PARENT_SCOPE)
endfunction()

# The engine is launched as `mpirun -np R sph ...` (DESIGN.md). Until it is MPI-parallel
# (issue 5) each rank runs the whole scene; these check that the launch works here.
foreach(ranks 1 3)
  sph_mpi_command(launch ${ranks})
  add_test(NAME MpiLaunch.SphCheck_np${ranks}
           COMMAND ${launch} $<TARGET_FILE:sph> check ${PROJECT_SOURCE_DIR}/designs/scenes/hydrostatic-column.toml)
  set_tests_properties(MpiLaunch.SphCheck_np${ranks} PROPERTIES LABELS mpi
                       PASS_REGULAR_EXPRESSION "particles +400 material")
endforeach()

# study: its pure parts (unit) and the study binary against real sph runs of tiny scenes.
add_executable(study_unit_tests study/test_study_unit.cpp)
target_link_libraries(study_unit_tests PRIVATE study_core GTest::gtest_main project_warnings)
gtest_discover_tests(study_unit_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS "unit;study")
add_executable(study_cli_tests study/test_study_cli.cpp)
target_link_libraries(study_cli_tests PRIVATE study_core GTest::gtest_main project_warnings)
target_compile_definitions(study_cli_tests PRIVATE SPH_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                           STUDY_BINARY="$<TARGET_FILE:study>" STUDY_TEST_DIR="${CMAKE_CURRENT_BINARY_DIR}/study-cli")
add_dependencies(study_cli_tests study sph)
gtest_discover_tests(study_cli_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS "integration;study" TIMEOUT 300)
# study --launcher slurm against a real Slurm on localhost (skipped only if the daemons cannot start).
add_test(NAME StudySlurm.ArrayJobAndCollect
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/study/slurm_test.sh $<TARGET_FILE:study> ${PROJECT_SOURCE_DIR}
                 ${CMAKE_CURRENT_BINARY_DIR}/study-slurm)
set_tests_properties(StudySlurm.ArrayJobAndCollect PROPERTIES LABELS "integration;study;slurm" SKIP_RETURN_CODE 77
                     TIMEOUT 180 RUN_SERIAL TRUE)
