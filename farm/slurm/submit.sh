#!/usr/bin/env bash
# Submits a frame range to Slurm as a job array of SHARDS tasks (raylit-frames.sbatch) and prints
# the array's job id.
#
#   submit.sh SCENE FRAMES SHARDS PATTERN [raylit render arguments...]
#   submit.sh assets/CesiumMan/CesiumMan.gltf 0..239 8 out/frame_####.png --width 640 --height 480
#
# Environment (optional):
#   RAYLIT             raylit binary (default: the `raylit` on PATH at submission)
#   RAYLIT_LOGDIR      per-task logs (task-<job>_<task>.log) and summaries (summary-<task>.json);
#                      default ./raylit-frames-logs
#   RAYLIT_SBATCH_ARGS more sbatch options, split on spaces (--time=2:00:00 --cpus-per-task=8);
#                      sbatch's own SBATCH_* variables work too (SBATCH_PARTITION ...)
# Submitting the same range again is a resume: every task skips the frames already on disk.
set -euo pipefail

if [ $# -lt 4 ]; then
  echo "usage: $0 SCENE FRAMES SHARDS PATTERN [raylit render arguments...]" >&2
  exit 2
fi
scene=$1 frames=$2 shards=$3 pattern=$4
shift 4
case $shards in '' | *[!0-9]* | 0) echo "$0: SHARDS must be a positive integer, not '$shards'" >&2; exit 2 ;; esac

raylit=${RAYLIT:-$(command -v raylit || true)}
[ -n "$raylit" ] || { echo "$0: raylit not found: put it on PATH or set RAYLIT" >&2; exit 2; }
logdir=$(realpath -m "${RAYLIT_LOGDIR:-raylit-frames-logs}")
mkdir -p "$logdir"

# Absolute paths: the tasks do not depend on the folder they start in.
RAYLIT=$(realpath "$raylit")
RAYLIT_SCENE=$(realpath -m "$scene")
RAYLIT_OUTPUT=$(realpath -m "$pattern")
RAYLIT_FRAMES=$frames
RAYLIT_SHARDS=$shards
RAYLIT_LOGDIR=$logdir
export RAYLIT RAYLIT_SCENE RAYLIT_OUTPUT RAYLIT_FRAMES RAYLIT_SHARDS RAYLIT_LOGDIR

# shellcheck disable=SC2086 # RAYLIT_SBATCH_ARGS is a list of options
id=$(sbatch --parsable --array="0-$((shards - 1))" --output="$logdir/task-%A_%a.log" \
  ${RAYLIT_SBATCH_ARGS:-} "$(dirname "$0")/raylit-frames.sbatch" "$@")
echo "${id%%;*}"
