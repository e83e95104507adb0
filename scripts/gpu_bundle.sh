#!/usr/bin/env bash
# Pack what the prepared GPU run (scripts/train_gpu.sh) needs beside the code, into build/gpu/
# (ignored by git; the device tool carries it): the SAMP clips as one xz archive and the wheels of
# the two packages the device image lacks (trimesh, rtree; the versions installed here). About
# 31 MB; the whole tree that travels stays under the 64 MiB the device tool takes.
# Usage: scripts/gpu_bundle.sh [SAMP_DIR]
set -euo pipefail
cd "$(dirname "$0")/.."
samp="${1:-../shared/data/samp}"
out=build/gpu
mkdir -p "$out/wheels"
if [ ! -f "$out/samp.tar.xz" ]; then
  tar -C "$(dirname "$samp")" -cf - "$(basename "$samp")" | xz -T0 -6 > "$out/.samp.tar.xz.tmp"
  mv "$out/.samp.tar.xz.tmp" "$out/samp.tar.xz"
fi
pin() { .venv/bin/python -c "import importlib.metadata as m; print(m.version('$1'))"; }
.venv/bin/python -m pip download -q --only-binary=:all: --no-deps --python-version 3.12 \
  --platform manylinux_2_28_x86_64 --platform manylinux2014_x86_64 -d "$out/wheels" \
  "trimesh==$(pin trimesh)" "rtree==$(pin rtree)"
du -sh "$out"
