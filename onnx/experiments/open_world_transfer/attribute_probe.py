"""Validation objects only: how much of the training objects' physical attributes
each modality's cross-entropy features carry to objects never trained on.

Per modality, an MLP (200-256-classes, Adam 1e-3, 1,500 batches of 256) on the
frozen seed-0 `sep` features of the training objects predicts shape kind (10),
material (7) and the quartile of size and of wall thickness (class boundaries
from the training objects); accuracy on the validation objects' 2,250 test
samples, beside the training accuracy and the validation majority class.

    cd onnx && VAT_CMR_OW_TAG= PYTHONPATH=. python experiments/open_world_transfer/attribute_probe.py

(VAT_CMR_OW_TAG= selects catalogue 1.0.0; the default is the coupled catalogue of amendment 4.)
"""
import json, numpy as np, torch, torch.nn.functional as F
from pathlib import Path
from vatcmr_train import config
from vatcmr_train.ow_bench import Features
OW = config.load().ow
torch.set_num_threads(1)
fe=Features()
def attrs(cat, ref=None):
    objs=json.loads((OW.data/OW.catalogues[cat]/"manifest.json").read_text())["objects"]
    kinds = ref["kinds"] if ref else sorted({o["procedural"]["kind"] for o in objs})
    mats = ref["mats"] if ref else sorted({o["procedural"]["material"] for o in objs})
    size=np.array([o["size_m"] for o in objs]); wall=np.array([o["thickness_m"] for o in objs])
    qsz = ref["qsz"] if ref else np.quantile(size,[.25,.5,.75]); qw = ref["qw"] if ref else np.quantile(wall,[.25,.5,.75])
    a=np.stack([[kinds.index(o["procedural"]["kind"]) for o in objs],[mats.index(o["procedural"]["material"]) for o in objs],np.searchsorted(qsz,size,side="right"),np.searchsorted(qw,wall,side="right")],1)
    return a, {"kinds":kinds,"mats":mats,"qsz":qsz,"qw":qw}
A_tr, ref = attrs("train"); A_va,_ = attrs("val", ref)
print("kinds", ref["kinds"], "mats", ref["mats"])
tr=fe.sep(0,"train","train"); va=fe.sep(0,"val","test")
ytr=A_tr[fe.tensors("train")["train"].labels]; yva=A_va[fe.tensors("val")["test"].labels]
sizes=[int(A_tr[:,j].max())+1 for j in range(4)]
for m in ("vision","touch","audio"):
    torch.manual_seed(0)
    h=torch.nn.Sequential(torch.nn.Linear(200,256),torch.nn.ReLU(),torch.nn.Linear(256,sum(sizes)))
    opt=torch.optim.Adam(h.parameters(),1e-3); x=torch.from_numpy(tr[m]); y=torch.from_numpy(ytr)
    rng=np.random.default_rng(0)
    for step in range(1500):
        idx=torch.from_numpy(rng.integers(0,len(y),256)); parts=torch.split(h(x[idx]),sizes,1)
        loss=sum(F.cross_entropy(z,y[idx,j]) for j,z in enumerate(parts)); opt.zero_grad(); loss.backward(); opt.step()
    with torch.no_grad():
        parts=torch.split(h(torch.from_numpy(va[m])),sizes,1)
        acc=[float((z.argmax(1).numpy()==yva[:,j]).mean()) for j,z in enumerate(parts)]
        ptr=torch.split(h(x[:5000]),sizes,1); acct=[float((z.argmax(1).numpy()==ytr[:5000,j]).mean()) for j,z in enumerate(ptr)]
    prior=[float(np.bincount(yva[:,j]).max()/len(yva)) for j in range(4)]
    print(m, "val-object acc kind/material/size/wall", np.round(acc,3), "train", np.round(acct,3), "majority", np.round(prior,3))
