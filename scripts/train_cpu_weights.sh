#!/usr/bin/env bash
# Train the shipped weights (preset cpu) on the 2-core machine: two chains of stages in parallel,
# one thread each; every stage resumes where it stopped, so the script can be re-run after a kill.
# Usage: scripts/train_cpu_weights.sh [SAMP_DIR] [OBJECTS_DIR] [RUN_DIR]
set -euo pipefail
cd "$(dirname "$0")/.."
samp="${1:-../shared/data/samp}"; objects="${2:-../shared/data/objects}"; run="${3:-runs/cpu}"
py=.venv/bin/python
$py -m hoigen.cli data build --data "$samp" --out cache/samp --mirror --quiet > /dev/null
mkdir -p "$run"
chain() {
  local data=$1; shift
  for stage in "$@"; do
    local src=cache/samp
    [ "$stage" = goalnet ] && src="$objects"
    OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 $py -m hoigen.cli train "$stage" --data "$src" --preset cpu \
      --out "$run" --resume --quiet >> "$run/train_$stage.log" 2>&1
    echo "$(date -Is) finished $stage" >> "$run/progress.log"
  done
}
chain a goalpose-vqvae goalpose-prior milestone motion &
chain b trajectory milestone-pose goalnet single-stage &
wait
cp src/hoigen/assets/skeleton.npz "$run/skeleton.npz"
echo "$(date -Is) all stages done" >> "$run/progress.log"
