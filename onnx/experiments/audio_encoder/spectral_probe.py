"""Audio's own transfer with no learning at all, on the validation objects only:
kNN MAP@5 (K = 5, audio queries against audio galleries) of the fixed
log-spectrum layer of the `spectral` audio encoder (vatcmr.model.LogSpectrum),
its log power averaged over the clip's frames (one spectrum per clip) or over
8 equal time segments (a spectrum and its decay). Each feature is standardised
with the gallery's mean and standard deviation. Compare with the trained
`small` encoder's same-modality MAP@5 on the same objects (train.log of the
sep encoders, `val_objects_map5`). Written for amendment 9 (onnx/README.md).

    cd onnx && PYTHONPATH=. python experiments/audio_encoder/spectral_probe.py DATA_DIR
"""
import json
import sys

import numpy as np
import torch

from vatcmr.constants import PRESETS
from vatcmr.metrics import per_query_ap
from vatcmr.model import LogSpectrum
from vatcmr_train.tensors import load_tensors


def features(front, audio, bins):
    out = []
    with torch.no_grad():
        for s in range(0, len(audio), 256):
            x = torch.from_numpy(np.array(audio[s:s + 256], np.float32)).unsqueeze(1)
            lp = front(x)                                        # [B, bands, frames]
            n, c, t = lp.shape
            seg = t // bins
            out.append(lp[:, :, :seg * bins].reshape(n, c, bins, seg).mean(3).flatten(1).numpy())
    return np.concatenate(out)


def main(data_dir):
    preset = PRESETS["robot"]
    t = load_tensors(data_dir, preset)
    front = LogSpectrum(preset.sample_rate_hz).eval()
    res = {"data": str(data_dir)}
    for bins in (1, 8):
        g = features(front, t["train"].audio, bins)
        q = features(front, t["test"].audio, bins)
        mu, sd = g.mean(0), g.std(0) + 1e-6
        ap5, _ = per_query_ap((q - mu) / sd, t["test"].labels, (g - mu) / sd, t["train"].labels, full=False)
        res[f"map_at_5_bins{bins}"] = round(float(ap5.mean()), 4)
    print(json.dumps(res))


if __name__ == "__main__":
    main(sys.argv[1])
