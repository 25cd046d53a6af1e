#!/usr/bin/env bash
# Installs every Debian 12 package thermocal needs to build, test and report.
# clang and libclang-rt-14-dev (the libFuzzer and sanitizer runtimes of clang 14) build the
# fuzz targets of tests/fuzz (scripts/fuzz.sh); slurm-wlm and munge the one-node Slurm cluster of
# tests/slurm_test.cc (scripts/slurm/local-cluster.sh), parallel the GNU parallel recipe it checks.
# Idempotent: when all packages are already present it does nothing (no network).
set -euo pipefail

PACKAGES=(
  cmake make g++ pkg-config
  libeigen3-dev libceres-dev libsundials-dev
  libcli11-dev nlohmann-json3-dev libfmt-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  libssl-dev
  clang libclang-rt-14-dev
  gnuplot-nox
  slurm-wlm munge parallel
  chromium
)

missing=()
for p in "${PACKAGES[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [ ${#missing[@]} -eq 0 ]; then
  echo "[deps] all ${#PACKAGES[@]} packages present"
  exit 0
fi

echo "[deps] installing: ${missing[*]}"
SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update
$SUDO apt-get install -y --no-install-recommends "${missing[@]}"
