#!/usr/bin/env bash
# Learning curve of one stage: train (preset, resumable) up to each step count in turn and keep a
# weights-only snapshot (config.json + model.safetensors) of each in RUN/STAGE_curve/step_<N>/.
# The data order is a pure function of (seed, step) and the learning rate is constant, so the
# snapshot at N equals the checkpoint of an uninterrupted N-step run. Safe to re-run after a kill.
# HOIGEN_SRC=DIR runs the training from a frozen copy of src/ (so that editing the tree does not
# change a curve half-way). HOIGEN_TRAIN_ARGS adds options to `hoigen train` (e.g. "--state-augment 0.5").
# Usage: scripts/learning_curve.sh STAGE "2500 5000 10000 20000" [RUN_DIR] [PRESET] [THREADS]
set -euo pipefail
cd "$(dirname "$0")/.."
stage=$1; steps=$2; run="${3:-runs/lc}"; preset="${4:-cpu}"; threads="${5:-1}"
py=.venv/bin/python
export PYTHONPATH="${HOIGEN_SRC:-}${HOIGEN_SRC:+:}${PYTHONPATH:-}"
$py -m hoigen.cli data build --data ../shared/data/samp --out cache/samp --mirror --quiet > /dev/null
mkdir -p "$run/${stage}_curve"
at() { [ -f "$run/$stage/config.json" ] && $py -c "import json, sys; print(json.load(open(sys.argv[1]))['step'])" "$run/$stage/config.json" || echo 0; }
for n in $steps; do
  snap="$run/${stage}_curve/step_$n"
  [ -f "$snap/config.json" ] && continue
  if [ "$(at)" -gt "$n" ]; then  # passed on another machine: that snapshot cannot be made any more
    echo "$(date -Is) $stage step $n: already past it (step $(at)), no snapshot" >> "$run/progress.log"
    continue
  fi
  OMP_NUM_THREADS=$threads MKL_NUM_THREADS=$threads $py -m hoigen.cli train "$stage" --data cache/samp \
    --preset "$preset" --steps "$n" --out "$run" --resume --quiet ${HOIGEN_TRAIN_ARGS:-} >> "$run/train_$stage.log" 2>&1
  mkdir -p "$snap.tmp" && cp "$run/$stage/config.json" "$run/$stage/model.safetensors" "$snap.tmp/"
  mv "$snap.tmp" "$snap"
  echo "$(date -Is) $stage step $n" >> "$run/progress.log"
done
