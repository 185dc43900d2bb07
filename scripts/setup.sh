#!/usr/bin/env bash
# Creates or updates the project's Python virtual environment (training and
# export in onnx/, and the reference implementations the tests compare
# against). Idempotent: an up-to-date venv is left as it is.
#   scripts/setup.sh [VENV_DIR]   (default: $VAT_CMR_VENV or ~/.cache/vat-cmr/venv)
set -euo pipefail
cd "$(dirname "$0")/.."
venv="${1:-${VAT_CMR_VENV:-$HOME/.cache/vat-cmr/venv}}"
# The DDS tests and the demo run in a private network namespace: they need
# unshare (util-linux) and ip (iproute2).
if ! command -v ip >/dev/null || ! command -v unshare >/dev/null; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
    apt-get update -qq && apt-get install -y -qq iproute2 util-linux
  else
    echo "scripts/setup.sh: install iproute2 and util-linux (ip, unshare)" >&2
    exit 1
  fi
fi
onnx/install.sh "$venv"
stamp="$venv/.vatcmr-test-requirements.sha256"
want="$(sha256sum scripts/requirements-test.txt | cut -d' ' -f1)"
if [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$want" ]; then
  echo "test references in $venv are up to date"
  exit 0
fi
"$venv/bin/python" -m pip install -r scripts/requirements-test.txt
echo "$want" > "$stamp"
