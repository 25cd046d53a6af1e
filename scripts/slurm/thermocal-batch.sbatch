#!/usr/bin/env bash
# One shard of a thermocal batch, as one task of a Slurm job array (scripts/slurm/submit.sh
# submits it; docs/batch.md, "Slurm").
#
#   sbatch --array=0-$((N-1)) thermocal-batch.sbatch MANIFEST OUT [batch options...]
#
# Task i of an array of N runs `thermocal batch MANIFEST --out OUT --shard (i+1)/N` with as many
# parallel units as Slurm gave the task CPUs (SLURM_CPUS_PER_TASK, 1 when not set). The shards
# share OUT (a shared disk): each takes its own lock and writes its own fleet-shard-K-of-N.json;
# thermocal-merge.sbatch writes fleet.json from all of them. THERMOCAL names the binary (default:
# thermocal on PATH).
#
# Exit code: the batch's (0 every unit passed, 1 some failed or missed the spec, 2 the shard could
# not run). The merge job depends on the array with afterany, so a shard with failed units does not
# stop the fleet summary.
#SBATCH --job-name=thermocal-batch
#SBATCH --cpus-per-task=1
set -euo pipefail
if [ $# -lt 2 ]; then
  echo "usage: sbatch --array=0-(N-1) $0 MANIFEST OUT [batch options...]" >&2
  exit 2
fi
manifest="$1"
out="$2"
shift 2
: "${SLURM_ARRAY_TASK_ID:?not a job array task (submit with sbatch --array)}"
: "${SLURM_ARRAY_TASK_COUNT:?not a job array task (submit with sbatch --array)}"
shard=$((SLURM_ARRAY_TASK_ID - ${SLURM_ARRAY_TASK_MIN:-0} + 1))
exec "${THERMOCAL:-thermocal}" batch "$manifest" --out "$out" \
  --shard "$shard/$SLURM_ARRAY_TASK_COUNT" --jobs "${SLURM_CPUS_PER_TASK:-1}" "$@"
