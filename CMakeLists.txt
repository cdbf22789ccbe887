cmake_minimum_required(VERSION 3.25)
project(granula VERSION 0.1.0 LANGUAGES C CXX
        DESCRIPTION "Discrete-element simulator of granular media (disks and balls with a thin elastic shell)")

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(GRANULA_BUILD_TESTS "Build the GoogleTest suite" ON)
option(GRANULA_BUILD_BENCH "Build the benchmarks in bench/" ON)
option(GRANULA_SANITIZE "Build with AddressSanitizer + UndefinedBehaviorSanitizer" OFF)
option(GRANULA_FUZZ "Build the libFuzzer targets in tests/fuzz (clang only; bench/fuzz.sh)" OFF)
if(GRANULA_FUZZ AND NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "GRANULA_FUZZ=ON needs clang (libFuzzer): -DCMAKE_CXX_COMPILER=clang++")
endif()

# Results must not depend on contraction choices or on fast-math: bit-identity across
# rank counts relies on every rank evaluating the same expression the same way.
# -fno-math-errno only stops sqrt from setting errno (its results are the same), which lets the
# compiler vectorise the contact block (pair_block.hpp).
add_compile_options(-ffp-contract=off -fno-fast-math -fno-math-errno -Wall -Wextra -Wno-unused-parameter)
# GCC 12 reports false -Wrestrict positives inside std::string concatenation.
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  add_compile_options(-Wno-restrict)
endif()
if(GRANULA_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
include(GranulaDependencies)

add_subdirectory(src)
if(GRANULA_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(GRANULA_BUILD_BENCH)
  add_subdirectory(bench)
endif()
if(GRANULA_FUZZ)
  enable_testing()
  add_subdirectory(tests/fuzz)
endif()
