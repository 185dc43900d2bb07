#!/usr/bin/env python3
"""Median latency of onnxruntime (CPU) on ONNX files, batch 1, random input.

usage: ort_bench.py THREADS ITERS MODEL.onnx [MODEL.onnx ...]
prints one JSON object: {path: median_seconds}. Called by benches/retrieval.rs.
"""
import json
import sys
import time

import numpy as np
import onnxruntime as ort


def main():
    threads, iters = int(sys.argv[1]), int(sys.argv[2])
    out = {}
    for path in sys.argv[3:]:
        opts = ort.SessionOptions()
        opts.intra_op_num_threads = threads
        opts.inter_op_num_threads = 1
        s = ort.InferenceSession(path, opts, providers=["CPUExecutionProvider"])
        feeds = {i.name: np.random.default_rng(0).standard_normal(i.shape).astype(np.float32) for i in s.get_inputs()}
        for _ in range(5):
            s.run(None, feeds)
        times = []
        for _ in range(iters):
            t = time.perf_counter()
            s.run(None, feeds)
            times.append(time.perf_counter() - t)
        out[path] = float(np.median(times))
    print(json.dumps(out))


if __name__ == "__main__":
    main()
