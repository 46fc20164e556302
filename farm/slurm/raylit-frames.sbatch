#!/usr/bin/env bash
# One task of a Slurm job array rendering a frame range in shards (farm/slurm/submit.sh submits it).
# Task %a renders shard %a of RAYLIT_SHARDS of the frame list: `raylit render --shard auto/N` reads
# the index from SLURM_ARRAY_TASK_ID.
#
# Input, from the environment at submission (sbatch exports it to the job):
#   RAYLIT_SCENE   glTF file
#   RAYLIT_FRAMES  frame list as `raylit render --frames` takes it (`0..47`, `1,5,10..20`, `clip`)
#   RAYLIT_SHARDS  number of shards: the array must be 0..RAYLIT_SHARDS-1
#   RAYLIT_OUTPUT  output pattern (`out/frame_####.png`)
#   RAYLIT_LOGDIR  folder for the per-task summaries (summary-<task>.json)
#   RAYLIT         the raylit binary (default: `raylit` from PATH)
# The script's own arguments are passed on to `raylit render` (--width, --spp, --camera ...).
#
# Requeued after a node fault (--requeue), a task runs again with SLURM_RESTART_COUNT set and,
# thanks to --skip-existing, renders only the frames not yet on disk. Frames are written to a hidden
# temporary file and renamed, so a killed task never leaves a partial frame behind.
#
#SBATCH --job-name=raylit-frames
#SBATCH --requeue
#SBATCH --open-mode=append
#SBATCH --output=raylit-frames-%A_%a.log
# SIGTERM to the batch shell (B:) 60 s before the time limit. The shell is raylit itself (exec
# below), which then finishes the frame in flight and exits 143; resubmitting resumes the range.
# Without B:, Slurm would signal only srun job steps, and there are none.
#SBATCH --signal=B:TERM@60
set -euo pipefail

: "${RAYLIT_SCENE:?}" "${RAYLIT_FRAMES:?}" "${RAYLIT_SHARDS:?}" "${RAYLIT_OUTPUT:?}" "${RAYLIT_LOGDIR:?}"
mkdir -p "$RAYLIT_LOGDIR" "$(dirname "$RAYLIT_OUTPUT")"

# Worker threads: the CPUs Slurm gave the task (--cpus-per-task, else the job's CPUs on the node),
# unless the arguments name --threads. Without this every task would start one thread per CPU of
# the node, however many tasks share it.
cpus=${SLURM_CPUS_PER_TASK:-${SLURM_CPUS_ON_NODE:-}}
threads=()
[ -z "$cpus" ] || threads=(--threads "$cpus")
for a in "$@"; do
  case $a in --threads | --threads=*) threads=() ;; esac
done

# One line per run in the task's log: a requeued task's log (opened in append mode) shows each attempt.
echo "raylit-frames: job ${SLURM_JOB_ID} (array ${SLURM_ARRAY_JOB_ID}, task ${SLURM_ARRAY_TASK_ID}) on $(hostname -s), cpus ${cpus:-?}, restart ${SLURM_RESTART_COUNT:-0}"

# exec: raylit replaces the shell, so Slurm's signals reach it directly and the task's exit code is
# raylit's (0 done, 1 a frame failed, 143 SIGTERM, 2 usage).
exec "${RAYLIT:-raylit}" render "$RAYLIT_SCENE" \
  --frames "$RAYLIT_FRAMES" --shard "auto/$RAYLIT_SHARDS" --skip-existing \
  --summary "$RAYLIT_LOGDIR/summary-${SLURM_ARRAY_TASK_ID}.json" \
  -o "$RAYLIT_OUTPUT" "${threads[@]}" "$@"
