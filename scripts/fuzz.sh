#!/usr/bin/env bash
# Fuzz every reader of untrusted input: N mutated inputs per family (default 10000), then a table of
# what became of them per family: tried / accepted / clean error / crash / hang / output left behind.
# Exit code 1 when anything crashed, hung or left an output. Other arguments go to scripts/fuzz.py:
#   scripts/fuzz.sh 10000 --families bvh,jobs --seed 3 --keep fuzz_findings/
# Runs under nice; PYTHON picks the interpreter (default .venv/bin/python, else python3).
set -euo pipefail
cd "$(dirname "$0")/.."
n="${1:-10000}"
shift || true
py="${PYTHON:-}"
if [ -z "$py" ]; then
  if [ -x .venv/bin/python ]; then py=.venv/bin/python; else py=python3; fi
fi
export PYTHONPATH="src${PYTHONPATH:+:$PYTHONPATH}"
exec nice -n 10 "$py" scripts/fuzz.py "$n" "$@"
