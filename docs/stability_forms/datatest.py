"""Necessary test of a certificate form on simulated data: does some family of quadratic forms
(kinds given by the form as a function of the interval history) decrease at every recorded
checkpoint pair of the simulations? (an SDP in P alone: one PSD cone per kind, one linear
constraint per pair). Infeasible here => the form is infeasible, whatever the sign rows or the
S-procedure, because real trajectories violate it.

usage: S=SCS datatest.py LOOP FORM [unused] [max_pairs]  (maximises t with I <= P <= 1e6 I)
FORM: single | memory | future | memory2 | skip1 (no checkpoint after a 1-interval) |
      skipshort:L (checkpoints only after intervals >= L)"""
import os
import sys
import time

import cvxpy as cp
import numpy as np
from common import load, record, starts

name, form = sys.argv[1], sys.argv[2]
eps = float(sys.argv[3]) if len(sys.argv) > 3 else 1e-6
zl, _, _ = load(name)
x0 = starts(name)
Phi, J, c = zl.Phi, zl.J, zl.c
R, n = x0.shape
K = 2000


def cls(j):
    return j if j <= 8 else 99


recs = record(zl, x0, K)
# recs[r][i] = (sample of reset i, unit state one sample before it, its log scale, interval
# ending at reset i (0 for the first)); the interval *starting* at reset i is recs[r][i+1][3]
pairs = []   # (kind_a, xa, kind_b, xb scaled relative to xa)
for rec in recs:
    ints = [q[3] for q in rec]
    ck = []
    for i in range(1, len(rec) - 1):
        prev, nxt = ints[i], ints[i + 1]
        prev2 = ints[i - 1] if i >= 2 else 0
        if form == "single":
            kind = "R"
        elif form == "memory":
            kind = f"p{cls(prev)}"
        elif form == "future":
            kind = f"f{cls(nxt)}"
        elif form == "memory2":
            kind = f"p{cls(prev2)}_{cls(prev)}"
        elif form == "skip1":
            if prev == 1:
                continue
            kind = "R"
        elif form.startswith("skipshort"):
            L = int(form.split(":")[1])
            if prev < L:
                continue
            kind = "R"
        elif form.startswith("skipmem"):     # skip 1s, kind = class of previous kept interval
            if prev == 1:
                continue
            kind = f"p{cls(prev)}"
        ck.append((kind, rec[i][1], rec[i][2]))
    for (ka, xa, la), (kb, xb, lb) in zip(ck[:-1], ck[1:], strict=False):
        pairs.append((ka, xa, kb, xb * np.exp(lb - la)))
kinds = sorted({p[0] for p in pairs} | {p[2] for p in pairs})
print(name, form, len(pairs), "pairs", len(kinds), "kinds", flush=True)
rng = np.random.default_rng(0)
nmax = int(sys.argv[4]) if len(sys.argv) > 4 else 4000
if len(pairs) > nmax:
    pairs = [pairs[i] for i in sorted(rng.choice(len(pairs), nmax, replace=False))]
print("using", len(pairs), "pairs; largest |x_b|", max(np.linalg.norm(p[3]) for p in pairs))
t = cp.Variable()
P = {k: cp.Variable((n, n), symmetric=True) for k in kinds}
cons = [P[k] >> np.eye(n) for k in kinds] + [P[k] << 1e6 * np.eye(n) for k in kinds]
for ka in kinds:
    for kb in kinds:
        sel = [p for p in pairs if p[0] == ka and p[2] == kb]
        if not sel:
            continue
        Xa = np.array([p[1] for p in sel])
        Xb = np.array([p[3] for p in sel])
        # x_a' P_a x_a - x_b' P_b x_b >= eps |x_a|^2 (x_a unit)
        va = cp.sum(cp.multiply(Xa @ P[ka], Xa), axis=1)
        vb = cp.sum(cp.multiply(Xb @ P[kb], Xb), axis=1)
        cons.append(va - vb >= t)
t0 = time.time()
prob = cp.Problem(cp.Maximize(t), cons)
try:
    # S=SCS selects the solver (Clarabel ends in NumericalError on these data problems)
    prob.solve(solver=getattr(cp, os.environ.get("S", "CLARABEL")),
               verbose=bool(int(os.environ.get("V", "0"))))
except Exception as exc:  # noqa: BLE001
    print("solver error", exc)
print(form, "status", prob.status, "t*", t.value, f"{time.time() - t0:.1f} s")
