#!/usr/bin/env bash
# Installs the dependencies, builds everything (Release: tests are optimised) and runs the suite.
# ctest runs one test more than there are cores: part of the suite waits (on the command's child
# processes, the HTTP test servers, Slurm's daemons), and with one test per core the 2-core VM's
# cores were busy 78% of the suite's wall time (README, "Performance").
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
jobs=$(nproc)
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release
cmake --build build -j"$jobs"
ctest --test-dir build -j"$((jobs + 1))" --output-on-failure --timeout 900
