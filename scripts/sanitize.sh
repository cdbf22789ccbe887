#!/bin/sh
# AddressSanitizer + UndefinedBehaviorSanitizer: configures build-asan/ with GRANULA_SANITIZE=ON
# (Debug, -O1), builds, and runs ctest on the unit and MPI (1- and 2-rank) tests.
# Usage: scripts/sanitize.sh [extra ctest args, e.g. -R checkpoint]
# Leak checking is off for the MPI tests (Open MPI's own allocations at exit are reported as
# leaks); UBSan findings abort (halt_on_error) so they fail the test.
set -eu
root=$(cd "$(dirname "$0")/.." && pwd)
build=${GRANULA_ASAN_BUILD:-$root/build-asan}
jobs=${JOBS:-2}
cmake -S "$root" -B "$build" -DCMAKE_BUILD_TYPE=Debug -DCMAKE_CXX_FLAGS_DEBUG="-O1 -g" -DGRANULA_SANITIZE=ON \
  -DGRANULA_BUILD_BENCH=OFF >/dev/null
# Set before the build too: gtest_discover_tests runs each test binary while building.
export ASAN_OPTIONS="detect_leaks=0:abort_on_error=1:detect_stack_use_after_return=0:${ASAN_OPTIONS:-}"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1:${UBSAN_OPTIONS:-}"
cmake --build "$build" -j"$jobs"
# Unit tests and the MPI tests at 1 and 2 ranks (the 3- and 4-rank variants are left out:
# two cores). ParaView is not part of it.
cd "$build"
ctest --output-on-failure -j"$jobs" -LE paraview -E '_np[34]$' "$@"
