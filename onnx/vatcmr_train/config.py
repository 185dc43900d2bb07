"""The training side's configuration: one frozen `Config` built from the VAT_CMR_*
environment variables by `from_env()`, which the command-line entry
(`python -m vatcmr_train`, `__main__.main`) calls once through `load()`; and the
open-world benchmark's fixed definition (its methods, labels and seeds) that
ow_bench and ow_report share. Nothing reads the environment at import time: a
caller that never went through the entry (a test, a script) gets `from_env()`
on its first `current()`.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, replace
from pathlib import Path

from vatcmr.constants import PRESETS
from vatcmr.paths import cache_path


# Protocol v2's catalogues (onnx/PROTOCOL.md, "Protocol v2" and its amendments), by role; V2_BENCH_ROLES are
# also the open-world benchmark's under the tag "graded" (amendment 11 to v2: v1's baselines on v2's objects)
V2_CATALOGUES = {"train": "graded_train_seed0", "val": "graded_val_seed11", "val_robot": "graded_val_seed11_robot",
                 "train_robot50": "graded_train_seed0_robot50", "train_wide": "graded_train_seed0_wide",
                 "train_wider": "graded_train_seed0_wider", "train_wider_robot50": "graded_train_seed0_wider_robot50",
                 "train_widest": "graded_train_seed0_widest", "train_widest_robot50": "graded_train_seed0_widest_robot50",
                 "train_widest20": "graded_train_seed0_widest20",
                 "test": "graded_test_seed12",
                 "test_robot": "graded_test_seed12_robot", "test_harsh": "graded_test_seed12_harsh"}
V2_TAG = "graded"
V2_MODELS = Path(__file__).resolve().parents[1] / "models"
V2_BENCH_ROLES = ("train", "val", "val_robot", "test", "test_robot", "test_harsh")


@dataclass(frozen=True)
class OpenWorld:
    """Which open-world catalogues and encoder preset the benchmark's stages use."""

    tag: str            # VAT_CMR_OW_TAG (default gc150, amendment 12's frozen catalogue; empty: catalogue 1.0.0)
    preset_name: str    # VAT_CMR_OW_PRESET (default robot; amendment 9: robot-spectral)
    data: Path          # the catalogues: $VAT_CMR_DATA/protocol
    runs: Path          # the runs root (Config.runs)

    @property
    def preset(self):
        """The encoders' preset; an unknown name stops the stage that asks for it."""
        if self.preset_name not in PRESETS:
            raise SystemExit(f"VAT_CMR_OW_PRESET={self.preset_name}: no such preset (known: {', '.join(PRESETS)})")
        return PRESETS[self.preset_name]

    @property
    def preset_suffix(self) -> str:
        """Runs of any other preset than robot carry its name (`gt150_spectral_ow_sep_seed0`, `ow_gt150_spectral/`)."""
        return "" if self.preset.name == "robot" else "_" + self.preset.name.removeprefix("robot-")

    @property
    def run_prefix(self) -> str:
        """The encoder runs' name prefix (the shell drivers read it from here)."""
        return (f"{self.tag}_" if self.tag else "") + (f"{self.preset_suffix[1:]}_" if self.preset_suffix else "")

    @property
    def catalogues(self) -> dict:
        if self.tag == V2_TAG:   # protocol v2's catalogues, under their own names
            return {r: V2_CATALOGUES[r] for r in V2_BENCH_ROLES}
        p = f"{self.tag}_" if self.tag else ""
        return {"train": f"{p}train_seed0", "val": f"{p}val_seed1", "test": f"{p}test_seed2",
                "test_robot": f"{p}test_seed2_robot", "test_harsh": f"{p}test_seed2_harsh"}

    @property
    def root(self) -> Path:
        """The benchmark's directory under the runs root: ow_<tag> (ow for catalogue 1.0.0) and the preset suffix."""
        return self.runs / ((f"ow_{self.tag}" if self.tag else "ow") + self.preset_suffix)

    @property
    def joint_space(self) -> dict:
        """The joint-space (InfoNCE) methods and their encoders' preset (amendment 13: patch3 for vision and touch)."""
        return {"infonce": self.preset_name, "infonce_patch3": "robot-patch3", "supcon_patch3": "robot-patch3"}


@dataclass(frozen=True)
class Config:
    runs: Path            # VAT_CMR_RUNS, else $VAT_CMR_CACHE/runs: where a run named without a path lives
    tensor_cache: Path    # VAT_CMR_TENSOR_CACHE, else $VAT_CMR_CACHE/tensors
    threads: int          # VAT_CMR_THREADS (default 1): torch threads of a stage run without --threads
    ow: OpenWorld
    v2_models: Path = V2_MODELS   # VAT_CMR_V2_MODELS, else onnx/models: the bundles protocol v2 scores as its
    # shipped rows and `onnx/protocol_v2.sh ship` and `robust` replace (a copy keeps a dry run off onnx/models)


def from_env() -> Config:
    """The configuration of this process's environment (VAT_CMR_CACHE, else ~/.cache/vat-cmr, holds
    every directory that its own variable does not move)."""
    runs = cache_path("VAT_CMR_RUNS", "runs")
    return Config(runs=runs, tensor_cache=cache_path("VAT_CMR_TENSOR_CACHE", "tensors"),
                  threads=int(os.environ.get("VAT_CMR_THREADS", "1")),
                  ow=OpenWorld(tag=os.environ.get("VAT_CMR_OW_TAG", "gc150"),
                               preset_name=os.environ.get("VAT_CMR_OW_PRESET", "robot"),
                               data=cache_path("VAT_CMR_DATA", "data") / "protocol", runs=runs),
                  v2_models=Path(os.environ.get("VAT_CMR_V2_MODELS") or V2_MODELS))


_current: Config | None = None


def load() -> Config:
    """Read the environment (the entry point calls this once) and make it the current configuration."""
    global _current
    _current = from_env()
    return _current


def current() -> Config:
    """The configuration `load()` read, or, for a caller that did not go through the entry, `load()`'s now."""
    return _current if _current is not None else load()


def use_open_world(tag: str, preset_name: str) -> Config:
    """Make the current configuration's open-world benchmark that of `tag` and `preset_name` (protocol v2 runs
    v1's baselines on its own catalogues this way, whatever VAT_CMR_OW_TAG says) and return it."""
    global _current
    _current = replace(current(), ow=replace(current().ow, tag=tag, preset_name=preset_name))
    return _current


# ----------------------------------------------------------------- the open-world benchmark
def root() -> Path:
    """The benchmark's directory (OpenWorld.root), created."""
    d = current().ow.root
    d.mkdir(parents=True, exist_ok=True)
    return d


def selection_path() -> Path:
    return root() / "selection.json"


SEEDS = (0, 1, 2)
SEED_FREE = {"cca"}   # one deterministic fit: one "seed"

# method -> its settings (the tuning budget, at most 3), each a dict of arguments
METHODS = {
    "vatcmr_single": [{"fusion": "attention", "dominant": "audio"}, {"fusion": "attention", "dominant": "image"}],
    "vatcmr_tokens": [{"fusion": "tokens"}],      # dominant: VAT-CMR single-token's choice (amendment 3)
    "concat": [{"fusion": "concat"}],
    "objectfolder_own": [{"lam": 0.01}, {"lam": 0.1}, {"lam": 1.0}],
    "objectfolder_shared": [{"lam": 0.01}, {"lam": 0.1}, {"lam": 1.0}],
    "knn_ce": [{}],
    "cca": [{"components": 10}, {"components": 20}, {"components": 40}],
    "infonce": [{}],
    "attributes": [{}],
    "infonce_patch3": [{}],   # amendment 13: InfoNCE's schedule, the patch3 image backbone
    "joint": [{"fusion": "attention", "dominant": "joint"}],   # amendment 14: no dominant modality
    "supcon_patch3": [{}],    # amendment 15: infonce_patch3 with the labels' positives (supervised contrast)
}
LABELS = {
    "vatcmr_single": "VAT-CMR, paper-literal single-token attention",
    "vatcmr_tokens": "VAT-CMR, attention over token sequences",
    "concat": "VAT-CMR with concatenation fusion",
    "objectfolder_own": "ObjectFolder-style (DSCMR), own encoders",
    "objectfolder_shared": "ObjectFolder-style (DSCMR), VAT-CMR's encoders",
    "knn_ce": "kNN on cross-entropy features (class posteriors)",
    "cca": "CCA (raw features)",
    "infonce": "InfoNCE, label-free, one space",
    "infonce_patch3": "InfoNCE with the patch3 image encoders (runtime candidate)",
    "attributes": "kNN on attribute posteriors (shape kind, material, size, wall)",
    "joint": "VAT-CMR with the joint loss (no dominant modality), single-token attention",
    "supcon_patch3": "Supervised contrastive (object labels as positives), patch3 encoders, one space",
}
