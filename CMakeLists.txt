cmake_minimum_required(VERSION 3.18)
project(slflc VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release)
endif()

if(DEFINED SKBUILD)
  set(SLFLC_PYTHON_DEFAULT ON)
else()
  set(SLFLC_PYTHON_DEFAULT OFF)
endif()
option(SLFLC_BUILD_PYTHON "Build the nanobind extension" ${SLFLC_PYTHON_DEFAULT})
option(SLFLC_BUILD_TESTS "Build the GoogleTest suite" OFF)
option(SLFLC_BUILD_BENCH "Build the C++ benchmarks" OFF)

# The control core: header-only, standard library only.
add_library(slflc_core INTERFACE)
add_library(slflc::core ALIAS slflc_core)
target_include_directories(slflc_core INTERFACE
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/cpp/include>)

# Plants, disturbances, sensors and closed loops.
add_library(slflc_sim INTERFACE)
add_library(slflc::sim ALIAS slflc_sim)
target_include_directories(slflc_sim INTERFACE
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/cpp/sim/include>)
find_package(Threads REQUIRED)  # simulate_many()'s pool
target_link_libraries(slflc_sim INTERFACE slflc_core Threads::Threads)
# Flags that change no result: math functions set no errno (nothing reads it), no code sets or
# tests floating-point traps, and no multiply-add is fused (the same numbers on every target;
# never -ffast-math).
if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
  target_compile_options(slflc_sim INTERFACE -fno-math-errno -fno-trapping-math -ffp-contract=off)
endif()

if(SLFLC_BUILD_PYTHON)
  find_package(Python 3.9 REQUIRED COMPONENTS Interpreter Development.Module)
  find_package(nanobind CONFIG REQUIRED)
  nanobind_add_module(_core NB_STATIC NOMINSIZE cpp/python/bindings.cpp cpp/python/bind_flight.cpp)
  target_link_libraries(_core PRIVATE slflc_sim)
  install(TARGETS _core LIBRARY DESTINATION slflc)
endif()

if(SLFLC_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  file(GLOB SLFLC_TEST_SOURCES CONFIGURE_DEPENDS cpp/tests/*_test.cpp)
  add_executable(slflc_tests ${SLFLC_TEST_SOURCES})
  target_compile_options(slflc_tests PRIVATE -Wall -Wextra -Wpedantic -Werror)
  target_link_libraries(slflc_tests PRIVATE slflc_sim GTest::gtest GTest::gtest_main)
  include(GoogleTest)
  gtest_discover_tests(slflc_tests)
  # the core alone, as a flight computer would build it
  add_library(slflc_core_without_exceptions OBJECT cpp/tests/core_without_exceptions.cpp)
  target_compile_options(slflc_core_without_exceptions PRIVATE
    -fno-exceptions -fno-rtti -Wall -Wextra -Wpedantic -Werror)
  target_link_libraries(slflc_core_without_exceptions PRIVATE slflc_core)
  # the fuzz harness of the core (cpp/fuzz/fuzz_core.cpp): slflc_fuzz --steps N --seed S
  add_executable(slflc_fuzz cpp/fuzz/fuzz_core.cpp)
  target_compile_options(slflc_fuzz PRIVATE -Wall -Wextra -Wpedantic -Werror)
  target_link_libraries(slflc_fuzz PRIVATE slflc_sim)  # the simulator's random generator
  add_test(NAME slflc_fuzz_smoke COMMAND slflc_fuzz --steps 100000 --seed 1 --quiet)
endif()

if(SLFLC_BUILD_BENCH)
  add_executable(slflc_bench bench/axis_bench.cpp)
  target_link_libraries(slflc_bench PRIVATE slflc_sim)
endif()
