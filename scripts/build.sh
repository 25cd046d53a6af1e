#!/usr/bin/env bash
# Configures and builds thermocal in Release into build/ (incremental on a second run).
# Usage: scripts/build.sh [BUILD_DIR] [extra cmake args...]
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${1:-$root/build}"
shift || true
jobs="$(nproc 2>/dev/null || echo 2)"
werror=OFF
if [ "${CI:-}" = "true" ]; then werror=ON; fi
cmake -S "$root" -B "$build" -DCMAKE_BUILD_TYPE=Release -DTHERMOCAL_WERROR="$werror" "$@" >/dev/null
cmake --build "$build" -j "$jobs"
