#!/usr/bin/env bash
# Issue 14's streamed commands on one long log: `thermocal lag` of a regular file (streamed: the
# block means built as the log is read; docs/lag-format.md "Memory") beside the same command on
# the same bytes through a pipe (`cat LOG | thermocal lag /dev/stdin`: copied to a temporary file,
# then streamed as the file: docs/log-format.md "Pipes"), each run by GNU time: wall time, CPU
# (user + sys) and peak RSS (of the thermocal process; `cat` is a few MB), then the median wall
# time of RUNS runs (default 3). With MODEL set (a model.json), also `thermocal compensate` of the
# regular file (streamed: two reads, the rows written as they are read; compensate_stream.h)
# beside the same through a pipe (copied, then streamed) and through a pipe to standard output
# (read whole; the three CSVs compared). The fit runs: `thermocal fit --read streamed` of the
# regular file (one parse, the spill replayed: fit_stream.h), `--read whole` of the same file (the
# parallel parse, every column in memory), the same bytes through a pipe under the default
# `--read auto` (copied, then streamed) and under `--read whole` (read once, the
# serial parse, no copy). STEPS "check": `thermocal check --json`
# streamed and whole. STEPS "parse": the parse floor measured the same way, reader_bench's streamed
# parse with the SHA-256 (threads:2, no columns kept; THERMOCAL_BENCH_LOG=LOG). A benchmark, not a
# test: it asserts nothing about the times.
#
# Usage: scripts/bench-stream.sh LOG [RUNS] [BIN]
#   LOG: a CSV with case_temp_c and sensor_temp_c (e.g. fit_bench's 24 h 100 Hz log, see
#        scripts/bench-24h.sh)
#   BIN: the thermocal binary (default build/src/thermocal)
# Environment: MODEL = a model.json for LOG (e.g. `thermocal fit LOG --out model.json`): adds the
#   compensate pair; STEPS = any of "parse", "lag", "fit", "check", "compensate" (default: "lag
#   fit", and compensate when MODEL is set); BENCH = the reader_bench binary for "parse" (default
#   build/tests/reader_bench).
# Exit 0 ok, 2 usage error or a failed run.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
log=${1:-}
runs=${2:-3}
bin=${3:-$root/build/src/thermocal}
if [ ! -f "$log" ] || ! [[ "$runs" =~ ^[1-9][0-9]*$ ]] || [ ! -x /usr/bin/time ] || [ ! -x "$bin" ]; then
  echo "usage: $0 LOG [RUNS] [BIN]   (LOG a file, BIN and /usr/bin/time executable)" >&2
  exit 2
fi
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
model=${MODEL:-}
if [ -n "$model" ] && [ ! -f "$model" ]; then
  echo "bench-stream: MODEL=$model is not a file" >&2
  exit 2
fi
steps=${STEPS:-lag fit${model:+ compensate}}
if [[ "$steps" == *compensate* ]] && [ -z "$model" ]; then
  echo "bench-stream: the compensate steps need MODEL" >&2
  exit 2
fi
echo "bench-stream: $log, $(du -m "$log" | cut -f1) MB; $(nproc) cores; steps: $steps"

# One timed command (scripts/lib/timed-run.sh).
. "$(dirname "${BASH_SOURCE[0]}")/lib/timed-run.sh"
run() { timed_run bench-stream 22 "$@"; }

: >"$work/times.txt"
labels=()
bench=${BENCH:-$root/build/tests/reader_bench}
if [[ "$steps" == *parse* ]] && [ ! -x "$bench" ]; then
  echo "bench-stream: the parse step needs reader_bench ($bench; BENCH=...)" >&2
  exit 2
fi
[[ "$steps" == *parse* ]] && labels+=("parse floor")
[[ "$steps" == *lag* ]] && labels+=("lag streamed" "lag streamed (pipe)")
[[ "$steps" == *fit* ]] &&
  labels+=("fit streamed" "fit whole (file)" "fit auto (pipe)" "fit whole (pipe)")
[[ "$steps" == *check* ]] && labels+=("check streamed" "check whole (file)")
[[ "$steps" == *compensate* ]] &&
  labels+=("compensate streamed" "compensate streamed (pipe)" "compensate whole (pipe)")
for ((i = 1; i <= runs; i++)); do
  if [[ "$steps" == *parse* ]]; then
    # 3 iterations in one process: the wall time recorded is the benchmark's own per-iteration
    # real time; the peak RSS is that of any one of them.
    run "parse floor (x3)" env THERMOCAL_BENCH_LOG="$log" "$bench" \
      --benchmark_filter='BM_StreamLogCanonical/threads:2/sha256:1/'
    awk '/BM_StreamLogCanonical/ {printf "%-22s wall %6.2f s per parse (reader_bench)\n", "parse floor", $2 / 1000;
      print "parse floor " $2 / 1000 >> "'"$work"'/times.txt"}' "$work/out.txt"
  fi
  if [[ "$steps" == *lag* ]]; then
    run "lag streamed" "$bin" -q lag "$log" --drive case --out "$work/lag-streamed.json"
    # GNU time's peak RSS of the shell is the largest of its children's: thermocal's.
    run "lag streamed (pipe)" bash -c 'cat "$1" | "$2" -q lag /dev/stdin --drive case --out "$3"' \
      _ "$log" "$bin" "$work/lag-pipe.json"
  fi
  if [[ "$steps" == *fit* ]]; then
    run "fit streamed" "$bin" -q fit --read streamed "$log" --out "$work/fit-streamed.json"
    run "fit whole (file)" "$bin" -q fit --read whole "$log" --out "$work/fit-file.json"
    run "fit auto (pipe)" bash -c 'cat "$1" | "$2" -q fit /dev/stdin --out "$3"' _ "$log" "$bin" \
      "$work/fit-pipe.json"
    run "fit whole (pipe)" bash -c 'cat "$1" | "$2" -q fit --read whole /dev/stdin --out "$3"' _ \
      "$log" "$bin" "$work/fit-whole.json"
  fi
  if [[ "$steps" == *check* ]]; then
    run "check streamed" "$bin" -q check --json --read streamed "$log"
    run "check whole (file)" "$bin" -q check --json --read whole "$log"
  fi
  if [[ "$steps" == *compensate* ]]; then
    run "compensate streamed" "$bin" -q compensate "$model" "$log" --out "$work/c-streamed.csv"
    run "compensate streamed (pipe)" bash -c \
      'cat "$1" | "$2" -q compensate "$3" /dev/stdin --out "$4"' _ "$log" "$bin" "$model" \
      "$work/c-pipe.csv"
    run "compensate whole (pipe)" bash -c \
      'cat "$1" | "$2" -q compensate "$3" /dev/stdin --out - > "$4"' _ "$log" "$bin" "$model" \
      "$work/c-whole.csv"
    for c in c-pipe c-whole; do
      cmp -s "$work/c-streamed.csv" "$work/$c.csv" || {
        echo "bench-stream: the streamed compensated CSV and $c.csv differ" >&2
        exit 2
      }
    done
    rm -f "$work/c-streamed.csv" "$work/c-pipe.csv" "$work/c-whole.csv"
  fi
done
echo "median wall of $runs runs:"
for step in "${labels[@]}"; do
  grep "^$step " "$work/times.txt" | awk '{print $NF}' | sort -g |
    awk -v s="$step" '{a[NR]=$1} END {printf "  %-24s %.2f s\n", s, a[int((NR+1)/2)]}'
done
