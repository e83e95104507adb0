#!/usr/bin/env bash
# Create .venv (if missing) and install hoigen into it. Usage: scripts/install.sh [EXTRAS]
# torch is pinned first: on these machines 2.13.0 is a local CPU wheel; an unpinned torch pulls CUDA.
set -euo pipefail
cd "$(dirname "$0")/.."
extras="${1:-}"
if [ ! -x .venv/bin/python ]; then
  python3 -m venv .venv
fi
.venv/bin/python -m pip install -q --upgrade pip
.venv/bin/python -m pip install -q "torch==2.13.0" || .venv/bin/python -m pip install -q "torch>=2.4"
if [ -n "$extras" ]; then
  .venv/bin/python -m pip install -q -e ".[$extras]"
else
  .venv/bin/python -m pip install -q -e .
fi
