"""The cross-entropy stage keeps its best validation epoch and resumes from its last."""
import types

import numpy as np
import torch
import torch.nn.functional as F

from vatcmr_train.stages import train_ce


class TinyTensors(dict):
    """What train_ce reads: tensors["train"] with .n and .labels, and batch()."""

    def __init__(self, n=40):
        rng = np.random.default_rng(0)
        x = rng.standard_normal((n, 3)).astype(np.float32)
        self["train"] = types.SimpleNamespace(n=n, labels=(x[:, 0] > 0).astype(np.int64), x=x)

    def batch(self, split, idx, mods):
        return {"m": torch.from_numpy(split.x[idx])}


def run(ckpt, epochs, accs, log):
    torch.manual_seed(0)
    modules = {"lin": torch.nn.Linear(3, 2)}
    seen, start = [], []

    def loss_fn(mo, inp, y):
        if not start:
            start.append({k: v.clone() for k, v in mo["lin"].state_dict().items()})
        return F.cross_entropy(mo["lin"](inp["m"]), y)

    def val_fn(mo):
        seen.append({k: v.clone() for k, v in mo["lin"].state_dict().items()})
        return {"val_acc": accs[len(seen) - 1]}

    hist = train_ce(TinyTensors(), ckpt, modules, ("m",), loss_fn, epochs, 8, 1e-2, log.append, val_fn=val_fn)
    return modules, hist, seen, start


def same(a, b):
    return all(torch.equal(a[k], b[k]) for k in a)


def test_the_best_validation_epoch_is_the_output_and_the_last_one_is_kept_for_resuming(tmp_path):
    ckpt, log = tmp_path / "ce.pt", []
    modules, hist, seen, _ = run(ckpt, 3, [0.5, 0.9, 0.7], log)
    assert [h["val_acc"] for h in hist] == [0.5, 0.9, 0.7]
    assert same(modules["lin"].state_dict(), seen[1]) and not same(seen[1], seen[2])
    assert any("keeping epoch 1" in line for line in log)
    st = torch.load(ckpt, weights_only=False)
    assert st["done"] and st["best"]["epoch"] == 1
    assert same(st["modules"]["lin"], seen[1]) and same(st["last"]["lin"], seen[2])
    # A finished stage is not retrained: its output comes back as it was.
    again, hist2, seen2, _ = run(ckpt, 3, [0.0] * 3, log)
    assert not seen2 and hist2 == hist and same(again["lin"].state_dict(), seen[1])
    # A longer schedule continues from the last epoch, and the best so far still counts.
    longer, hist3, seen3, start = run(ckpt, 4, [0.6], log)
    assert len(hist3) == 4 and len(seen3) == 1
    assert same(start[0], seen[2])  # training went on from epoch 2's weights
    assert same(longer["lin"].state_dict(), seen[1])  # 0.6 < 0.9: epoch 1 stays the output


def test_the_last_epoch_is_the_output_when_it_is_the_best(tmp_path):
    modules, _, seen, _ = run(tmp_path / "ce.pt", 2, [0.5, 0.8], [])
    assert same(modules["lin"].state_dict(), seen[1])
