"""Build transition sets of the candidate forms on a subset of intervals, solve max t with
I <= P <= p_max I (always feasible: t* > 0 iff the form is feasible within the bounds), and
check the returned point with numpy (min eigenvalue of every Q_q, clipped multipliers).

usage: forms.py LOOP FORM JS [p_max] [K]
FORM: single | memory | future | macro (K consecutive 1s merged, tail kind C) | macro2 (as
macro, and kinds indexed by the previous long interval class)"""
import sys
import time

import numpy as np
from common import load
from paths import path_map_rows, path_transition

from cloc_cli.stability.reset_map_lmi import Transition, _solve_lmi, lmi_size


def build(zl, form, js, K=3):
    trs = []
    if form == "single":
        for j in js:
            trs.append(path_transition(zl, [j], "R", "R"))
    elif form == "memory":
        for a in js:
            for b in js:
                trs.append(path_transition(zl, [b], f"R{a}", f"R{b}"))
    elif form == "future":
        for a in js:
            for b in js:
                M, _ = path_map_rows(zl, [a])
                _, E = path_map_rows(zl, [a, b])
                trs.append(Transition("PATH", 1, f"R{a}", f"R{b}", M, (a, b), E))
    elif form == "twostep":
        for a in js:
            for b in js:
                trs.append(path_transition(zl, [a, b], "R", "R"))
    elif form == "twostep_mem":     # two-step, kind by the class of the first interval
        for a in js:
            for b in js:
                for cc in js:
                    M, _ = path_map_rows(zl, [a, b])
                    _, E = path_map_rows(zl, [a, b, cc])
                    trs.append(Transition("PATH", 2, f"R{a}", f"R{cc}", M, (a, b, cc), E))
    elif form in ("macro", "macroshare"):
        # consecutive 1-sample intervals merged into the next interval; after K of them a
        # checkpoint of kind C (macroshare: kind R itself)
        longs = [j for j in js if j != 1]
        cname = "R" if form == "macroshare" else "C"
        for src in ("R",) if form == "macroshare" else ("R", "C"):
            for k in range(K):
                for j in longs:
                    trs.append(path_transition(zl, [1] * k + [j], src, "R"))
            trs.append(path_transition(zl, [1] * K, src, cname))
    return trs


def check(zl, trs, P, U):
    per = []
    for tr, Uq in zip(trs, U, strict=False):
        Q = P[tr.kind_in] - tr.M.T @ P[tr.kind_out] @ tr.M
        if tr.E is not None:
            Q = Q - tr.E.T @ np.clip(Uq, 0, None) @ tr.E
        lam = np.linalg.eigvalsh((Q + Q.T) / 2).min() / np.linalg.eigvalsh(P[tr.kind_in]).max()
        per.append(lam)
    return np.array(per)


if __name__ == "__main__":
    name, form = sys.argv[1], sys.argv[2]
    js = [int(s) for s in sys.argv[3].split(",")]
    p_max = float(sys.argv[4]) if len(sys.argv) > 4 else 1e6
    K = int(sys.argv[5]) if len(sys.argv) > 5 else 3
    zl, _, _ = load(name)
    trs = build(zl, form, js, K)
    print(name, form, js, f"p_max {p_max:g}", len(trs), "transitions", lmi_size(trs, zl.n),
          flush=True)
    t0 = time.time()
    sol = _solve_lmi(trs, zl.n, p_max=p_max, accept_unfinished=True, max_iter=200)
    if sol.P is not None and sol.t < 0 and "recentre" in sys.argv:
        # coordinates in which the iterate's first form is the identity, then feasibility
        k0 = sorted(sol.P)[0]
        Pk = (sol.P[k0] + sol.P[k0].T) / 2
        L = np.linalg.cholesky(Pk / np.linalg.eigvalsh(Pk)[0]).T
        zl = zl.transformed(L)
        trs = build(zl, form, js, K)
        print("max t: status", sol.status, "t", sol.t, f"{time.time() - t0:.1f} s; re-centred "
              f"on {k0} (cond {np.linalg.cond(Pk):.3g})", flush=True)
        sol = _solve_lmi(trs, zl.n, p_max=p_max, t_min=1e-6)
    print("status", sol.status, "t", sol.t, f"{time.time() - t0:.1f} s", flush=True)
    if sol.P is not None:
        per = check(zl, trs, sol.P, sol.U)
        o = np.argsort(per)[:5]
        print("numpy margins (worst 5):", [(trs[q].kind_in, trs[q].kind_out, trs[q].rows,
                                           f"{per[q]:.3g}") for q in o])
        print("cond P", {k: f"{np.linalg.cond(v):.3g}" for k, v in sol.P.items()})
    if sol.duals.sum() > 0:
        w = sol.duals / sol.duals.sum()
        o = np.argsort(-w)[:8]
        print("dual weight", [(trs[q].kind_in, trs[q].kind_out, trs[q].rows, round(float(w[q]), 3))
                              for q in o])
