#!/usr/bin/env bash
# Installs the dependencies, builds everything (Release: tests are optimised) and runs the suite.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release
cmake --build build -j2
ctest --test-dir build -j2 --output-on-failure --timeout 900
