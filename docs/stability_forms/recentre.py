"""Repeated re-centring: maximise t with I <= P <= p_max I; if t <= 0, move to the coordinates
in which the iterate's form of kind KIND is (a multiple of) the identity and solve again. Each
round lets P spread a further p_max beyond the previous shape. Ends with the numpy check of
the last point (margins per transition, clipped multipliers).

usage: recentre.py LOOP FORM JS [rounds] [kind]  (FORM as forms.py; JS 'all' = 1..N)"""
import sys
import time

import numpy as np
from common import load
from forms import build, check

from cloc_cli.stability.reset_map_lmi import _solve_lmi, lmi_size

name, form = sys.argv[1], sys.argv[2]
zl, _, _ = load(name)
js = (list(range(1, 50)) if sys.argv[3] == "all" else [int(s) for s in sys.argv[3].split(",")])
rounds = int(sys.argv[4]) if len(sys.argv) > 4 else 4
kind = sys.argv[5] if len(sys.argv) > 5 else None
Ttot = np.eye(zl.n)
KM = int(__import__("os").environ.get("K", "3"))  # macro: consecutive 1s merged
trs = build(zl, form, js, KM)
print(name, form, f"{len(js)} intervals", len(trs), "transitions", lmi_size(trs, zl.n), flush=True)
for r in range(rounds):
    t0 = time.time()
    sol = _solve_lmi(trs, zl.n, t_min=None, accept_unfinished=True, max_iter=150)
    print(f"round {r}: {sol.status} t = {sol.t:.4g}, {time.time() - t0:.1f} s", flush=True)
    if sol.P is None:
        break
    per = check(zl, trs, sol.P, sol.U)
    print(f"  numpy margin {per.min():.3g} at {trs[int(np.argmin(per))].label}"
          f" {trs[int(np.argmin(per))].rows}", flush=True)
    if per.min() > 1e-9:
        print("  FEASIBLE (numpy-checked); total coordinate cond", f"{np.linalg.cond(Ttot):.3g}")
        break
    if kind == "avg":      # the mean of the forms, each scaled to lambda_min = 1
        k0 = "avg"
        Pk = sum(v / np.linalg.eigvalsh((v + v.T) / 2)[0] for v in sol.P.values())
        Pk = (Pk + Pk.T) / 2
    else:
        k0 = kind or max(sol.P, key=lambda k: np.linalg.cond(sol.P[k]))
        Pk = (sol.P[k0] + sol.P[k0].T) / 2
    L = np.linalg.cholesky(Pk / np.linalg.eigvalsh(Pk)[0]).T
    print(f"  re-centre on {k0} (cond {np.linalg.cond(Pk):.3g})", flush=True)
    zl = zl.transformed(L)
    Ttot = L @ Ttot
    trs = build(zl, form, js, KM)
