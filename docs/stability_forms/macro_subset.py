"""Macro form on a subset: checkpoints only at resets that end an interval >= 2 (kind R) or after
K consecutive 1-intervals (kind C). Transitions: k ones then one interval j (k = 0..K-1, j in
js) R->R and C->R; K ones R->C, C->C."""
import sys
import time

import numpy as np
from common import load
from paths import path_transition

from cloc_cli.stability.reset_map_lmi import _solve_lmi, lmi_size

name, js, K = sys.argv[1], [int(s) for s in sys.argv[2].split(",")], int(sys.argv[3])
share = len(sys.argv) > 4 and sys.argv[4] == "share"
zl, _, _ = load(name)
Ck = "R" if share else "C"
trs = []
for src in (["R"] if share else ["R", "C"]):
    for k in range(K):
        for j in js:
            trs.append(path_transition(zl, [1] * k + [j], src, "R"))
    trs.append(path_transition(zl, [1] * K, src, Ck))
sz = lmi_size(trs, zl.n)
print(name, js, "K", K, len(trs), "transitions", sz, flush=True)
t0 = time.time()
sol = _solve_lmi(trs, zl.n, t_min=1e-6)
print("status", sol.status, "t", sol.t, f"{time.time() - t0:.1f} s", flush=True)
if sol.duals.sum() > 0:
    w = sol.duals / sol.duals.sum()
    o = np.argsort(-w)[:8]
    print("dual weight", [(trs[q].kind_in, trs[q].rows, round(float(w[q]), 3)) for q in o])
