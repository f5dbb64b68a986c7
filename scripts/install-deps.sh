#!/usr/bin/env bash
# Installs everything elemental's build, tests, examples and benchmarks need, from Debian 12's
# own packages (run as root on a fresh machine; safe to run again).
set -euo pipefail
export DEBIAN_FRONTEND=noninteractive
pkgs=(
  build-essential cmake pkg-config git
  libeigen3-dev            # networks (Eigen 3.4)
  libbullet-dev            # physics; we link the double-precision build (bullet-float64.pc)
  nlohmann-json3-dev       # configs, run files
  doctest-dev              # tests
  libcli11-dev             # command line
  libbenchmark-dev         # benchmarks/
  libssl-dev               # SHA-256 for the JIT and VLM caches
  libosmesa6-dev           # offscreen rendering
  libstb-dev               # PNG encoding (stb_image_write)
  libcurl4-openssl-dev     # the OpenAI-compatible client
  libcpp-httplib-dev       # a real HTTP server for the client tests
  chromium                 # headless browser: the report test renders the HTML page
  slurm-wlm slurmctld slurmd slurm-client munge  # tests/jobs_test: a one-node Slurm cluster on 127.0.0.1
)
need=()
for p in "${pkgs[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || need+=("$p")
done
if [ ${#need[@]} -gt 0 ]; then
  apt-get update -qq
  apt-get install -y -qq --no-install-recommends "${need[@]}"
fi
