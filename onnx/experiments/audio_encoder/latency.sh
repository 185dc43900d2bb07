#!/usr/bin/env bash
# tract and onnxruntime latency of the two audio encoders of amendment 9, in one
# run (batch 1, one 44,100-sample clip, one thread, medians of N runs): `small`
# (the robot preset's) and `spectral` (robot-spectral's), exported with random
# weights (the arithmetic does not depend on them) by the bundles' exporter settings.
#   onnx/experiments/audio_encoder/latency.sh [N]   (results: onnx/results/experiments/audio_encoder)
set -euo pipefail
. "$(dirname "$0")/../../env.sh"; root="$here/.."   # here: onnx/
N="${1:-300}"
tmp="$(mktemp -d)"; trap 'rm -rf "$tmp"' EXIT
(cd "$here" && "$PY" - "$tmp" <<'PY'
import sys, torch
from vatcmr.constants import PRESETS
from vatcmr.model import make_encoder
for name in ("robot", "robot-spectral"):
    p = PRESETS[name]
    torch.manual_seed(0)
    enc = make_encoder("audio", p).eval()
    macs = []
    hook = lambda m, i, o: macs.append(o.numel() * m.weight[0].numel())   # per output: one kernel's taps
    for mod in enc.modules():
        if isinstance(mod, (torch.nn.Conv1d, torch.nn.Linear)):
            mod.register_forward_hook(hook)
    x = torch.zeros(1, 1, p.window_samples)
    enc(x)
    if p.audio_net == "spectral":   # the fixed layer is F.conv1d, not a module
        front = enc.convs[0]
        macs.append(front.kernel.numel() * ((p.window_samples - front.kernel.shape[-1]) // front.hop + 1))
    print(f"{p.audio_net}: {sum(macs) / 1e6:.1f} M multiply-adds")
    torch.onnx.export(enc, (x,), f"{sys.argv[1]}/{p.audio_net}.onnx", opset_version=17, dynamo=False,
                      input_names=["audio"], output_names=["feature"], do_constant_folding=True)
PY
)
cd "$root"
cargo build --release -q --example tract_profile
for net in small spectral; do
  echo "$net tract: $("${CARGO_TARGET_DIR:-target}/release/examples/tract_profile" "$tmp/$net.onnx" 1,1,44100 "$N" | tail -1)"
done
"$PY" benches/ort_bench.py 1 "$N" "$tmp/small.onnx" "$tmp/spectral.onnx" | sed "s#$tmp/##g; s/^/onnxruntime (s): /"
