"""The cross-entropy stage keeps its best validation epoch and resumes from its last; the
triplet stage fine-tunes an encoder when asked, and never ships worse than its start."""
import types

import numpy as np
import pytest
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


# ------------------------------------------------------------ triplet stage with a fine-tuned encoder
class PairTensors(dict):
    """Image-side stand-in for train_triplet: 'vision' rows are 8-d inputs of a linear encoder."""

    def __init__(self, n_per=(12, 6), classes=4, seed=0):
        rng = np.random.default_rng(seed)
        centres = rng.standard_normal((classes, 8)).astype(np.float32) * 3
        for split, k in zip(("train", "val"), n_per):
            y = np.repeat(np.arange(classes), k)
            x = centres[y] + rng.standard_normal((len(y), 8)).astype(np.float32)
            self[split] = types.SimpleNamespace(n=len(y), labels=y, vision=x)

    def batch(self, split, idx, mods):
        return {m: torch.from_numpy(getattr(split, m)[np.asarray(idx)]) for m in mods}


def triplet_setup(seed=0):
    from vatcmr.constants import FEATURE_DIM
    t = PairTensors(seed=seed)
    rng = np.random.default_rng(seed + 1)
    proto = rng.standard_normal((4, FEATURE_DIM)).astype(np.float32)
    feats, labels = {}, {}
    for s in ("train", "val"):
        y = t[s].labels
        labels[s] = y
        noise = lambda: 0.3 * rng.standard_normal((len(y), FEATURE_DIM)).astype(np.float32)
        feats[s] = {"touch": proto[y] + noise(), "audio": proto[y] + noise(),
                    "vision": np.zeros((len(y), FEATURE_DIM), np.float32)}  # stale: the encoder replaces it
    torch.manual_seed(seed)
    return t, feats, labels, torch.nn.Linear(8, FEATURE_DIM)


def test_a_fine_tuned_encoder_learns_through_the_triplet_loss_and_resumes(tmp_path):
    from vatcmr_train.stages import train_triplet
    t, feats, labels, enc = triplet_setup()
    w0 = enc.weight.detach().clone()
    log = []
    head, hist, best = train_triplet(feats, labels, ("touch", "audio"), tmp_path / "ft.pt", log.append, epochs=2,
                                     batch=8, lr=1e-3, mining="batch-hard", encoders={"vision": enc}, tensors=t)
    assert len(hist) == 2 and not torch.equal(enc.weight, w0)  # gradients reached the encoder
    st = torch.load(tmp_path / "ft.pt", weights_only=False)
    assert st["best"]["epoch"] == best and torch.equal(st["best"]["encoders"]["vision"]["weight"], enc.weight)
    # the vision queries now retrieve their class among the touch+audio gallery
    assert hist[-1]["val_mean"] > 0.5, hist
    # a longer schedule resumes: one more epoch, starting from the checkpoint
    _, hist3, _ = train_triplet(feats, labels, ("touch", "audio"), tmp_path / "ft.pt", log.append, epochs=3,
                                batch=8, lr=1e-3, mining="batch-hard", encoders={"vision": enc}, tensors=t)
    assert len(hist3) == 3 and hist3[:2] == hist and any("resume ft.pt: epoch 2" in line for line in log)
    with pytest.raises(ValueError, match="image tensors"):
        train_triplet(feats, labels, ("touch", "audio"), tmp_path / "x.pt", log.append, epochs=1,
                      encoders={"vision": enc})


def test_the_starting_point_stays_the_output_when_no_epoch_beats_it(tmp_path, monkeypatch):
    import vatcmr_train.stages as st_mod
    from vatcmr_train.stages import BundleHead, train_triplet
    t, feats, labels, enc = triplet_setup()
    w0 = {k: v.clone() for k, v in enc.state_dict().items()}
    init = BundleHead(("touch", "audio")).state_dict()
    scores = iter([0.9, 0.5, 0.4])  # start, epoch 0, epoch 1
    monkeypatch.setattr(st_mod, "evaluate_head",
                        lambda *a, **k: {"vision->audio": {"map_at_5": next(scores), "map": 0.0}})
    log = []
    head, hist, best = train_triplet(feats, labels, ("touch", "audio"), tmp_path / "ft.pt", log.append, epochs=2,
                                     batch=8, lr=1e-2, encoders={"vision": enc}, tensors=t, init_head=init)
    assert best == -1 and [h["val_mean"] for h in hist] == [0.5, 0.4]
    assert all(torch.equal(enc.state_dict()[k], w0[k]) for k in w0)       # the encoder is back at its start
    assert all(torch.equal(head.state_dict()[k], init[k]) for k in init)  # and so is the head
    assert not enc.training and not head.training
