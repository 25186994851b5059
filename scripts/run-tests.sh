#!/usr/bin/env bash
# The test job: installs what is missing, then builds and runs the whole suite twice:
# a Release build (tests, benchmarks, examples, the install/find_package consumer), and an
# AddressSanitizer + UndefinedBehaviorSanitizer build of the library and its tests, warnings as
# errors.
set -euo pipefail
cd "$(dirname "$0")/.."

bash scripts/install-deps.sh
jobs=$(nproc)
start=$SECONDS

echo "== drtr: release build and tests"
cmake -S . -B build/release -G Ninja -DCMAKE_BUILD_TYPE=Release -DDRTR_BUILD_TESTS=ON \
      -DDRTR_BUILD_EXAMPLES=ON -DDRTR_BUILD_BENCHMARKS=ON -DDRTR_INSTALL=ON -DDRTR_WERROR=ON >/dev/null
cmake --build build/release -j "$jobs"
ctest --test-dir build/release --output-on-failure -j "$jobs"

echo "== drtr: AddressSanitizer + UBSan build and tests"
# -O1: with the sanitizers' instrumentation -O2 compiles the template-heavy tests 40 % slower
# and gains little at run time; -g1 keeps file:line in the reports. The library and its tests
# only: the drtr program's subcommands (thin compositions of the library, tested in the Release
# stage) and the closed-loop missions take minutes each to compile instrumented.
cmake -S . -B build/asan -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DDRTR_SANITIZE=ON \
      "-DCMAKE_CXX_FLAGS_RELWITHDEBINFO=-O1 -g1 -DNDEBUG" \
      -DDRTR_BUILD_TESTS=ON -DDRTR_BUILD_EXAMPLES=OFF -DDRTR_BUILD_BENCHMARKS=OFF \
      -DDRTR_TEST_SKIP=test_mission.cpp -DDRTR_INSTALL=OFF -DDRTR_WERROR=ON >/dev/null
cmake --build build/asan -j "$jobs"
# Not here, only in the Release stage: the end-to-end behaviour checks on long simulated drives
# (their code paths run under the sanitizers in the shorter tests of the same modules;
# instrumented they take a minute each).
release_only='^(TeachMapBuilder\.SimilarityPolicyIsDenserWhereTheSceneChanges|RepeatLocalizer\.LocalizesARepeatSurvivesFailedFramesAndFlagsLeavingThePath|DroPipeline\.Ras6StructuredWith(out)?Gyro|DroPipeline\.Ras3OffroadWithGyro|Sensors/MovingStart\..*|MovingStart\.RestartAndTimeGap|MovingStart\.ChangingYawRateWithoutGyro|GyroBiasWhileMoving\.ConvergesWithoutAStandstill)$'
ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1 \
  LSAN_OPTIONS=suppressions="$PWD/tests/lsan.supp" \
  ctest --test-dir build/asan --output-on-failure -j "$jobs" -E "$release_only"

echo "== drtr: all tests passed in $((SECONDS - start)) s"
