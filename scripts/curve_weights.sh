#!/usr/bin/env bash
# A weights folder for one learning-curve snapshot: the shipped weights with STAGE's model replaced
# by the snapshot (links, nothing copied), so that `hoigen evaluate --weights` measures that stage
# alone. Usage: scripts/curve_weights.sh STAGE SNAPSHOT_DIR OUT_DIR
set -euo pipefail
cd "$(dirname "$0")/.."
stage=$1; snap=$(realpath "$2"); out=$3
shipped=$(realpath src/hoigen/weights)
rm -rf "$out" && mkdir -p "$out"
for f in "$shipped"/*; do ln -s "$f" "$out/$(basename "$f")"; done
rm "$out/$stage" && ln -s "$snap" "$out/$stage"
