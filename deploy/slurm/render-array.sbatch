#!/bin/bash
# One shard of a neelab render per array task (docs/cluster.md).
#
#   sbatch --array=0-$((N - 1)) deploy/slurm/render-array.sbatch SCENE SPP OUT_DIR [neelab render flags…]
#
# Task K renders shard K/N of SPP samples into OUT_DIR/shard-K.exr; N is the array's size.
# SCENE is a scene file, or `default` for the built-in scene.
# deploy/slurm/submit.sh submits the array and the merge job that waits for it.
#SBATCH --job-name=neelab-shard
#SBATCH --ntasks=1
#SBATCH --output=neelab-shard-%A_%a.log
set -euo pipefail
scene="$1"; spp="$2"; out="$3"; shift 3
: "${SLURM_ARRAY_TASK_ID:?run this as an array job (sbatch --array=0-N-1)}"
: "${SLURM_ARRAY_TASK_COUNT:?run this as an array job (sbatch --array=0-N-1)}"
mkdir -p "$out"
scene_arg=("$scene")
[ "$scene" = default ] && scene_arg=()
exec "${NEELAB:-neelab}" render "${scene_arg[@]}" --spp "$spp" \
    --shard "$SLURM_ARRAY_TASK_ID/$SLURM_ARRAY_TASK_COUNT" \
    -o "$out/shard-$SLURM_ARRAY_TASK_ID.exr" -q "$@"
