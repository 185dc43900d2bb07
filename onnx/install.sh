#!/usr/bin/env bash
# Create or update a virtual environment with the pinned requirements of onnx/.
#   onnx/install.sh VENV_DIR        (default: onnx/.venv)
# Idempotent: an up-to-date venv is left as is (pip only checks the pins), so CI
# can keep VENV_DIR cached outside the clone; a fresh machine gets a full install.
set -euo pipefail
. "$(dirname "$0")/env.sh"   # here: onnx/ (its VENV is the drivers' default; this script's is VENV_DIR)
venv="${1:-$here/.venv}"
py="${PYTHON:-python3}"
if [ ! -x "$venv/bin/python" ]; then
  "$py" -m venv "$venv"
fi
stamp="$venv/.vatcmr-requirements.sha256"
want="$(sha256sum "$here/requirements.txt" | cut -d' ' -f1)"
if [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$want" ]; then
  echo "venv $venv is up to date"
  exit 0
fi
"$venv/bin/python" -m pip install --upgrade pip >/dev/null
"$venv/bin/python" -m pip install -r "$here/requirements.txt"
echo "$want" > "$stamp"
echo "venv $venv ready"
