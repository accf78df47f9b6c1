#!/bin/bash
# sbatch m2d-array.sbatch: 8 array tasks, task i runs shard i of the manifest. Resubmitting the
# same script (or `scontrol requeue`) resumes: finished songs are skipped.
#SBATCH --job-name=m2d-catalogue
#SBATCH --array=0-7
#SBATCH --cpus-per-task=4
#SBATCH --mem=2G
#SBATCH --time=02:00:00
#SBATCH --output=m2d-%A_%a.log
set -euo pipefail
export OMP_NUM_THREADS=$SLURM_CPUS_PER_TASK OMP_WAIT_POLICY=passive
srun m2d-infer --model "$HOME/m2d/paper.m2dw" --library "$HOME/m2d/library" \
  --manifest "$HOME/m2d/songs.txt" --shard env/8 --resume \
  --out-dir "$HOME/m2d/out" --threads "$SLURM_CPUS_PER_TASK"
