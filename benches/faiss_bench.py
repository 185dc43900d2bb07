#!/usr/bin/env python3
"""Median latency of faiss IndexFlatL2 search (exact), k nearest, on random
float32 galleries of the given sizes, single query and a batch.

usage: faiss_bench.py DIM K BATCH ITERS N [N ...]
prints one JSON object: {"N": {"single": s, "batch": s}}. Called by benches/retrieval.rs.
"""
import json
import sys
import time

import faiss
import numpy as np


def median_time(f, iters):
    f()
    times = []
    for _ in range(iters):
        t = time.perf_counter()
        f()
        times.append(time.perf_counter() - t)
    return float(np.median(times))


def main():
    dim, k, batch, iters = (int(a) for a in sys.argv[1:5])
    rng = np.random.default_rng(1)
    out = {}
    for n in (int(a) for a in sys.argv[5:]):
        xb = rng.standard_normal((n, dim), dtype=np.float32)
        index = faiss.IndexFlatL2(dim)
        index.add(xb)
        q1 = rng.standard_normal((1, dim), dtype=np.float32)
        qb = rng.standard_normal((batch, dim), dtype=np.float32)
        out[str(n)] = {
            "single": median_time(lambda: index.search(q1, k), iters),
            "batch": median_time(lambda: index.search(qb, k), max(3, iters // 4)),
        }
        del index, xb
    out["threads"] = faiss.omp_get_max_threads()
    print(json.dumps(out))


if __name__ == "__main__":
    main()
