"""A tiny synthetic dataset in the generator's layout (for tests without the real one)."""
import csv
import json
import wave
from pathlib import Path

import numpy as np
from PIL import Image

HEADER = ["split", "object", "label", "index", "camera_x", "camera_y", "camera_z", "light_x", "light_y",
          "light_z", "audio_x", "audio_y", "audio_z", "force_x", "force_y", "force_z", "touch_x", "touch_y",
          "touch_z", "gel_theta", "gel_phi", "gel_d"]


def write_wav(path, x, sr):
    x16 = np.clip(np.round(x * 32767), -32768, 32767).astype("<i2")
    with wave.open(str(path), "wb") as w:
        w.setnchannels(1); w.setsampwidth(2); w.setframerate(sr)
        w.writeframes(x16.tobytes())


def make_fake_dataset(root, n=(6, 2, 2), size=40, sr=8000, duration=0.3, n_objects=20, seed=0):
    root = Path(root)
    rng = np.random.default_rng(seed)
    rows = []
    objs = [f"obj{k:02d}" for k in range(n_objects)]
    for split, cnt in zip(("train", "val", "test"), n):
        for lab, obj in enumerate(objs):
            for i in range(cnt):
                col = np.array([(lab * 37) % 255, (lab * 91) % 255, (lab * 53) % 255], np.float32)
                img = np.clip(col + rng.normal(0, 25, (size, size, 3)), 0, 255).astype(np.uint8)
                r = 4 + lab % 8
                img[size // 2 - r:size // 2 + r, size // 2 - r:size // 2 + r] = 255 - col
                tac = np.clip(128 + (lab - 10) * 8 + rng.normal(0, 20, (size, size, 3)), 0, 255).astype(np.uint8)
                for mod, arr in (("vision", img), ("touch", tac)):
                    p = root / mod / split / obj
                    p.mkdir(parents=True, exist_ok=True)
                    Image.fromarray(arr).save(p / f"{i}.png")
                t = np.arange(int(sr * duration)) / sr
                x = 0.5 * np.sin(2 * np.pi * (200 + 60 * lab) * t) * np.exp(-t * 5) + rng.normal(0, 0.02, t.size)
                p = root / "audio" / split / obj
                p.mkdir(parents=True, exist_ok=True)
                write_wav(p / f"{i}.wav", x, sr)
                rows.append([split, obj, lab, i] + [0.0] * 18)
    with open(root / "samples.csv", "w", newline="") as f:
        w = csv.writer(f); w.writerow(HEADER); w.writerows(rows)
    manifest = {"generator_version": "fake", "seed": seed, "image_size": size, "sample_rate_hz": sr,
                "duration_s": duration, "splits": dict(zip(("train", "val", "test"), n)),
                "objects": [{"id": o, "label": k} for k, o in enumerate(objs)]}
    (root / "manifest.json").write_text(json.dumps(manifest))
    return root
