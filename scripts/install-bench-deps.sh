#!/usr/bin/env bash
# Installs the peers that benchmarks/ compares against, from Debian 12's own packages (run as root;
# safe to run again). Not needed to build or use elemental: the benchmarks skip a missing peer.
set -euo pipefail
export DEBIAN_FRONTEND=noninteractive
pkgs=(
  libmujoco-dev            # benchmarks/ant_bench.cpp: the same Ant in MuJoCo 2.2.2
  libmujoco-samples        # benchmarks/humanoid_bench.cpp: Debian's model/humanoid/humanoid.xml
  python3-torch            # benchmarks/ppo_torch_peer.py: the same PPO update in PyTorch 1.13
  libopenblas0-pthread     # ... on OpenBLAS (without it Debian's torch runs on the reference BLAS, ~4x slower)
)
need=()
for p in "${pkgs[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || need+=("$p")
done
if [ ${#need[@]} -gt 0 ]; then
  apt-get update -qq
  apt-get install -y -qq --no-install-recommends "${need[@]}"
fi
