"""Growth of ||x|| (certificate coordinates) between R checkpoints m resets apart, along the 48
simulated runs: max ratio and the share of pairs that grow, per lag m."""
import sys

import numpy as np
from common import load, record, starts

name = sys.argv[1]
zl, _, _ = load(name)
x0 = starts(name)
Phi, J, c = zl.Phi, zl.J, zl.c
R, n = x0.shape
recs = record(zl, x0, 2000)
lognorm = [[np.log(np.linalg.norm(q[1])) + q[2] for q in rec] for rec in recs]
samples = [[q[0] for q in rec] for rec in recs]
for m in (1, 2, 3, 4, 6, 8, 12, 16, 24, 32, 48, 64):
    d = np.concatenate([np.array(ln[m:]) - np.array(ln[:-m]) for ln in lognorm])
    print(f"lag {m:3d} resets: max ||x_(k+m)||/||x_k|| = {np.exp(d.max()):.4g}, "
          f"growing pairs {100 * np.mean(d > 0):.1f} %")
# by samples instead of resets: checkpoints at least L samples apart
for L in (25, 50, 100, 200, 400):
    ds = []
    for ln, sm in zip(lognorm, samples, strict=False):
        ln, sm = np.array(ln), np.array(sm)
        idx = np.searchsorted(sm, sm + L)
        ok = idx < len(sm)
        ds.append(ln[idx[ok]] - ln[ok])
    d = np.concatenate(ds)
    print(f"first checkpoint >= {L} samples later: max ratio {np.exp(d.max()):.4g}, growing "
          f"{100 * np.mean(d > 0):.1f} %")
