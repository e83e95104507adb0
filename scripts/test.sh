#!/usr/bin/env bash
# Install hoigen with its test extras into .venv and run the default (fast) test suite.
# Extra arguments go to pytest, e.g. scripts/test.sh -m slow
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install.sh test
if [ "$#" -eq 0 ]; then set -- -m "not slow"; fi
.venv/bin/python -m ruff check src tests benchmarks scripts
exec .venv/bin/python -m pytest -q "$@"
