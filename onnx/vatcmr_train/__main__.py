"""The command-line entry of the training package: `python -m vatcmr_train STAGE [ARGS...]`.

The configuration (config.load: the VAT_CMR_* variables) is read once here, then
STAGE's module gets the rest of the command line (`main(argv)` of
vatcmr_train.STAGE; `python -m vatcmr_train STAGE --help` for its arguments).
"""
from __future__ import annotations

import importlib
import sys

from . import config

# stage -> one line (the stage is vatcmr_train.<stage>.main); imported only when it runs
STAGES = {
    "train": "train VAT-CMR on one dataset, resumable: cross-entropy encoders, features, triplet heads, test MAP",
    "export": "export a trained run to ONNX bundles (the bundle contract) with parity checks",
    "eval_bundles": "evaluate exported bundles with onnxruntime, independently of the Rust core",
    "baselines": "the CCA and ObjectFolder-style baselines on the same data and protocol",
    "paired": "paired per-query comparison of VAT-CMR and the ObjectFolder-style baseline",
    "results": "write onnx/results/: Tables I-III beside the paper's numbers, and the plots",
    "finetune": "fine-tune a bundle's query encoder through the triplet loss (beyond the paper)",
    "infonce": "the open-world protocol's InfoNCE / supervised contrastive encoders, one space",
    "ow_bench": "the open-world benchmark's stages: features, heads, select, evaluate, report, tsne",
    "ow_report": "onnx/results/open_world_*.{json,md} and figures from the saved open-world results",
    "v2": "protocol v2 (issue 29): per-query results of every trained method, oracles, the report",
    "encoder_latency": "tract against onnxruntime latency of the image-encoder candidates",
    "bench_train": "cross-entropy training throughput of one encoder per batch size, on random tensors",
}


def usage() -> str:
    w = max(map(len, STAGES))
    return "\n".join(["usage: python -m vatcmr_train STAGE [ARGS...]   (python -m vatcmr_train STAGE --help)", "",
                      "stages:"] + [f"  {s:<{w}}  {line}" for s, line in STAGES.items()]) + "\n"


def stage_main(stage: str):
    """The `main(argv)` of a stage's module."""
    return importlib.import_module(f"{__package__}.{stage}").main


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if not argv or argv[0] in ("-h", "--help"):
        (sys.stdout if argv else sys.stderr).write(usage())
        return 0 if argv else 2
    stage, rest = argv[0], argv[1:]
    if stage not in STAGES:
        sys.stderr.write(f"python -m vatcmr_train: unknown stage {stage!r}\n\n" + usage())
        return 2
    config.load()
    stage_main(stage)(rest)
    return 0


if __name__ == "__main__":
    sys.exit(main())
