#!/usr/bin/env bash
# The main job: installs what is missing, builds the drtr program, and runs `drtr demo`: the
# whole mission in the simulator (teach, map, autonomous closed-loop repeat with the MPC on
# DRO + DRL) on the three built-in routes; the table on stdout, figures in drtr-demo/.
set -euo pipefail
cd "$(dirname "$0")/.."

bash scripts/install-deps.sh
cmake -S . -B build/release -G Ninja -DCMAKE_BUILD_TYPE=Release \
      -DDRTR_BUILD_TESTS=OFF -DDRTR_BUILD_BENCHMARKS=OFF >/dev/null
cmake --build build/release --target drtr -j "$(nproc)"

./build/release/examples/drtr demo --out drtr-demo "$@"
