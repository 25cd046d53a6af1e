#!/usr/bin/env bash
# Issue 14's end-to-end figures on one long log: `thermocal check` (read the log and report it:
# the parse floor of the CLI, SHA-256 included), `thermocal fit` (of the regular file under the
# default --read auto: streamed; scripts/bench-stream.sh times --read whole beside it) and
# `thermocal validate --no-html` of the same CSV, each run by GNU time: wall time, CPU (user + sys) and peak RSS per run, then
# the median wall time of RUNS runs (default 3). Several binaries (BIN...) are run in turn within
# each repetition, so that a before/after comparison sees the same machine load. A benchmark,
# not a test: it asserts nothing about the times.
#
# Usage: scripts/bench-24h.sh LOG [RUNS] [BIN...]
#   LOG: the CSV (fit_bench's 24 h 100 Hz log: THERMOCAL_BENCH_DIR=DIR build/tests/fit_bench
#        --benchmark_filter=BM_FitBinary/size:1 writes DIR/thermocal_fit_bench_24h.csv)
#   BIN: thermocal binaries (default build/src/thermocal)
# Environment: WORK (default a temporary directory, removed at the end unless given).
# Exit 0 ok, 2 usage error or a failed run.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
log=${1:-}
runs=${2:-3}
shift $(($# < 2 ? $# : 2))
bins=("$@")
[ ${#bins[@]} -gt 0 ] || bins=("$root/build/src/thermocal")
if [ ! -f "$log" ] || ! [[ "$runs" =~ ^[1-9][0-9]*$ ]] || [ ! -x /usr/bin/time ]; then
  echo "usage: $0 LOG [RUNS] [BIN...]   (LOG a file, /usr/bin/time executable)" >&2
  exit 2
fi
for b in "${bins[@]}"; do
  [ -x "$b" ] || {
    echo "bench-24h: $b is not executable" >&2
    exit 2
  }
done
# shellcheck source=lib/work-dir.sh
source "$root/scripts/lib/work-dir.sh"
echo "bench-24h: $log, $(du -m "$log" | cut -f1) MB; $(nproc) cores"

# One timed command (scripts/lib/timed-run.sh).
. "$(dirname "${BASH_SOURCE[0]}")/lib/timed-run.sh"
run() { timed_run bench-24h 28 "$@"; }

: >"$work/times.txt"
for ((i = 1; i <= runs; i++)); do
  for k in "${!bins[@]}"; do
    b=${bins[$k]}
    run "bin$k check" "$b" -q check "$log"
    run "bin$k fit" "$b" -q fit "$log" --out "$work/model$k.json"
    run "bin$k validate" "$b" -q validate "$work/model$k.json" "$log" --no-html \
      --report "$work/report$k"
  done
done
echo "median wall of $runs runs:"
for k in "${!bins[@]}"; do
  echo "  bin$k = ${bins[$k]}"
  for step in check fit validate; do
    grep "^bin$k $step " "$work/times.txt" | awk '{print $3}' | sort -g |
      awk -v s="bin$k $step" '{a[NR]=$1} END {printf "    %-16s %.2f s\n", s, a[int((NR+1)/2)]}'
  done
done
