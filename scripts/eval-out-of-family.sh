#!/usr/bin/env bash
# How well `thermocal batch` finds out-of-family units (docs/batch.md "How well it finds them"):
# for each seed, a fleet of UNITS units of the bundled consumer-MEMS type with 3 planted defects
# (a bump, a 5x dT/dt coefficient, an offset step) on tests/fleet_test.cc's quick profile
# (25 -> -10 -> 50 degC at 2 degC/min with soaks, 1.25 h) at 0.5 Hz, run through batch; then the
# defects found per kind and the good units flagged, over all seeds.
#
# Usage: scripts/eval-out-of-family.sh [UNITS] [FIRST_SEED] [LAST_SEED]   (default 12 1 12)
# Environment: THERMOCAL (default build/src/thermocal), CXX (default g++), JOBS (default 2),
# FALSE_ALARM (batch --family-false-alarm, default batch's 1e-4),
# WORK (default a temporary directory, removed at the end unless given; a WORK that already holds
# a seed's batch is re-merged, not rerun). Exit 0, 2 on a usage error or a failed step. An
# evaluation, not a test: it asserts nothing (tests/fleet_test.cc asserts 3 seeds of 12 units).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
units=${1:-12}
first=${2:-1}
last=${3:-12}
tc=${THERMOCAL:-$root/build/src/thermocal}
if ! [[ "$units" =~ ^[0-9]+$ && "$first" =~ ^[0-9]+$ && "$last" =~ ^[0-9]+$ ]] || [ ! -x "$tc" ]; then
  echo "usage: $0 [UNITS] [FIRST_SEED] [LAST_SEED]   (THERMOCAL=$tc must be executable)" >&2
  exit 2
fi
# shellcheck source=lib/work-dir.sh
source "$root/scripts/lib/work-dir.sh"
"${CXX:-g++}" -O1 -std=c++20 "$root/scripts/tools/out-of-family-count.cc" -lfmt \
  -o "$work/out-of-family-count"
cat > "$work/quick.json" <<'J'
{"format": "thermocal.profile", "version": 1, "name": "quick",
  "start_c": 25.0, "steps": [{"soak": 5}, {"ramp": -10.0, "rate_c_per_min": 2.0}, {"soak": 10},
  {"ramp": 50.0, "rate_c_per_min": 2.0}, {"soak": 10}]}
J
pairs=()
for seed in $(seq "$first" "$last"); do
  sim="$work/fleet-$units-$seed"
  out="$work/out-$units-$seed"
  [ -d "$sim" ] || "$tc" -q simulate --fleet "$units" --defects 3 --rate-hz 0.5 --seed "$seed" \
    --profile "$work/quick.json" --sensor "$root/data/sensors/consumer-mems.json" --out "$sim"
  mode=(--jobs "${JOBS:-2}")
  [ -f "$out/fleet.json" ] && mode=(--merge)
  [ -n "${FALSE_ALARM:-}" ] && mode+=(--family-false-alarm "$FALSE_ALARM")
  # exit 1 = some unit failed its spec or is out of family: expected here; 2 = the batch failed
  rc=0
  "$tc" -q batch "$sim/manifest.csv" --out "$out" "${mode[@]}" > /dev/null || rc=$?
  if [ "$rc" -gt 1 ]; then
    echo "$0: batch of seed $seed failed (exit $rc)" >&2
    exit 2
  fi
  echo "seed $seed done" >&2
  pairs+=("$sim/fleet-truth.json" "$out/fleet.json")
done
echo "$units units per fleet, seeds $first..$last, false-alarm level ${FALSE_ALARM:-1e-4}"
"$work/out-of-family-count" "${pairs[@]}"
