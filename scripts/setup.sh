#!/usr/bin/env bash
# Create .venv and install leglab with its test tools. Idempotent; torch first so pip keeps the CPU build.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
  "$PY" -m venv .venv
fi
if ! .venv/bin/python -c "import torch, leglab, leglab.deploy, onnxruntime, pytest, xdist, playwright, matplotlib" >/dev/null 2>&1; then
  .venv/bin/pip install -q --upgrade pip
  .venv/bin/pip install -q torch==2.13.0
  .venv/bin/pip install -q -e '.[test]'
fi
