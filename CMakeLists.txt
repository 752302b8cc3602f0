cmake_minimum_required(VERSION 3.25)
project(sph_debris LANGUAGES C CXX VERSION 0.1.0)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo)
endif()
set(CMAKE_CXX_FLAGS_RELWITHDEBINFO "-O2 -g -DNDEBUG")
set(CMAKE_CXX_FLAGS_RELEASE "-O3 -DNDEBUG")
option(SPH_NATIVE "optimise for this machine's CPU (-march=native)" ON)
if(SPH_NATIVE)
  add_compile_options(-march=native)
endif()
# sqrt without the errno branch, so that the pair loop's kernel evaluation vectorises
# (the numerical core never reads errno; results are unchanged).
add_compile_options(-fno-math-errno)

add_library(project_warnings INTERFACE)
target_compile_options(project_warnings INTERFACE -Wall -Wextra)
# GCC 12 at -O3 reports false positives inside libstdc++ (PR 105329, -Wrestrict) and inside
# Eigen's AVX-512 paths (-Wmaybe-uninitialized); neither points at our code.
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
  target_compile_options(project_warnings INTERFACE -Wno-restrict -Wno-maybe-uninitialized)
endif()

find_package(OpenMP REQUIRED)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(fmt REQUIRED)
find_package(tomlplusplus REQUIRED)
find_package(CLI11 CONFIG REQUIRED)
set(HDF5_PREFER_PARALLEL ON)
find_package(HDF5 REQUIRED COMPONENTS C)
find_package(MPI REQUIRED COMPONENTS CXX)
find_package(SQLite3 REQUIRED)

enable_testing()
add_subdirectory(engine)
add_subdirectory(study)
add_subdirectory(tests)
