#!/usr/bin/env bash
# Issue 11's speed target: a 7 h multi-position run at 10 Hz (about 250 k rows, 72 static
# positions: 6 soaks from -20 to 80 degC, 30 min settling z up, then 12 orientations of 2 min with
# 15 s turns, ramps at 2 degC/min) fitted end to end by the built `thermocal fit` from its CSV
# (read, check, segment, positions, the accelerometer triad, the gyro offsets, model.json).
# Prints the rows, the positions found, and per run the wall time, the CPU time (user + sys) and
# the peak RSS (GNU time), then the median wall time of RUNS runs (default 3). A benchmark, not a
# test: it asserts nothing about the times.
#
# Usage: scripts/bench-triad.sh [RUNS [RATE_HZ]]   (RATE_HZ: the log's sample rate, default 10)
# Environment: THERMOCAL (default build/src/thermocal), WORK (default a temporary directory,
# removed at the end unless given). Exit 0 ok, 2 usage error or a failed run.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
runs=${1:-3}
rate_hz=${2:-10}
tc=${THERMOCAL:-$root/build/src/thermocal}
if ! [[ "$runs" =~ ^[1-9][0-9]*$ ]] || ! [[ "$rate_hz" =~ ^[1-9][0-9]*$ ]] || [ ! -x "$tc" ] || [ ! -x /usr/bin/time ]; then
  echo "usage: $0 [RUNS [RATE_HZ]]   (10 Hz by default; THERMOCAL=$tc and /usr/bin/time must be executable)" >&2
  exit 2
fi
# shellcheck source=lib/work-dir.sh
source "$root/scripts/lib/work-dir.sh"

# The profile: six soaks, each settled then turned through 12 orientations (another random
# rotation of the Fibonacci lattice per soak), back to z up before the next ramp.
{
  printf '{"format": "thermocal.profile", "version": 1, "name": "bench-triad-7h",\n'
  printf ' "description": "bench-triad.sh: 6 soaks x 12 orientations", "start_c": 25.0,\n'
  printf ' "steps": [{"soak": 5}'
  seed=1
  for t in -20 0 20 40 60 80; do
    printf ',\n  {"ramp": %s, "rate_c_per_min": 2.0}, {"soak": 30},' "$t"
    printf ' {"positions": 12, "dwell_min": 2, "turn_s": 15, "seed": %d},' "$seed"
    printf ' {"turn": {"up": [0, 0, 1]}, "turn_s": 15}'
    seed=$((seed + 1))
  done
  printf ',\n  {"ramp": 25.0, "rate_c_per_min": 2.0}, {"soak": 5}]}\n'
} >"$work/profile.json"
"$tc" -q simulate --profile "$work/profile.json" \
  --sensor "$root/data/sensors/consumer-mems-triad.json" --rate-hz "$rate_hz" --seed 7 \
  --out "$work/run.csv"
rows=$(($(grep -vc '^#' "$work/run.csv") - 1))
echo "bench-triad: $rows rows, $(du -m "$work/run.csv" | cut -f1) MB of CSV; load $(cut -d' ' -f1-3 /proc/loadavg)"

walls=()
for ((i = 1; i <= runs; i++)); do
  /usr/bin/time -f "%e %U %S %M" -o "$work/time.txt" \
    "$tc" -q fit "$work/run.csv" --out "$work/model.json" >"$work/fit.txt" 2>"$work/fit.err" || {
    echo "bench-triad: fit failed:" >&2
    cat "$work/fit.err" >&2
    exit 2
  }
  read -r wall user sys rss <"$work/time.txt"
  walls+=("$wall")
  printf 'run %d: wall %.2f s, CPU %.2f s, peak RSS %d MiB\n' "$i" "$wall" \
    "$(echo "$user + $sys" | bc)" $((rss / 1024))
done
grep -m1 "^accelerometer triad:" "$work/fit.txt" || true
median=$(printf '%s\n' "${walls[@]}" | sort -g | awk '{a[NR] = $1} END {print a[int((NR + 1) / 2)]}')
echo "bench-triad: median wall ${median} s over $runs runs"
