"""Converged solves of the macro form over every interval (the R->R part, as macrofull.py),
issue 21: a higher Clarabel iteration cap, a choice of objective, and coordinates carried from
one invocation to the next (so each solve runs alone under ``timeout``).

usage: macroconv.py LOOP N K MODE MAX_ITER [ROWS] [STATE]
  MODE  feas: t >= 1e-6 in P >= I units (no objective); max: maximise t, I <= P <= 1e6 I
  ROWS  sign rows per interval (the library's spread rows, default 16)
  STATE .npz holding ``T`` (coordinates z = T x of the certificate's loop) from a previous
        round; after a solve with a point, the re-centred ``T`` (mean form of the kinds, each
        scaled to lambda_min = 1) is written to STATE + ".next.npz"
Every figure (status, t, seconds, numpy margin, worst transition, cond of each P) is printed and
appended to docs/stability_forms/macroconv.log."""
import sys
import time
from pathlib import Path

import clarabel
import numpy as np
from common import load, logger
from forms import check
from paths import path_transition

from cloc_cli.stability.reset_map_lmi import _solve_lmi, default_rows, estimate_seconds, lmi_size

LAST = {}
_orig = clarabel.DefaultSolver


class _Recorded:
    """Clarabel's solver, recording its own status and iteration count (the library maps
    every unfinished status to "unfinished")."""

    def __init__(self, *a):
        self.s = _orig(*a)

    def solve(self):
        r = self.s.solve()
        LAST.update(status=str(r.status), iterations=int(r.iterations))
        return r


clarabel.DefaultSolver = _Recorded

name, N, K, mode, max_iter = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), sys.argv[4], \
    int(sys.argv[5])
n_rows = int(sys.argv[6]) if len(sys.argv) > 6 else 16
state = sys.argv[7] if len(sys.argv) > 7 else None
say = logger("macroconv.log")


zl, _, _ = load(name)
T = np.eye(zl.n)
if state and Path(state).exists():
    T = np.load(state)["T"]
zl = zl.transformed(T)


def build(zl):
    def rows(j):
        return default_rows(j, n_rows)
    trs = []
    for src in ("R", "C"):
        for k in range(K):
            for j in range(2, N + 1):
                trs.append(path_transition(zl, [1] * k + [j], src, "R", rows))
        trs.append(path_transition(zl, [1] * K, src, "C", rows))
    return trs


trs = build(zl)
say(f"--- {time.strftime('%H:%M:%S')} {name} N = {N}, K = {K}, mode {mode}, max_iter {max_iter},"
    f" rows {n_rows}, coordinates {'certificate' if state is None or T is None else state}"
    f" (cond T {np.linalg.cond(T):.3g}):", len(trs), "transitions", lmi_size(trs, zl.n),
    f"estimate {estimate_seconds(trs, zl.n):.0f} s")
t0 = time.time()
sol = _solve_lmi(trs, zl.n, t_min=1e-6 if mode == "feas" else None, accept_unfinished=True,
                 max_iter=max_iter)
say(f"  {sol.status} (Clarabel {LAST.get('status')}, {LAST.get('iterations')} iterations) "
    f"t = {sol.t:.5g}, {time.time() - t0:.1f} s")
if sol.P is not None:
    per = check(zl, trs, sol.P, sol.U)
    q = int(np.argmin(per))
    say(f"  numpy margin {per.min():.3g} at {trs[q].kind_in}->{trs[q].kind_out} {trs[q].rows};"
        f" {int(np.sum(per < 1e-9))} of {len(per)} transitions below 1e-9; cond P "
        + ", ".join(f"{k} {np.linalg.cond(v):.3g}" for k, v in sorted(sol.P.items())))
    if per.min() > 1e-9:
        say("  FEASIBLE (numpy-checked)")
    Pk = sum(v / np.linalg.eigvalsh((v + v.T) / 2)[0] for v in sol.P.values())
    Pk = (Pk + Pk.T) / 2
    w, V = np.linalg.eigh(Pk)     # an unfinished iterate may leave P >= I: floor it
    say("  min eig of the forms (P >= I asked): "
        + ", ".join(f"{k} {np.linalg.eigvalsh((v + v.T) / 2)[0]:.3g}"
                    for k, v in sorted(sol.P.items())))
    Pk = (V * np.maximum(w, 1e-6 * w[-1])) @ V.T
    L = np.linalg.cholesky(Pk / np.linalg.eigvalsh(Pk)[0]).T
    out = (state or f"results/stability_forms/{name}_K{K}_r0.npz") + ".next.npz"
    np.savez(out, T=L @ T, P=np.array([sol.P[k] for k in sorted(sol.P)]))
    say(f"  re-centred coordinates (mean form, cond {np.linalg.cond(Pk):.3g}) -> {out}")
if sol.duals.sum() > 0:
    w = sol.duals / sol.duals.sum()
    o = np.argsort(-w)[:6]
    say("  dual weight", [(trs[q].kind_in, trs[q].rows, round(float(w[q]), 3)) for q in o])
