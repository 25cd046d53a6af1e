#!/usr/bin/env bash
# The fleet summary of a sharded thermocal batch, as the Slurm job that runs after the array
# (scripts/slurm/submit.sh submits it with --dependency=afterany:ARRAY_JOB).
#
#   sbatch --dependency=afterany:JOB thermocal-merge.sbatch MANIFEST OUT [batch options...]
#
# Runs `thermocal batch MANIFEST --out OUT --merge`: fleet.json (and the fleet report) from every
# unit's unit.json, the same as one batch on one machine; a unit no shard finished is `not-run`.
# Pass the same batch options (--spec ...) as to the array. Exit code: 0 every unit passed, 1 some
# failed, missed the spec or did not run, 2 the merge could not run.
#SBATCH --job-name=thermocal-merge
#SBATCH --cpus-per-task=1
set -euo pipefail
if [ $# -lt 2 ]; then
  echo "usage: sbatch $0 MANIFEST OUT [batch options...]" >&2
  exit 2
fi
manifest="$1"
out="$2"
shift 2
exec "${THERMOCAL:-thermocal}" batch "$manifest" --out "$out" --merge "$@"
