# The environment every onnx/*.sh driver sources (`. "$(dirname "$0")/env.sh"`), so that
# they agree on where things are, as the Python side (vatcmr_train.config) and
# scripts/setup.sh, scripts/test.sh read the same variables:
#   here       this directory (onnx/)
#   CACHE      $VAT_CMR_CACHE, else ~/.cache/vat-cmr
#   VENV, PY   $VAT_CMR_VENV, else $CACHE/venv; its python (a driver's VENV_DIR argument replaces PY)
#   DATA_ROOT  $VAT_CMR_DATA, else $CACHE/data (the open-world catalogues: $DATA_ROOT/protocol)
#   RUNS       $VAT_CMR_RUNS, else $CACHE/runs
# and onnx/ on PYTHONPATH, so that `$PY -m vatcmr_train STAGE` finds the packages from any directory.
# Helpers: stamp MESSAGE (a timed line, also appended to $TIMES) and gen DIR ARGS... (render one
# catalogue under $DATA_ROOT/protocol unless it is there).
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
CACHE="${VAT_CMR_CACHE:-$HOME/.cache/vat-cmr}"
VENV="${VAT_CMR_VENV:-$CACHE/venv}"
PY="$VENV/bin/python"
DATA_ROOT="${VAT_CMR_DATA:-$CACHE/data}"
RUNS="${VAT_CMR_RUNS:-$CACHE/runs}"
export PYTHONPATH="$here${PYTHONPATH:+:$PYTHONPATH}"

stamp() {   # stamp MESSAGE: to stdout and to $TIMES, with the UTC time
  echo "$(date -u +%FT%TZ) $*" | tee -a "$TIMES"
}

gen() {   # gen NAME ARGS...: render the catalogue $DATA_ROOT/protocol/NAME unless it is there
  local out="$DATA_ROOT/protocol/$1"; shift
  [ -f "$out/manifest.json" ] || (cd "$here/.." && cargo run --release -q -- dataset generate --out "$out" "$@")
}
