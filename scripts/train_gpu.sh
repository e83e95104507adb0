#!/usr/bin/env bash
# The prepared GPU run: train every stage of the chain (and the single-stage baseline) in the
# `paper` preset on one GPU, in one device command, and leave fp16 weights in OUT, one tar per stage
# (at most 8 files of 16 MB come back from the device tool). The stages train side by side on the
# one GPU, each until its preset's steps or its time budget (--max-minutes, with a checkpoint), with
# worker processes building the batches. GoalNet stays out (the furniture would not fit the 64 MiB
# that travels; the geometric goal finder is the default).
# Prepare with scripts/gpu_bundle.sh; on the device (its python holds PyTorch):
#   bash scripts/train_gpu.sh build/gpu "$OUT" 6
# Test on the CPU: PYTHON=.venv/bin/python scripts/train_gpu.sh build/gpu /tmp/gpu_out 0.2 tiny cpu
# Usage: scripts/train_gpu.sh BUNDLE OUT [MINUTES] [PRESET] [DEVICE]
set -euo pipefail
cd "$(dirname "$0")/.."
bundle=$1; out=$2; minutes=${3:-6}; preset=${4:-paper}; device=${5:-cuda}
py=${PYTHON:-python3}
work=build/gpu_run
mkdir -p "$work" "$out"
t0=$(date +%s)
# 1. the carried packages and clips; the feature cache, built with every core
$py -m pip install -q --no-index --no-deps --find-links "$bundle/wheels" --target "$work/py" trimesh rtree
export PYTHONPATH="$PWD/src:$PWD/$work/py" OMP_NUM_THREADS=1
[ -d "$work/samp" ] || tar -C "$work" -xJf "$bundle/samp.tar.xz"
$py -m hoigen.cli data build --data "$work/samp" --out "$work/cache" --mirror --jobs "$(nproc)" --quiet \
  > "$work/data_build.json"
echo "$(( $(date +%s) - t0 )) s: cache built" | tee "$work/progress.log"
# 2. the stages side by side, each with its budget and batch workers
train() {  # STAGE MINUTES WORKERS
  $py -m hoigen.cli train "$1" --data "$work/cache" --preset "$preset" --out "$work/run" --device "$device" \
    --max-minutes "$2" --workers "$3" --resume --quiet >> "$work/train_$1.log" 2>&1
  echo "$(( $(date +%s) - t0 )) s: $1 done" >> "$work/progress.log"
}
half=$(awk "BEGIN {print $minutes / 2}")
(train goalpose-vqvae "$half" 1 && train goalpose-prior "$half" 1) &
train milestone "$minutes" 1 &
train milestone-pose "$minutes" 1 &
train trajectory "$minutes" 2 &
train motion "$minutes" 6 &
train single-stage "$minutes" 2 &
wait
# 3. fp16 weights: one tar per stage, and one of the logs
cp src/hoigen/assets/skeleton.npz "$work/run/skeleton.npz"
$py scripts/ship_weights.py "$work/run" --out "$work/weights" > "$work/ship.log"
for d in "$work"/weights/*/; do
  s=$(basename "$d")
  tar -C "$work/weights" -cf "$out/$s.tar" "$s"
done
echo "$(( $(date +%s) - t0 )) s: shipped" >> "$work/progress.log"
tar -C "$work" -czf "$out/logs.tar.gz" progress.log data_build.json ship.log weights/MODEL_CARD.md \
  $(cd "$work" && ls train_*.log run/*/metrics.jsonl)
ls -la "$out"
