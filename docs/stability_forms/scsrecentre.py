"""recentre.py's test with SCS (scsbridge.py) instead of Clarabel, for the small macro-form sets
where Clarabel ends in NumericalError (issue 21): maximise t with I <= P <= 1e6 I, check with
numpy, re-centre on the worst-conditioned form, repeat; stop when the point is feasible or the
maximiser is P = I (then t* < 0 means the form is infeasible on these intervals). Appends to
scsrecentre.log.

usage: SCS_EPS=1e-7 scsrecentre.py LOOP JS K [rounds] [max_iters]"""
import sys
import time

import numpy as np
import scsbridge
from common import load, logger
from forms import build, check

from cloc_cli.stability.reset_map_lmi import _solve_lmi

name, js, K = sys.argv[1], [int(v) for v in sys.argv[2].split(",")], int(sys.argv[3])
rounds = int(sys.argv[4]) if len(sys.argv) > 4 else 6
max_iters = int(sys.argv[5]) if len(sys.argv) > 5 else 50000
say = logger("scsrecentre.log")


zl, _, _ = load(name)
trs = build(zl, "macro", js, K)
say(f"--- {time.strftime('%H:%M:%S')} {name} macro K = {K}, intervals {js}: {len(trs)} "
    f"transitions, SCS max t, {max_iters} iterations at most")
for r in range(rounds):
    t0 = time.time()
    sol = _solve_lmi(trs, zl.n, accept_unfinished=True, max_iter=max_iters)
    L = scsbridge.LAST
    head = (f"  round {r}: {L['status']}, {L['iterations']} iterations, t = {sol.t:.5g}, "
            f"{time.time() - t0:.1f} s")
    if sol.P is None:
        say(head)
        break
    per = check(zl, trs, sol.P, sol.U)
    cond = {k: np.linalg.cond((v + v.T) / 2) for k, v in sol.P.items()}
    q = int(np.argmin(per))
    say(head + f"; numpy margin {per.min():.3g} at {trs[q].kind_in} {trs[q].rows}; cond P "
        + ", ".join(f"{k} {v:.3g}" for k, v in sorted(cond.items())))
    if per.min() > 1e-9:
        say("  FEASIBLE (numpy-checked)")
        break
    k0 = max(cond, key=cond.get)
    if cond[k0] < 1.05:
        say("  the maximiser is P = I (cond < 1.05): the box is inactive")
        break
    Pk = (sol.P[k0] + sol.P[k0].T) / 2
    w, V = np.linalg.eigh(Pk)
    Pk = (V * np.maximum(w, 1e-9 * w[-1])) @ V.T
    zl = zl.transformed(np.linalg.cholesky(Pk / np.linalg.eigvalsh(Pk)[0]).T)
    trs = build(zl, "macro", js, K)
