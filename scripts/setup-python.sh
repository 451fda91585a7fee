#!/usr/bin/env bash
# Creates .venv with the pinned Python packages of export/requirements.txt.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
  "$PY" -m venv .venv
fi
.venv/bin/python -m pip install -q --upgrade pip
.venv/bin/python -m pip install -q -r export/requirements.txt
.venv/bin/python -c "import torch, onnxruntime, onnx; print('python ok: torch', torch.__version__, 'onnxruntime', onnxruntime.__version__)"
