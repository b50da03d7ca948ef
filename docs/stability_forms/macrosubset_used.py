"""The macro form (K = 3, N = 49, the library's transitions and rows) on the n transitions the
simulations of a loop use most, with repeated re-centring (recentre.py's test): maximise t with
I <= P <= 1e6 I, check the point with numpy over those n transitions and over all of the
certificate's, move to the coordinates where the mean form is I, repeat. A subset that is
infeasible at P = I proves the whole form infeasible; a point feasible on every transition is a
certificate (issue 21). Prints and appends to macrosubset_used.log.

usage: macrosubset_used.py LOOP n [rounds] [rows] [centre]  (rows: sign rows per interval,
default 16; 64 = every row of every interval up to N = 49; centre: mean (default) or worst =
the form of the largest condition number, recentre.py's default)"""
import sys
import time

import clarabel
import numpy as np
from common import load, logger, starts, used_transitions

from cloc_cli.stability.reset_map_lmi import _solve_lmi
from cloc_cli.stability.sampled import verify_sampled_certificate
from cloc_cli.stability.sampled_runs import simulate_sampled
from cloc_cli.stability.sampled_transitions import _macro_transitions

LAST = {}
_orig = clarabel.DefaultSolver
say = logger("macrosubset_used.log")


class _Rec:
    def __init__(self, *a):
        self.s = _orig(*a)

    def solve(self):
        r = self.s.solve()
        LAST.update(status=str(r.status), iterations=int(r.iterations))
        return r


clarabel.DefaultSolver = _Rec


name, n_used = sys.argv[1], int(sys.argv[2])
rounds = int(sys.argv[3]) if len(sys.argv) > 3 else 8
k_rows = int(sys.argv[4]) if len(sys.argv) > 4 else 16
centre = sys.argv[5] if len(sys.argv) > 5 else "mean"
N, K = 49, 3
zl, _, _ = load(name)
runs = simulate_sampled(zl, starts(name), 3000, n_tail=N, macro=K)
trs = _macro_transitions(zl, N, K, {}, k_rows=k_rows)
used = used_transitions(trs, runs)
S = sorted(q for q, _ in used.most_common(n_used))
share = sum(c for q, c in used.items() if q in S) / sum(used.values())
say(f"--- {time.strftime('%H:%M:%S')} {name}: the {len(S)} most used of {len(used)} used "
    f"transitions ({100 * share:.1f} % of the steps), {k_rows} sign rows per interval, "
    f"re-centred on the {centre} form")
T = np.eye(zl.n)
for r in range(rounds):
    zr = zl.transformed(T)
    full = _macro_transitions(zr, N, K, {}, k_rows=k_rows)
    sub = [full[q] for q in S]
    t0 = time.time()
    sol = _solve_lmi(sub, zr.n, accept_unfinished=True, max_iter=400)
    head = (f"  round {r}: Clarabel {LAST['status']} after {LAST['iterations']} iterations, "
            f"t = {sol.t:.5g}, {time.time() - t0:.1f} s")
    if sol.P is None:
        say(head)
        break
    P = {k: (v + v.T) / 2 for k, v in sol.P.items()}
    chk = verify_sampled_certificate(zr, sub, P, sol.U)
    cond = {k: np.linalg.cond(v) for k, v in P.items()}
    say(head + f"; numpy margin on the subset {chk.margin:.3g} at {chk.worst}; cond P "
        + ", ".join(f"{k} {v:.3g}" for k, v in sorted(cond.items())))
    if chk.passed:
        say("  FEASIBLE on the subset (numpy-checked)")
        break
    if centre == "worst":
        Pk = P[max(P, key=lambda k: cond[k])]
    else:
        Pk = sum(v / np.linalg.eigvalsh(v)[0] for v in P.values()
                 if np.linalg.eigvalsh(v)[0] > 0)
    Pk = (Pk + Pk.T) / 2
    if np.linalg.cond(Pk) < 1.05:
        say(f"  P = I (mean form cond {np.linalg.cond(Pk):.3g}): the box is inactive")
        break
    T = np.linalg.cholesky(Pk / np.linalg.eigvalsh(Pk)[0]).T @ T
