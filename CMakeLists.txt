cmake_minimum_required(VERSION 3.25)
project(rcvs VERSION 0.1.0 LANGUAGES CXX)

# RCVS: robust controller synthesis for vision-based spacecraft guidance and control.
# One library (rcvs::rcvs, made of one static library per stage, linked strictly forward along
# the data flow of the pipeline) and one CLI, `rcvs`.

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(RCVS_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
# ON, OFF or AUTO (ON when the package is found, looked for again at every configure): the
# first run installs only what the CLI needs (scripts/install-deps.sh --run), and scripts/test.sh
# then installs GTest, Google Benchmark and pybind11 and reconfigures the same tree with ON.
set(RCVS_BUILD_TESTS AUTO CACHE STRING "Build the test suite: ON, OFF or AUTO (when GTest is found)")
set(RCVS_BUILD_BENCH AUTO CACHE STRING "Build the benchmarks: ON, OFF or AUTO (when Google Benchmark is found)")
# MPI (Open MPI on Debian) distributes `rcvs sweep` cases and `rcvs verify` runs over ranks
# (docs/sweep.md); OFF builds and runs everything else as one process.
option(RCVS_WITH_MPI "Distribute sweeps and verification over MPI ranks" ON)

# ccache, when the machine has it, makes rebuilds in a second work tree (or after a clean) cheap.
option(RCVS_USE_CCACHE "Compile through ccache when it is installed" ON)
find_program(RCVS_CCACHE ccache)
if(RCVS_USE_CCACHE AND RCVS_CCACHE)
  set(CMAKE_CXX_COMPILER_LAUNCHER ${RCVS_CCACHE})
endif()

# Unity build: each target's sources compiled as combined batches (of up to 8 files for the tests,
# one batch per stage library and for the CLI: RCVS_LIBRARY_UNITY_BATCH_SIZE below).  The headers
# (Eigen, nlohmann-json, CLI11, spdlog) are then parsed, and their inline functions optimised and
# emitted, once per batch instead of once per file: the CLI built from scratch in 215 s instead of
# 422 s at -j 2 (README § Building by hand).  Files with their own compile flags (the SDPA backend) are
# compiled alone by CMake; a file-local helper must not share its name with one in another file
# of the same target (the compiler says "redefinition" if it does).
option(RCVS_UNITY_BUILD "Compile each target's sources in combined batches (faster from scratch)" ON)
set(CMAKE_UNITY_BUILD ${RCVS_UNITY_BUILD})
# The stage libraries and the CLI are compiled as one batch each (0 = no limit): their files share
# most of their Eigen instantiations, which a second batch of the same target instantiates and
# optimises again (funnel's 14 files: 71 CPU-s as one batch against 70 + 35 as two, README
# § Building by hand).  Editing one file then recompiles its whole library; the tests keep batches
# of 8.
set(RCVS_LIBRARY_UNITY_BATCH_SIZE 0 CACHE STRING "Unity batch size of the stage libraries and the CLI (0: one batch each)")
# Cold code: the CLI's flag parsing, the stage orchestration, the report and the sweep driver run
# for seconds of a run, so they are optimised at -O1, which compiles them in 71 % of -O3's CPU time
# (README § Building by hand).  Only in Release (the sanitizer preset is -O1 already); the same
# floats, since neither level contracts or reorders floating-point operations.
set(RCVS_COLD_STAGES pipeline report sweep CACHE STRING "Stage libraries compiled at -O1 in Release (with the CLI)")

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "" FORCE)
endif()

add_compile_options(-Wall -Wextra -Wpedantic)
if(RCVS_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=all)
  add_link_options(-fsanitize=address,undefined)
endif()

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(nlohmann_json 3 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(spdlog REQUIRED)
find_package(Threads REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(TOMLPP REQUIRED IMPORTED_TARGET tomlplusplus)
if(RCVS_WITH_MPI)
  set(MPI_CXX_SKIP_MPICXX ON)  # the C API only (the C++ bindings are deprecated)
  find_package(MPI REQUIRED COMPONENTS CXX)
  find_program(RCVS_MPIEXEC NAMES mpirun mpiexec REQUIRED)
endif()

# Stages in data-flow order. A stage may link only to stages listed before it, and the synthesis
# (errormodel, sdp, funnel) never to the image stages render and perception: the camera model it
# shares with them is the stage `camera`, right above core (tests/core/layering_test.cc).
set(RCVS_STAGES core camera dynamics guidance render perception errormodel sdp funnel verify report pipeline sweep)

# The Python module `rcvs` (python/, docs/python.md), built for Debian's /usr/bin/python3: another
# interpreter earlier on PATH may lack numpy, so the interpreter is pinned unless given.
if(NOT DEFINED Python_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python_EXECUTABLE /usr/bin/python3)
endif()
set(RCVS_WITH_PYTHON AUTO CACHE STRING
    "Build the Python module rcvs: ON, OFF or AUTO (when pybind11 and Python are found)")

# rcvs_resolve_auto(OUT OPTION FOUND WHAT): OUT is ON or OFF; OPTION = ON without the package
# (FOUND false) is an error naming WHAT.
function(rcvs_resolve_auto out option found what)
  string(TOUPPER "${${option}}" value)
  if(value STREQUAL "AUTO")
    set(result "${${found}}")
  elseif(${option})
    if(NOT ${found})
      message(FATAL_ERROR "${option} is ON but ${what} was not found (scripts/install-deps.sh installs it)")
    endif()
    set(result ON)
  else()
    set(result OFF)
  endif()
  if(result)
    set(${out} ON PARENT_SCOPE)
  else()
    set(${out} OFF PARENT_SCOPE)
  endif()
endfunction()

find_package(Python 3.9 COMPONENTS Interpreter Development.Module)
if(Python_FOUND)
  find_package(pybind11 2.10 CONFIG QUIET)
endif()
if(Python_FOUND AND pybind11_FOUND)
  set(rcvs_python_found ON)
else()
  set(rcvs_python_found OFF)
endif()
rcvs_resolve_auto(rcvs_with_python RCVS_WITH_PYTHON rcvs_python_found "pybind11 (Debian pybind11-dev) or Python")
find_package(GTest QUIET)
rcvs_resolve_auto(rcvs_build_tests RCVS_BUILD_TESTS GTest_FOUND "GTest (Debian libgtest-dev, libgmock-dev)")
find_package(benchmark QUIET)
rcvs_resolve_auto(rcvs_build_bench RCVS_BUILD_BENCH benchmark_FOUND "Google Benchmark (Debian libbenchmark-dev)")
message(STATUS "rcvs: tests ${rcvs_build_tests}, benchmarks ${rcvs_build_bench}, Python module ${rcvs_with_python}")

add_subdirectory(src)
add_subdirectory(app)
if(rcvs_with_python)
  add_subdirectory(python)
endif()

if(rcvs_build_tests)
  enable_testing()
  include(GoogleTest)
  add_subdirectory(tests)
endif()
if(rcvs_build_bench)
  add_subdirectory(bench)
endif()

# The exported controller's evaluator needs nothing but the standard library: the example is
# built without any of the project's libraries to prove it.
add_executable(gain_schedule_example examples/gain_schedule_example.cc)
target_include_directories(gain_schedule_example PRIVATE ${PROJECT_SOURCE_DIR}/include)
