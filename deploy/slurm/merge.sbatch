#!/bin/bash
# The merge of a render's shards (docs/cluster.md): after the array job (submit.sh makes it
# depend on it with --dependency=afterok).
#
#   sbatch --dependency=afterok:ARRAY_JOB deploy/slurm/merge.sbatch OUT_DIR MERGED.exr
#SBATCH --job-name=neelab-merge
#SBATCH --ntasks=1
#SBATCH --output=neelab-merge-%j.log
set -euo pipefail
out="$1"; merged="$2"
exec "${NEELAB:-neelab}" merge "$out"/shard-*.exr -o "$merged"
