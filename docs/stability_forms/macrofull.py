"""The macro form (k < K consecutive 1-sample intervals merged into the next interval; after K
of them a checkpoint of its own kind C) over every interval 2..N of the R->R part of the
certificate (no T checkpoints, tails or exact zeros: a relaxation of the full certificate, but
with the library's 16 spread sign rows on long intervals, a conservative one there).

usage: macrofull.py LOOP N K [rounds]"""
import sys
import time

import numpy as np
from common import load
from forms import check
from paths import path_transition

from cloc_cli.stability.reset_map_lmi import _solve_lmi, default_rows, estimate_seconds, lmi_size

name, N, K = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
rounds = int(sys.argv[4]) if len(sys.argv) > 4 else 2
zl, _, _ = load(name)


def rows(j):
    return default_rows(j, 16)


def build(zl):
    trs = []
    for src in ("R", "C"):
        for k in range(K):
            for j in range(2, N + 1):
                trs.append(path_transition(zl, [1] * k + [j], src, "R", rows))
        trs.append(path_transition(zl, [1] * K, src, "C", rows))
    return trs


trs = build(zl)
print(name, f"N = {N}, K = {K}:", len(trs), "transitions", lmi_size(trs, zl.n),
      f"estimate {estimate_seconds(trs, zl.n):.0f} s", flush=True)
for r in range(rounds):
    t0 = time.time()
    sol = _solve_lmi(trs, zl.n, accept_unfinished=True, max_iter=120)
    print(f"round {r}: {sol.status} t = {sol.t:.5g}, {time.time() - t0:.1f} s", flush=True)
    if sol.P is None:
        break
    per = check(zl, trs, sol.P, sol.U)
    q = int(np.argmin(per))
    print(f"  numpy margin {per.min():.3g} at {trs[q].kind_in} {trs[q].rows}", flush=True)
    if per.min() > 1e-9:
        print("  FEASIBLE (numpy-checked)")
        break
    # re-centre on the mean of the forms (each scaled to lambda_min = 1): C needs it too
    Pk = sum(v / np.linalg.eigvalsh((v + v.T) / 2)[0] for v in sol.P.values())
    Pk = (Pk + Pk.T) / 2
    print(f"  re-centre on the mean form (cond {np.linalg.cond(Pk):.3g})", flush=True)
    zl = zl.transformed(np.linalg.cholesky(Pk / np.linalg.eigvalsh(Pk)[0]).T)
    trs = build(zl)
