"""Measure CE training throughput (samples/s) of one encoder per batch size, on random tensors."""
import argparse
import time

import torch
import torch.nn.functional as F

from vatcmr.constants import PRESETS
from vatcmr.model import make_encoder

from .common import set_threads


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m vatcmr_train bench_train", description=__doc__)
    p.add_argument("--preset", default="robot")
    p.add_argument("--batches", default="5,16,32,64")
    p.add_argument("--seconds", type=float, default=6.0)
    a = p.parse_args(argv)
    set_threads()
    pr = PRESETS[a.preset]
    out = {}
    for m in ("vision", "audio"):
        enc = make_encoder(m, pr)
        head = torch.nn.Linear(200, 20)
        opt = torch.optim.Adam(list(enc.parameters()) + list(head.parameters()), 1e-3)
        for b in [int(x) for x in a.batches.split(",")]:
            shape = (b, 1, pr.window_samples) if m == "audio" else (b, 3, pr.image_size, pr.image_size)
            x, y = torch.randn(shape), torch.randint(0, 20, (b,))
            n, t0 = 0, time.time()
            while time.time() - t0 < a.seconds:
                loss = F.cross_entropy(head(enc(x)), y)
                opt.zero_grad(); loss.backward(); opt.step()
                n += b
            out[(m, b)] = n / (time.time() - t0)
            print(f"{m} batch {b}: {out[(m, b)]:.0f} samples/s", flush=True)
    return out
