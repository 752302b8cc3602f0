find_package(GTest REQUIRED)
find_package(ZLIB REQUIRED)  # the report test decodes the PNGs it checks (zlib1g-dev comes with libhdf5-dev)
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
gtest_discover_tests(integration_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS integration TIMEOUT 1800)

# make bench (not a test: speed is measured, never asserted).
add_executable(bench bench/bench.cpp)
target_link_libraries(bench PRIVATE engine_sim project_warnings)
set_target_properties(bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/bench)

# Bit-identity: fixed scenes (2D flume, baffle strip, 3 MPI ranks, a restart) must write the same
# bits as the stored reference digests (tests/regression/bit_identity.sh; skipped on another CPU).
add_test(NAME Regression.OutputsAreBitIdenticalToTheReference
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/regression/bit_identity.sh quick check $<TARGET_FILE:sph>
                 ${CMAKE_CURRENT_BINARY_DIR}/bit-identity)
set_tests_properties(Regression.OutputsAreBitIdenticalToTheReference PROPERTIES LABELS "integration;mpi"
                     SKIP_RETURN_CODE 77 TIMEOUT 900 PROCESSORS 2)

# The run folder in ParaView: a short run of the quick baffle strip, its view.py loaded by pvbatch
# under Xvfb, a picture saved and checked (skipped only when pvbatch or xvfb-run is missing).
add_test(NAME ParaView.ViewScriptShowsFlowAndStructures
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/integration/paraview_test.sh $<TARGET_FILE:sph> ${PROJECT_SOURCE_DIR}
                 ${CMAKE_CURRENT_BINARY_DIR}/paraview)
set_tests_properties(ParaView.ViewScriptShowsFlowAndStructures PROPERTIES LABELS integration SKIP_RETURN_CODE 77
                     TIMEOUT 300)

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

# The engine is launched as `mpirun -np R sph ...` (as study does); these check that the launch
# works here (rank 0 prints).
foreach(ranks 1 3)
  sph_mpi_command(launch ${ranks})
  add_test(NAME MpiLaunch.SphCheck_np${ranks}
           COMMAND ${launch} $<TARGET_FILE:sph> check ${PROJECT_SOURCE_DIR}/designs/scenes/hydrostatic-column.toml)
  set_tests_properties(MpiLaunch.SphCheck_np${ranks} PROPERTIES LABELS mpi
                       PASS_REGULAR_EXPRESSION "particles +400 material")
endforeach()

# study: its pure parts (unit) and the study binary against real sph runs of tiny scenes.
add_executable(study_unit_tests study/test_study_unit.cpp)
target_link_libraries(study_unit_tests PRIVATE study_core engine_io GTest::gtest_main project_warnings)
gtest_discover_tests(study_unit_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS "unit;study")
add_executable(study_cli_tests study/test_study_cli.cpp)
target_link_libraries(study_cli_tests PRIVATE study_core ZLIB::ZLIB GTest::gtest_main project_warnings)
target_compile_definitions(study_cli_tests PRIVATE SPH_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                           STUDY_BINARY="$<TARGET_FILE:study>" SPH_BINARY="$<TARGET_FILE:sph>"
                           STUDY_TEST_DIR="${CMAKE_CURRENT_BINARY_DIR}/study-cli")
add_dependencies(study_cli_tests study sph)
gtest_discover_tests(study_cli_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS "integration;study" TIMEOUT 300)
# study --launcher slurm against a real Slurm on localhost (skipped only if the daemons cannot start).
add_test(NAME StudySlurm.ArrayJobAndCollect
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/study/slurm_test.sh $<TARGET_FILE:study> ${PROJECT_SOURCE_DIR}
                 ${CMAKE_CURRENT_BINARY_DIR}/study-slurm)
set_tests_properties(StudySlurm.ArrayJobAndCollect PROPERTIES LABELS "integration;study;slurm" SKIP_RETURN_CODE 77
                     TIMEOUT 180 RUN_SERIAL TRUE)

# --- MPI suite: the same scenes on 1, 2, 3 and 4 ranks must agree.
add_executable(compare_runs mpi/compare_runs.cpp)
target_include_directories(compare_runs PRIVATE ${HDF5_C_INCLUDE_DIRS} ${HDF5_INCLUDE_DIRS})
target_link_libraries(compare_runs PRIVATE tomlplusplus::tomlplusplus ${HDF5_C_LIBRARIES} ${HDF5_LIBRARIES} MPI::MPI_CXX project_warnings)

# Runs: 200 steps of a 3D granular collapse on R ranks (one thread each); np0 is the serial
# engine without mpirun. Each comparison needs its run and the serial one (fixtures).
set(SPH_MPI_RUNS ${CMAKE_CURRENT_BINARY_DIR}/mpi-runs)
add_test(NAME MpiRun.Collapse3D_serial
         COMMAND ${CMAKE_COMMAND} -E env OMP_NUM_THREADS=1 $<TARGET_FILE:sph> run
                 ${CMAKE_CURRENT_SOURCE_DIR}/mpi/collapse-3d.toml --out ${SPH_MPI_RUNS}/collapse-np0 --quiet --overwrite)
set_tests_properties(MpiRun.Collapse3D_serial PROPERTIES LABELS mpi FIXTURES_SETUP collapse_np0 TIMEOUT 120)
foreach(ranks 1 2 3 4)
  sph_mpi_command(launch ${ranks})
  add_test(NAME MpiRun.Collapse3D_np${ranks}
           COMMAND ${CMAKE_COMMAND} -E env OMP_NUM_THREADS=1 ${launch} $<TARGET_FILE:sph> run
                   ${CMAKE_CURRENT_SOURCE_DIR}/mpi/collapse-3d.toml --out ${SPH_MPI_RUNS}/collapse-np${ranks} --quiet --overwrite)
  set_tests_properties(MpiRun.Collapse3D_np${ranks} PROPERTIES LABELS mpi FIXTURES_SETUP collapse_np${ranks}
                       TIMEOUT 180 PROCESSORS ${ranks})
  # Positions within 1e-8 m, summary within 1e-6 relative, count and mass identical at every
  # output (in practice the runs agree to the bit: the sums run in a rank-independent order).
  add_test(NAME Mpi.Collapse3DMatchesSerial_np${ranks}
           COMMAND $<TARGET_FILE:compare_runs> ${SPH_MPI_RUNS}/collapse-np0 ${SPH_MPI_RUNS}/collapse-np${ranks} 1e-8 1e-6)
  set_tests_properties(Mpi.Collapse3DMatchesSerial_np${ranks} PROPERTIES LABELS mpi
                       FIXTURES_REQUIRED "collapse_np0;collapse_np${ranks}")
endforeach()

# The decomposition itself (ORB, migration, halo completeness by brute force) at 1-4 ranks.
add_executable(mpi_tests mpi/test_decomposition.cpp)
target_link_libraries(mpi_tests PRIVATE engine_parallel engine_sim GTest::gtest project_warnings)
target_compile_definitions(mpi_tests PRIVATE SPH_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
foreach(ranks 1 2 3 4)
  sph_mpi_command(launch ${ranks})
  add_test(NAME Mpi.Decomposition_np${ranks} COMMAND ${launch} $<TARGET_FILE:mpi_tests>)
  set_tests_properties(Mpi.Decomposition_np${ranks} PROPERTIES LABELS mpi TIMEOUT 120 PROCESSORS ${ranks})
endforeach()

# make bench, MPI part (launched by the Makefile at 1 and 2 ranks; not a test).
add_executable(bench_mpi bench/bench_mpi.cpp)
target_link_libraries(bench_mpi PRIVATE engine_sim engine_parallel project_warnings)
set_target_properties(bench_mpi PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/bench)

# Rebalancing happens (the thrown block unbalances the boxes) and brings the imbalance under 10%.
# (At 3 ranks the initial cut of this lattice scene is 10.6%: docs/limitations.md, "Parallel start-up".)
foreach(ranks 3 4)
  add_test(NAME Mpi.RebalancesBelowTenPercent_np${ranks}
           COMMAND ${CMAKE_COMMAND} -DLOG=${SPH_MPI_RUNS}/collapse-np${ranks}/log.txt
                   -P ${CMAKE_CURRENT_SOURCE_DIR}/mpi/check_rebalance.cmake)
  set_tests_properties(Mpi.RebalancesBelowTenPercent_np${ranks} PROPERTIES LABELS mpi
                       FIXTURES_REQUIRED collapse_np${ranks})
endforeach()

# Periodic ends and open walls across rank boundaries (2D, 1 000 steps each): serial, 2 and 3
# ranks agree as the collapse does.
foreach(scene incline-periodic open-walls)
  add_test(NAME MpiRun.${scene}_serial
           COMMAND ${CMAKE_COMMAND} -E env OMP_NUM_THREADS=1 $<TARGET_FILE:sph> run
                   ${CMAKE_CURRENT_SOURCE_DIR}/mpi/${scene}.toml --out ${SPH_MPI_RUNS}/${scene}-np0 --quiet --overwrite)
  set_tests_properties(MpiRun.${scene}_serial PROPERTIES LABELS mpi FIXTURES_SETUP ${scene}_np0 TIMEOUT 120)
  foreach(ranks 2 3)
    sph_mpi_command(launch ${ranks})
    add_test(NAME MpiRun.${scene}_np${ranks}
             COMMAND ${CMAKE_COMMAND} -E env OMP_NUM_THREADS=1 ${launch} $<TARGET_FILE:sph> run
                     ${CMAKE_CURRENT_SOURCE_DIR}/mpi/${scene}.toml --out ${SPH_MPI_RUNS}/${scene}-np${ranks} --quiet --overwrite)
    set_tests_properties(MpiRun.${scene}_np${ranks} PROPERTIES LABELS mpi FIXTURES_SETUP ${scene}_np${ranks}
                         TIMEOUT 180 PROCESSORS ${ranks})
    add_test(NAME Mpi.${scene}MatchesSerial_np${ranks}
             COMMAND $<TARGET_FILE:compare_runs> ${SPH_MPI_RUNS}/${scene}-np0 ${SPH_MPI_RUNS}/${scene}-np${ranks} 1e-8 1e-6)
    set_tests_properties(Mpi.${scene}MatchesSerial_np${ranks} PROPERTIES LABELS mpi
                         FIXTURES_REQUIRED "${scene}_np0;${scene}_np${ranks}")
  endforeach()
endforeach()

# Hybrid: 2 ranks x 2 threads give the serial run's results too (passive OpenMP waits: four
# threads share two cores here).
sph_mpi_command(launch 2)
add_test(NAME MpiRun.Collapse3D_np2_threads2
         COMMAND ${CMAKE_COMMAND} -E env OMP_WAIT_POLICY=passive
                 ${launch} --bind-to none $<TARGET_FILE:sph> run ${CMAKE_CURRENT_SOURCE_DIR}/mpi/collapse-3d.toml
                 --out ${SPH_MPI_RUNS}/collapse-np2-t2 --threads 2 --quiet --overwrite)
set_tests_properties(MpiRun.Collapse3D_np2_threads2 PROPERTIES LABELS mpi FIXTURES_SETUP collapse_np2_t2
                     TIMEOUT 180 PROCESSORS 2)
add_test(NAME Mpi.Collapse3DHybridMatchesSerial_np2_threads2
         COMMAND $<TARGET_FILE:compare_runs> ${SPH_MPI_RUNS}/collapse-np0 ${SPH_MPI_RUNS}/collapse-np2-t2 1e-8 1e-6)
set_tests_properties(Mpi.Collapse3DHybridMatchesSerial_np2_threads2 PROPERTIES LABELS mpi
                     FIXTURES_REQUIRED "collapse_np0;collapse_np2_t2")

# [flume] scenes on many ranks: the same run-out and peak forces on 1 and 3 ranks. The dynamics agree to the bit (the neighbour sums run in key
# order) and the probes differ only by the order of their sums over ranks, so the comparison
# asserts much more: positions within 1e-8 m, every summary key (front, run-out, gauges, peak
# force of every structure and row from the lattice and from the boundary, peak pressures,
# flow-plane volumes and rates, energies) within 1e-9 relative, count and mass identical.
# - flume-baffles: the 3D strip at dx = 10 mm, a 0.005 m3 release and the three rows moved up
#   to 0.3-0.5 m (a 0.4 m container) so that rows 1 and 2 take their peak within 0.5 s
#   (2 min at one thread); the baffles 0.02 m thick and wide, 2 particles: without the contact
#   of structures (numerics.structure_contact) a particle of the pile behind row 1 reaches dx/2
#   into a baffle at 0.34 s and the watchdog stops the run (docs/theory/numerical-choices.md);
# - flume-check-dams in plane strain, 100 kg, a 1.5 m slope with the dams at 0.8 and 1.2 m, to
#   1.5 s: the front runs out past the toe and particles leave through the open end.
set(SPH_FLUME_SETS_flume-baffles
    container.volume=0.005 container.length=0.4 flume.length=0.8 flume.runout_length=0.3 baffles[0].distance=0.3
    baffles[1].distance=0.4 baffles[2].distance=0.5 gauges[0].distance=0.27
    flow_planes[0].distance=0.36 flow_planes[1].distance=0.52 run.end_time=0.5 run.snapshot_interval=0.1)
set(SPH_FLUME_POSITIVE_flume-baffles
    structure.row1.peak_force_n structure.row1.peak_force_boundary_n structure.row2.peak_force_n
    structure.row2.peak_force_boundary_n structure.row1.b2.peak_pressure_pa flow_plane.p1.volume_m3
    gauge.g1.front_velocity_mps front_position_m)
set(SPH_FLUME_SETS_flume-check-dams
    flume.length=1.5 flume.runout_length=0.4 check_dams[1].distance=1.2 flow_planes[1].distance=1.3
    run.end_time=1.5 run.snapshot_interval=0.25)
set(SPH_FLUME_POSITIVE_flume-check-dams
    structure.dam1.peak_force_n structure.dam1.peak_force_boundary_n structure.dam2.peak_force_n
    structure.dam2.peak_force_boundary_n flow_plane.p2.volume_m3 runout_m particles_removed)
foreach(scene flume-baffles flume-check-dams)
  set(sets --set run.stop_at_rest=false --set resolution.dx=0.01)
  foreach(kv IN LISTS SPH_FLUME_SETS_${scene})
    list(APPEND sets --set ${kv})
  endforeach()
  foreach(ranks 1 3)
    sph_mpi_command(launch ${ranks})
    add_test(NAME MpiRun.${scene}_np${ranks}
             COMMAND ${CMAKE_COMMAND} -E env OMP_NUM_THREADS=1 ${launch} $<TARGET_FILE:sph> run
                     ${PROJECT_SOURCE_DIR}/designs/scenes/${scene}.toml ${sets}
                     --out ${SPH_MPI_RUNS}/${scene}-np${ranks} --quiet --overwrite)
    set_tests_properties(MpiRun.${scene}_np${ranks} PROPERTIES LABELS mpi
                         FIXTURES_SETUP ${scene}_np${ranks} TIMEOUT 600 PROCESSORS ${ranks})
  endforeach()
  # The comparison means something only if the flow loaded the structures and passed the planes.
  add_test(NAME Mpi.${scene}LoadsItsStructures_np1
           COMMAND ${CMAKE_COMMAND} -DSUMMARY=${SPH_MPI_RUNS}/${scene}-np1/summary.toml
                   "-DPOSITIVE=${SPH_FLUME_POSITIVE_${scene}}" -P ${CMAKE_CURRENT_SOURCE_DIR}/mpi/check_summary_positive.cmake)
  set_tests_properties(Mpi.${scene}LoadsItsStructures_np1 PROPERTIES LABELS mpi FIXTURES_REQUIRED ${scene}_np1)
  add_test(NAME Mpi.${scene}3RanksMatch1Rank
           COMMAND $<TARGET_FILE:compare_runs> ${SPH_MPI_RUNS}/${scene}-np1 ${SPH_MPI_RUNS}/${scene}-np3 1e-8 1e-9)
  set_tests_properties(Mpi.${scene}3RanksMatch1Rank PROPERTIES LABELS mpi
                       FIXTURES_REQUIRED "${scene}_np1;${scene}_np3")
  # The flow carries the load downslope: the boxes are cut again, each time back below 10%.
  add_test(NAME Mpi.${scene}RebalancesBelowTenPercent_np3
           COMMAND ${CMAKE_COMMAND} -DLOG=${SPH_MPI_RUNS}/${scene}-np3/log.txt
                   -P ${CMAKE_CURRENT_SOURCE_DIR}/mpi/check_rebalance.cmake)
  set_tests_properties(Mpi.${scene}RebalancesBelowTenPercent_np3 PROPERTIES LABELS mpi
                       FIXTURES_REQUIRED ${scene}_np3)
endforeach()
# --- Checkpoint and restart. The 3D collapse on 1 rank writes checkpoint.h5 at half
# time (step 100 of 200); a copy of its folder continues from there on 2 ranks and must give
# the uninterrupted run's results. Asserted to: positions within
# 1e-12 m, summary and series within 1e-10 relative (measured: positions to the bit, summary
# 3.5e-15, the sums of probes over ranks).
sph_mpi_command(launch 1)
add_test(NAME MpiRun.Checkpointed_np1
         COMMAND ${CMAKE_COMMAND} -E env OMP_NUM_THREADS=1 ${launch} $<TARGET_FILE:sph> run
                 ${CMAKE_CURRENT_SOURCE_DIR}/mpi/collapse-3d.toml --set run.checkpoint_interval=0.01
                 --out ${SPH_MPI_RUNS}/checkpoint-np1 --quiet --overwrite)
set_tests_properties(MpiRun.Checkpointed_np1 PROPERTIES LABELS mpi FIXTURES_SETUP checkpoint_np1 TIMEOUT 120)
sph_mpi_command(launch 2)
add_test(NAME MpiRun.RestartHalfTime_np2
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/mpi/restart_test.sh restart ${SPH_MPI_RUNS}/checkpoint-np1
                 ${SPH_MPI_RUNS}/restart-np2 100 $<TARGET_FILE:sph> ${launch})
set_tests_properties(MpiRun.RestartHalfTime_np2 PROPERTIES LABELS mpi FIXTURES_REQUIRED checkpoint_np1
                     FIXTURES_SETUP restart_np2 TIMEOUT 180 PROCESSORS 2)
add_test(NAME Mpi.RestartMatchesUninterrupted_np2
         COMMAND $<TARGET_FILE:compare_runs> ${SPH_MPI_RUNS}/checkpoint-np1 ${SPH_MPI_RUNS}/restart-np2 1e-12 1e-10)
set_tests_properties(Mpi.RestartMatchesUninterrupted_np2 PROPERTIES LABELS mpi
                     FIXTURES_REQUIRED "checkpoint_np1;restart_np2")
# The same with removals: the 2D open-walls block on 1 rank has removed 36 of its particles by
# its last checkpoint (step 800 of 1 000) and 83 at the end; the restart on 2 ranks must count
# them once, not once per rank (it did: 119), with their mass and energy.
sph_mpi_command(launch 1)
add_test(NAME MpiRun.CheckpointedOpenWalls_np1
         COMMAND ${CMAKE_COMMAND} -E env OMP_NUM_THREADS=1 ${launch} $<TARGET_FILE:sph> run
                 ${CMAKE_CURRENT_SOURCE_DIR}/mpi/open-walls.toml --set run.checkpoint_interval=0.02
                 --out ${SPH_MPI_RUNS}/checkpoint-open-np1 --quiet --overwrite)
set_tests_properties(MpiRun.CheckpointedOpenWalls_np1 PROPERTIES LABELS mpi FIXTURES_SETUP checkpoint_open_np1
                     TIMEOUT 120)
sph_mpi_command(launch 2)
add_test(NAME MpiRun.RestartOpenWalls_np2
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/mpi/restart_test.sh restart ${SPH_MPI_RUNS}/checkpoint-open-np1
                 ${SPH_MPI_RUNS}/restart-open-np2 800 $<TARGET_FILE:sph> ${launch})
set_tests_properties(MpiRun.RestartOpenWalls_np2 PROPERTIES LABELS mpi FIXTURES_REQUIRED checkpoint_open_np1
                     FIXTURES_SETUP restart_open_np2 TIMEOUT 180 PROCESSORS 2)
add_test(NAME Mpi.RestartWithRemovalsMatchesUninterrupted_np2
         COMMAND $<TARGET_FILE:compare_runs> ${SPH_MPI_RUNS}/checkpoint-open-np1 ${SPH_MPI_RUNS}/restart-open-np2
                 1e-12 1e-10)
set_tests_properties(Mpi.RestartWithRemovalsMatchesUninterrupted_np2 PROPERTIES LABELS mpi
                     FIXTURES_REQUIRED "checkpoint_open_np1;restart_open_np2")
# Sleep across ranks and restarts (mpi/sleep-wake.toml: a resting layer falls asleep, and a
# block that hits it wakes it): 3 ranks match the serial run, and a restart on 2 ranks from a
# checkpoint written during the impact (t = 0.15 s) matches the uninterrupted serial run. The
# sleep state travels with the particles, the halo and the images; the fields a sleeping
# particle keeps are in the checkpoint.
set(SPH_SLEEP_SCENE ${CMAKE_CURRENT_SOURCE_DIR}/mpi/sleep-wake.toml)
add_test(NAME MpiRun.SleepWake_serial
         COMMAND ${CMAKE_COMMAND} -E env OMP_NUM_THREADS=1 $<TARGET_FILE:sph> run ${SPH_SLEEP_SCENE}
                 --out ${SPH_MPI_RUNS}/sleep-np0 --quiet --overwrite)
set_tests_properties(MpiRun.SleepWake_serial PROPERTIES LABELS mpi FIXTURES_SETUP sleep_np0 TIMEOUT 180)
sph_mpi_command(launch 3)
add_test(NAME MpiRun.SleepWake_np3
         COMMAND ${CMAKE_COMMAND} -E env OMP_NUM_THREADS=1 ${launch} $<TARGET_FILE:sph> run ${SPH_SLEEP_SCENE}
                 --out ${SPH_MPI_RUNS}/sleep-np3 --quiet --overwrite)
set_tests_properties(MpiRun.SleepWake_np3 PROPERTIES LABELS mpi FIXTURES_SETUP sleep_np3 TIMEOUT 300 PROCESSORS 3)
add_test(NAME Mpi.SleepWakeMatchesSerial_np3
         COMMAND $<TARGET_FILE:compare_runs> ${SPH_MPI_RUNS}/sleep-np0 ${SPH_MPI_RUNS}/sleep-np3 1e-8 1e-6)
set_tests_properties(Mpi.SleepWakeMatchesSerial_np3 PROPERTIES LABELS mpi FIXTURES_REQUIRED "sleep_np0;sleep_np3")
sph_mpi_command(launch 1)
add_test(NAME MpiRun.SleepCheckpointed_np1
         COMMAND ${CMAKE_COMMAND} -E env OMP_NUM_THREADS=1 ${launch} $<TARGET_FILE:sph> run ${SPH_SLEEP_SCENE}
                 --set run.end_time=0.16 --set run.checkpoint_interval=0.15
                 --out ${SPH_MPI_RUNS}/sleep-restart-np2 --quiet --overwrite)
set_tests_properties(MpiRun.SleepCheckpointed_np1 PROPERTIES LABELS mpi FIXTURES_SETUP sleep_checkpoint TIMEOUT 120)
sph_mpi_command(launch 2)
add_test(NAME MpiRun.SleepRestart_np2
         COMMAND ${CMAKE_COMMAND} -E env OMP_NUM_THREADS=1 ${launch} $<TARGET_FILE:sph> run
                 --restart ${SPH_MPI_RUNS}/sleep-restart-np2/checkpoint.h5 --set run.end_time=0.8 --quiet)
set_tests_properties(MpiRun.SleepRestart_np2 PROPERTIES LABELS mpi FIXTURES_REQUIRED sleep_checkpoint
                     FIXTURES_SETUP sleep_restart TIMEOUT 300 PROCESSORS 2)
add_test(NAME Mpi.SleepRestartMatchesUninterrupted_np2
         COMMAND $<TARGET_FILE:compare_runs> ${SPH_MPI_RUNS}/sleep-np0 ${SPH_MPI_RUNS}/sleep-restart-np2 1e-12 1e-10)
set_tests_properties(Mpi.SleepRestartMatchesUninterrupted_np2 PROPERTIES LABELS mpi
                     FIXTURES_REQUIRED "sleep_np0;sleep_restart")
# SIGTERM to one rank of a 2-rank run: both stop with a checkpoint (exit 4); the serial restart
# finishes the run, which must match the uninterrupted serial one as above.
add_test(NAME MpiRun.SigtermLeavesUsableCheckpoint_np2
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/mpi/restart_test.sh sigterm ${CMAKE_CURRENT_SOURCE_DIR}/mpi/collapse-3d.toml
                 ${SPH_MPI_RUNS}/sigterm-np2 $<TARGET_FILE:sph> ${launch})
set_tests_properties(MpiRun.SigtermLeavesUsableCheckpoint_np2 PROPERTIES LABELS mpi FIXTURES_SETUP sigterm_np2
                     TIMEOUT 180 PROCESSORS 2)
# kill -9 of a run (of rank 0, which writes series.h5, in a 2-rank run): series.h5 opens and
# holds whole samples, every dataset of one length.
add_test(NAME MpiRun.KillNineLeavesReadableSeries_serial
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/mpi/restart_test.sh kill9 ${CMAKE_CURRENT_SOURCE_DIR}/mpi/collapse-3d.toml
                 ${SPH_MPI_RUNS}/kill9-np0 $<TARGET_FILE:sph>)
set_tests_properties(MpiRun.KillNineLeavesReadableSeries_serial PROPERTIES LABELS mpi TIMEOUT 180)
add_test(NAME MpiRun.KillNineLeavesReadableSeries_np2
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/mpi/restart_test.sh kill9 ${CMAKE_CURRENT_SOURCE_DIR}/mpi/collapse-3d.toml
                 ${SPH_MPI_RUNS}/kill9-np2 $<TARGET_FILE:sph> ${launch})
set_tests_properties(MpiRun.KillNineLeavesReadableSeries_np2 PROPERTIES LABELS mpi TIMEOUT 180 PROCESSORS 2)
add_test(NAME Mpi.SigtermRestartMatchesUninterrupted
         COMMAND $<TARGET_FILE:compare_runs> ${SPH_MPI_RUNS}/collapse-np0 ${SPH_MPI_RUNS}/sigterm-np2 1e-12 1e-10)
set_tests_properties(Mpi.SigtermRestartMatchesUninterrupted PROPERTIES LABELS mpi
                     FIXTURES_REQUIRED "collapse_np0;sigterm_np2")

# --- Documentation. README.md stays short and every relative link of the Markdown files
# resolves; the quick commands of the tutorial (the ```sh blocks that start with `# quick`,
# docs/user/tutorial-baffles.md) run against the built sph and study in an empty folder.
add_test(NAME Docs.ReadmeIsShortAndEveryLinkResolves
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/docs/check_links.sh ${PROJECT_SOURCE_DIR})
set_tests_properties(Docs.ReadmeIsShortAndEveryLinkResolves PROPERTIES LABELS docs TIMEOUT 60)
add_test(NAME Docs.PublishedStudiesRegenerateToTheSameBytes
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/docs/validation_reports.sh ${PROJECT_SOURCE_DIR} $<TARGET_FILE:study>
                 ${CMAKE_CURRENT_BINARY_DIR}/validation-reports)
set_tests_properties(Docs.PublishedStudiesRegenerateToTheSameBytes PROPERTIES LABELS docs TIMEOUT 300)
add_test(NAME Docs.TutorialQuickCommandsRun
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/docs/tutorial_test.sh ${PROJECT_SOURCE_DIR} $<TARGET_FILE:sph>
                 $<TARGET_FILE:study> ${CMAKE_CURRENT_BINARY_DIR}/docs-tutorial)
set_tests_properties(Docs.TutorialQuickCommandsRun PROPERTIES LABELS "docs;integration" TIMEOUT 1200 PROCESSORS 2)

# docs/user/scenes.md is generated from the scene schema by `sph keys --markdown`: the committed
# file must equal the output.
add_test(NAME Docs.ScenesMdMatchesSchema
         COMMAND ${CMAKE_COMMAND} -DDOC=${PROJECT_SOURCE_DIR}/docs/user/scenes.md
                 "-DREGENERATE=regenerate it with build/engine/sph keys --markdown > docs/user/scenes.md"
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/docs/check_generated.cmake -- $<TARGET_FILE:sph> keys --markdown)
set_tests_properties(Docs.ScenesMdMatchesSchema PROPERTIES LABELS docs)
