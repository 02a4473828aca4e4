#!/bin/bash
# Submits a render as an array of N shards and a merge job that runs once all succeeded.
#
#   deploy/slurm/submit.sh N SCENE SPP OUT_DIR MERGED.exr [neelab render flags…]
#
# Prints the two job ids. NEELAB (the binary) and any sbatch options in SBATCH_* variables
# pass through to the jobs.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
n="$1"; scene="$2"; spp="$3"; out="$4"; merged="$5"; shift 5
array=$(sbatch --parsable --array="0-$((n - 1))" "$here/render-array.sbatch" "$scene" "$spp" "$out" "$@")
merge=$(sbatch --parsable --dependency="afterok:$array" "$here/merge.sbatch" "$out" "$merged")
echo "array $array merge $merge"
