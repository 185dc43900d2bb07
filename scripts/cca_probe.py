# Quick CCA difficulty probe on (part of) a dataset: gallery / query halves of what exists.
import sys, os, glob, numpy as np, wave
from PIL import Image
from sklearn.cross_decomposition import CCA
from sklearn.decomposition import PCA
root = sys.argv[1]; split = sys.argv[2] if len(sys.argv) > 2 else 'train'; per = int(sys.argv[3]) if len(sys.argv) > 3 else 60
objs = sorted(os.listdir(f'{root}/vision/{split}'))
def img(p, s=24):
    return np.asarray(Image.open(p).convert('RGB').resize((s, s), Image.BILINEAR), dtype=np.float32).ravel() / 255
def aud(p):
    w = wave.open(p); x = np.frombuffer(w.readframes(w.getnframes()), dtype=np.int16).astype(np.float32) / 32768
    x = x[:16384]; spec = np.abs(np.fft.rfft(x * np.hanning(len(x))))
    bins = np.array_split(spec[: len(spec) // 2], 256)
    return np.log1p(np.array([b.mean() for b in bins]) * 100)
X = {m: [] for m in 'vta'}; y = []
for li, o in enumerate(objs):
    n = 0
    for i in range(10000):
        fs = [f'{root}/vision/{split}/{o}/{i}.png', f'{root}/touch/{split}/{o}/{i}.png', f'{root}/audio/{split}/{o}/{i}.wav']
        if not all(os.path.exists(f) and os.path.getsize(f) > 0 for f in fs): break
        try:
            X['v'].append(img(fs[0])); X['t'].append(img(fs[1])); X['a'].append(aud(fs[2])); y.append(li)
        except Exception: break
        n += 1
        if n >= per: break
y = np.array(y); X = {k: np.array(v) for k, v in X.items()}
print('samples', len(y), 'per object', np.bincount(y))
rng = np.random.default_rng(0); idx = rng.permutation(len(y)); q, g = idx[: len(y) // 4], idx[len(y) // 4:]
def mapk(qe, ge, ql, gl, k=5):
    d = ((qe[:, None, :] - ge[None, :, :]) ** 2).sum(-1); order = np.argsort(d, 1)[:, :k]; rel = gl[order] == ql[:, None]
    prec = np.cumsum(rel, 1) / np.arange(1, k + 1); ap = (prec * rel).sum(1) / np.maximum(rel.sum(1), 1); return ap.mean()
names = {'v': 'vision', 't': 'touch', 'a': 'audio'}
P = {}
for m in 'vta':
    P[m] = PCA(64, random_state=0).fit(X[m][g])
for a in 'vta':
    for b in 'vta':
        if a >= b: continue
        xa, xb = P[a].transform(X[a]), P[b].transform(X[b])
        cca = CCA(n_components=16, max_iter=2000).fit(xa[g], xb[g])
        ua, ub = cca.transform(xa, xb)
        print(f'{names[a]}->{names[b]} MAP@5 {mapk(ua[q], ub[g], y[q], y[g]):.3f}   {names[b]}->{names[a]} {mapk(ub[q], ua[g], y[q], y[g]):.3f}')
# within-modality nearest neighbour (how separable each modality is on its own)
for m in 'vta':
    z = P[m].transform(X[m]); print(f'{names[m]}->{names[m]} (raw PCA) MAP@5 {mapk(z[q], z[g], y[q], y[g]):.3f}')
