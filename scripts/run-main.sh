#!/usr/bin/env bash
# The main job: installs what is missing, builds the drtr program, and runs it.
# Until the closed-loop demo lands this decodes the real RAS6 scan in ../shared/data.
set -euo pipefail
cd "$(dirname "$0")/.."

bash scripts/install-deps.sh
cmake -S . -B build/release -G Ninja -DCMAKE_BUILD_TYPE=Release \
      -DDRTR_BUILD_TESTS=OFF -DDRTR_BUILD_BENCHMARKS=OFF >/dev/null
cmake --build build/release --target drtr -j "$(nproc)"

frame=../shared/data/navtech/boreas_rt_ras6_single_frame/test_frame.png
./build/release/examples/drtr info "$frame"
