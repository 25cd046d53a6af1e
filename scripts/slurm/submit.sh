#!/usr/bin/env bash
# Submits a thermocal batch to Slurm: a job array of N shards and the merge as a dependent job
# (docs/batch.md, "Slurm").
#
#   submit.sh MANIFEST OUT --shards N [--cpus-per-task C] [--partition P] [--time T]
#             [--thermocal PATH] [--log-dir DIR] [--wait] [-- batch options...]
#
# MANIFEST, OUT and the binary are made absolute (the jobs run where Slurm puts them); OUT must be
# on a disk every node sees. Each array task runs `thermocal batch ... --shard K/N --jobs C`; the
# merge job writes OUT/fleet.json once every task has ended (afterany: a shard with failed units
# still counts). The jobs' own output goes to LOG-DIR (default OUT/slurm-logs), %A_%a.out per task.
# Prints the two job ids. With --wait it waits for the merge and exits with its exit code (0 every
# unit passed, 1 some did not, 2 error); without, it exits 0 once both jobs are queued.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"

usage() {
  sed -n '2,14p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//' >&2
  exit 2
}
[ $# -ge 2 ] || usage
case "$1" in -h|--help) usage ;; esac
manifest="$(realpath -- "$1")"
out="$(realpath -m -- "$2")"
shift 2
shards="" cpus=1 partition="" time_limit="" wait=0 log_dir=""
tc="$(command -v thermocal || true)"
while [ $# -gt 0 ]; do
  case "$1" in
    --shards) shards="$2"; shift 2 ;;
    --cpus-per-task) cpus="$2"; shift 2 ;;
    --partition) partition="$2"; shift 2 ;;
    --time) time_limit="$2"; shift 2 ;;
    --thermocal) tc="$2"; shift 2 ;;
    --log-dir) log_dir="$2"; shift 2 ;;
    --wait) wait=1; shift ;;
    --) shift; break ;;
    -h|--help) usage ;;
    *) echo "submit.sh: unknown option '$1' (batch options go after --)" >&2; exit 2 ;;
  esac
done
[ -f "$manifest" ] || { echo "submit.sh: $manifest: no such manifest" >&2; exit 2; }
if ! [[ "$shards" =~ ^[1-9][0-9]*$ ]]; then
  echo "submit.sh: --shards N: a positive number of shards is required" >&2; exit 2
fi
if ! [[ "$cpus" =~ ^[1-9][0-9]*$ ]]; then
  echo "submit.sh: --cpus-per-task C: a positive number" >&2; exit 2
fi
[ -n "$tc" ] && [ -x "$tc" ] || { echo "submit.sh: no thermocal binary (--thermocal PATH)" >&2; exit 2; }
tc="$(realpath -- "$tc")"
log_dir="$(realpath -m -- "${log_dir:-$out/slurm-logs}")"
mkdir -p "$out" "$log_dir"

common=(--parsable --export="ALL,THERMOCAL=$tc")
[ -n "$partition" ] && common+=(--partition="$partition")
[ -n "$time_limit" ] && common+=(--time="$time_limit")

array_job="$(sbatch "${common[@]}" --array="0-$((shards - 1))" --cpus-per-task="$cpus" \
  --output="$log_dir/%A_%a.out" "$here/thermocal-batch.sbatch" "$manifest" "$out" "$@")"
array_job="${array_job%%;*}"
merge_job="$(sbatch "${common[@]}" --dependency="afterany:$array_job" \
  --output="$log_dir/%j-merge.out" "$here/thermocal-merge.sbatch" "$manifest" "$out" "$@")"
merge_job="${merge_job%%;*}"
echo "submit.sh: array job $array_job ($shards shards), merge job $merge_job after it" >&2
echo "$array_job $merge_job"
[ "$wait" = 1 ] || exit 0

# Wait for the merge job: poll its state each second (sbatch --wait backs off to half a minute
# between polls), then take its exit code from scontrol (no accounting database needed).
while :; do
  info="$(scontrol show job -o "$merge_job" 2>/dev/null || true)"
  state="$(sed -n 's/.*JobState=\([A-Z_]*\).*/\1/p' <<< "$info")"
  case "$state" in
    COMPLETED|FAILED|CANCELLED|TIMEOUT|NODE_FAIL|OUT_OF_MEMORY|PREEMPTED|BOOT_FAIL|DEADLINE) break ;;
    "") echo "submit.sh: merge job $merge_job is no longer known to Slurm" >&2; exit 2 ;;
  esac
  sleep 1
done
code="$(sed -n 's/.* ExitCode=\([0-9]*\):\([0-9]*\).*/\1/p' <<< "$info")"
if [ "$state" != COMPLETED ] && [ "$state" != FAILED ]; then
  echo "submit.sh: merge job $merge_job ended $state" >&2
  exit 2
fi
echo "submit.sh: merge job $merge_job ended $state, exit code ${code:-unknown} ($log_dir/$merge_job-merge.out)" >&2
exit "${code:-2}"
