"""tract against onnxruntime on the image-encoder candidates (amendment 13), same run.

Each backbone of `vatcmr.model.IMAGE_BACKBONES` is exported with seeded random
weights (latency does not depend on them) as the bundles export it (opset,
constant folding, BatchNorm folded), then timed at batch 1 on one thread:
tract through `examples/tract_profile` (a reused state, the node's path) and
onnxruntime through one `InferenceSession`. The two alternate, kind by kind,
for `--rounds` rounds, so both see the same load; each cell is the median over
rounds of the per-round medians of `--iters` runs.

    python -m vatcmr_train encoder_latency --out results/encoder_latency.json
    python -m vatcmr_train encoder_latency --bundle new=models/robot_vt --bundle old=/tmp/old/robot_vt

With `--bundle NAME=DIR` (repeatable) it times a bundle's own three encoder
files instead (vision, touch, audio; their input shapes from bundle.json).
With `--tract NAME=BINARY` (repeatable) it times those `tract_profile` builds
(of different tract versions, say) instead of building the current one; they
alternate with each other and with onnxruntime in the same way, and the first
is the one `tract_ms` names:

    python -m vatcmr_train encoder_latency --bundle vt=models/robot_vt \
        --tract 0.21=/tmp/tract021/tract_profile --tract 0.23=/tmp/tract023/tract_profile
"""
from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from vatcmr.model import IMAGE_BACKBONES, ResNetEncoder

from .export import _export

REPO = Path(__file__).resolve().parents[2]


def macs(kind: str, size: int = 64) -> int:
    """Multiply-adds of one image through the backbone (convolutions and the fc)."""
    enc, total = ResNetEncoder(kind).eval(), [0]

    def hook(m, _i, o):
        if isinstance(m, torch.nn.Conv2d):
            total[0] += o.numel() * m.in_channels * m.kernel_size[0] * m.kernel_size[1] // m.groups
        elif isinstance(m, torch.nn.Linear):
            total[0] += m.in_features * m.out_features
    hs = [m.register_forward_hook(hook) for m in enc.modules()]
    with torch.no_grad():
        enc(torch.zeros(1, 3, size, size))
    for h in hs:
        h.remove()
    return total[0]


def tract_profile_binary() -> Path:
    target = Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
    subprocess.run(["cargo", "build", "--release", "-q", "--example", "tract_profile"], cwd=REPO, check=True)
    return target / "release" / "examples" / "tract_profile"


def tract_ms(binary: Path, onnx: Path, iters: int, shape=(1, 3, 64, 64)) -> float:
    out = subprocess.run([str(binary), str(onnx), ",".join(map(str, shape)), str(iters)], capture_output=True, text=True,
                         check=True, env={**os.environ, "RAYON_NUM_THREADS": "1"}).stdout
    m = re.search(r"state reused ([0-9.]+) ms", out)
    if not m:
        raise SystemExit(f"tract_profile printed no timing for {onnx}:\n{out[-500:]}")
    return float(m.group(1))


def ort_ms(onnx: Path, iters: int, shape=(1, 3, 64, 64)) -> float:
    import onnxruntime as ort
    so = ort.SessionOptions()
    so.intra_op_num_threads, so.inter_op_num_threads = 1, 1
    s = ort.InferenceSession(str(onnx), so, providers=["CPUExecutionProvider"])
    x = {"input": np.random.default_rng(0).standard_normal(shape).astype(np.float32)}
    for _ in range(10):
        s.run(None, x)
    times = []
    for _ in range(iters):
        t = time.perf_counter()
        s.run(None, x)
        times.append(time.perf_counter() - t)
    return float(np.median(times)) * 1e3


def time_files(files: dict, rounds: int, iters: int, binaries: dict | None = None) -> dict:
    """{key: {tract_ms, ort_ms, tract_over_ort, tract, rounds}} for {key: (onnx file, input shape)}:
    each tract binary of `binaries` ({name: path}; default: the current build, named "tract")
    and onnxruntime alternate file by file for `rounds` rounds, so all see the same load.
    `tract` is {name: {ms, over_ort}}; `tract_ms` and `tract_over_ort` are the first binary's."""
    binaries = binaries or {"tract": tract_profile_binary()}
    cells = {k: {**{f"tract {n}": [] for n in binaries}, "ort": []} for k in files}
    for _ in range(rounds):
        for k, (f, shape) in files.items():
            for n, b in binaries.items():
                cells[k][f"tract {n}"].append(tract_ms(b, f, iters, shape))
            cells[k]["ort"].append(ort_ms(f, iters, shape))
    rows = {}
    for k, c in cells.items():
        o = float(np.median(c["ort"]))
        tract = {n: {"ms": float(np.median(c[f"tract {n}"]))} for n in binaries}
        for t in tract.values():
            t["over_ort"] = t["ms"] / o
        first = next(iter(tract.values()))
        rows[k] = {"tract_ms": first["ms"], "ort_ms": o, "tract_over_ort": first["over_ort"], "tract": tract, "rounds": c}
    return rows


def write(out, rounds: int, iters: int, **fields):
    Path(out).write_text(json.dumps({"when": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
                                     "load_average": os.getloadavg()[0], "iters": iters, "rounds": rounds,
                                     **fields}, indent=1) + "\n")


def tract_arg(text: str):
    name, sep, b = text.partition("=")
    if not sep or not name or not Path(b).is_file():
        raise argparse.ArgumentTypeError(f"{text!r}: expected NAME=BINARY with BINARY a tract_profile build")
    return name, Path(b)


def bundle_arg(text: str):
    name, sep, d = text.partition("=")
    if not sep or not name or not (Path(d) / "bundle.json").is_file():
        raise argparse.ArgumentTypeError(f"{text!r}: expected NAME=DIR with DIR/bundle.json")
    return name, Path(d)


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m vatcmr_train encoder_latency", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--kinds", default=",".join(IMAGE_BACKBONES))
    p.add_argument("--rounds", type=int, default=5)
    p.add_argument("--iters", type=int, default=300)
    p.add_argument("--out", default=None)
    p.add_argument("--bundle", action="append", default=[], metavar="NAME=DIR", type=bundle_arg,
                   help="time this bundle's encoder files instead of the random-weight candidates")
    p.add_argument("--tract", action="append", default=[], metavar="NAME=BINARY", type=tract_arg,
                   help="time this tract_profile build (repeatable) instead of building the current one")
    a = p.parse_args(argv)
    torch.set_num_threads(1)
    if a.bundle:
        return time_bundles(dict(a.bundle), a.rounds, a.iters, a.out, dict(a.tract) or None)
    kinds = a.kinds.split(",")
    unknown = [k for k in kinds if k not in IMAGE_BACKBONES]
    if unknown:
        p.error(f"unknown backbone(s) {unknown}; known: {', '.join(IMAGE_BACKBONES)}")
    with tempfile.TemporaryDirectory() as tmp:
        files = {}
        for k in kinds:
            torch.manual_seed(0)
            files[k] = (Path(tmp) / f"{k}.onnx", (1, 3, 64, 64))
            _export(ResNetEncoder(k).eval(), (torch.zeros(1, 3, 64, 64),), files[k][0], ["input"], ["feature"])
        rows = {k: {"macs": macs(k), **r} for k, r in time_files(files, a.rounds, a.iters, dict(a.tract) or None).items()}
    base = rows.get("small")
    print(f"{'kind':<8} {'M MACs':>7} {'tract ms':>9} {'ort ms':>7} {'tract/ort':>9} {'tract/small':>11}")
    for k, r in rows.items():
        rel = f"{r['tract_ms'] / base['tract_ms']:.2f}" if base else "-"
        print(f"{k:<8} {r['macs'] / 1e6:7.1f} {r['tract_ms']:9.3f} {r['ort_ms']:7.3f} {r['tract_over_ort']:9.2f} {rel:>11}")
    if a.out:
        write(a.out, a.rounds, a.iters, kinds=rows)


def time_bundles(bundles: dict, rounds: int, iters: int, out=None, binaries: dict | None = None):
    """tract (each binary of `binaries`) and onnxruntime on each bundle's vision, touch and
    audio files, alternating, same run."""
    files = {}
    for n, d in bundles.items():
        enc = json.loads((d / "bundle.json").read_text())["encoders"]
        for m in ("vision", "touch", "audio"):
            files[(n, m)] = (d / enc[m]["file"], tuple(enc[m]["input_shape"]))
    rows = {}
    timed = time_files(files, rounds, iters, binaries)
    names = list(next(iter(timed.values()))["tract"])
    head = "".join(f" {'tract ' + t + ' ms':>16} {'/ort':>5}" for t in names)
    print(f"{'bundle':<8} {'encoder':<7}{head} {'ort ms':>7}")
    for (n, m), r in timed.items():
        rows.setdefault(n, {})[m] = r
        cols = "".join(f" {r['tract'][t]['ms']:16.3f} {r['tract'][t]['over_ort']:5.2f}" for t in names)
        print(f"{n:<8} {m:<7}{cols} {r['ort_ms']:7.3f}")
    for n, r in rows.items():
        o = sum(v["ort_ms"] for v in r.values())
        cols = "".join(f" {sum(v['tract'][t]['ms'] for v in r.values()):16.3f} "
                       f"{sum(v['tract'][t]['ms'] for v in r.values()) / o:5.2f}" for t in names)
        print(f"{n:<8} {'all 3':<7}{cols} {o:7.3f}")
    if out:
        write(out, rounds, iters, bundles={n: str(d) for n, d in bundles.items()},
              tract_binaries={t: str(b) for t, b in (binaries or {}).items()}, encoders=rows)
