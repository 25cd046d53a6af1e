#!/usr/bin/env bash
# The issue's fleet target: UNITS units (default 100) of a 6.8 h chamber run at 1 Hz
# (data/profiles/standard.json, 24 481 rows each) through the whole `thermocal batch` pipeline
# (check -> fit -> lut -> export -> validate per unit, JOBS at a time, default 2), then the same
# batch again (every unit unchanged: skipped) and --merge (fleet.json and fleet.html with the
# out-of-family assessment of all units). Prints the wall time of each, the per-unit step times
# (median over the units, from their unit.json) and the largest resident set of any one process
# of the batch (GNU time's maximum RSS of the batch and its waited-for children: one job's
# memory, since the steps are separate processes).
#
# Usage: scripts/bench-fleet.sh [UNITS] [JOBS]
# Environment: THERMOCAL (default build/src/thermocal), WORK (default a temporary directory,
# removed at the end unless given). Exit 0 ok, 2 usage error or a failed run. A benchmark, not a
# test: it asserts nothing about the times.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
units=${1:-100}
jobs=${2:-2}
tc=${THERMOCAL:-$root/build/src/thermocal}
if ! [[ "$units" =~ ^[0-9]+$ && "$jobs" =~ ^[0-9]+$ ]] || [ ! -x "$tc" ]; then
  echo "usage: $0 [UNITS] [JOBS]   (THERMOCAL=$tc must be executable)" >&2
  exit 2
fi
# shellcheck source=lib/work-dir.sh
source "$root/scripts/lib/work-dir.sh"
now() { date +%s.%N; }
elapsed() { echo "$2 - $1" | bc; }

t0=$(now)
"$tc" -q simulate --fleet "$units" --defects 3 --seed 1 --rate-hz 1 \
  --profile "$root/data/profiles/standard.json" \
  --sensor "$root/data/sensors/consumer-mems.json" --out "$work/sim"
t1=$(now)
set +e
/usr/bin/time -f "%M" -o "$work/rss.txt" "$tc" -q batch "$work/sim/manifest.csv" \
  --out "$work/out" --jobs "$jobs" --spec "$root/data/specs/consumer-mems.json" >"$work/batch.txt"
rc=$?
t2=$(now)
"$tc" -q batch "$work/sim/manifest.csv" --out "$work/out" --jobs "$jobs" \
  --spec "$root/data/specs/consumer-mems.json" >/dev/null
t3=$(now)
"$tc" -q batch "$work/sim/manifest.csv" --out "$work/out" --merge \
  --spec "$root/data/specs/consumer-mems.json" >/dev/null
t4=$(now)
set -e
[ "$rc" -le 1 ] || { echo "bench-fleet: batch exited $rc" >&2; cat "$work/batch.txt" >&2; exit 2; }

echo "fleet: $units units x 6.8 h at 1 Hz (24 481 rows each), --jobs $jobs, $(nproc) cores"
printf 'simulate --fleet:         %8.1f s\n' "$(elapsed "$t0" "$t1")"
printf 'batch (every unit run):   %8.1f s  (%.2f s per unit)\n' "$(elapsed "$t1" "$t2")" \
  "$(echo "($t2 - $t1) / $units" | bc -l)"
printf 'batch again (skipped):    %8.1f s\n' "$(elapsed "$t2" "$t3")"
printf 'batch --merge:            %8.1f s\n' "$(elapsed "$t3" "$t4")"
printf 'largest process RSS:      %8.1f MiB\n' "$(echo "$(tail -n 1 "$work/rss.txt") / 1024" | bc -l)"
echo "median step time per unit [s]:"
for step in check fit lut-csv lut-c-header export-px4 export-ardupilot validate; do
  grep -h -B1 "\"step\": \"$step\"" "$work"/out/*/unit.json | grep "\"seconds\"" |
    sed 's/.*: \([0-9.e+-]*\).*/\1/' | sort -g | awk -v s="$step" \
    '{ v[NR] = $1 } END { if (NR) printf "  %-17s %6.2f\n", s, v[int((NR + 1) / 2)] }'
done
grep -E "^out of family|^[0-9]+ units" "$work/batch.txt" || true
