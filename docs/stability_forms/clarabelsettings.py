"""Clarabel on the 20 macro-form transitions (K = 3, N = 49) that the simulations of CLOC-PI 1
use most, under several settings: does any of them converge? (issue 21; the whole form ends in
NumericalError after about 56 iterations, macroconv.log). Prints and appends to
clarabelsettings.log Clarabel's own status and iteration count per setting.

usage: clarabelsettings.py [LOOP]"""
import sys
import time
from pathlib import Path

import clarabel
from common import load, starts, used_transitions

from cloc_cli.stability.reset_map_lmi import _solve_lmi
from cloc_cli.stability.sampled_runs import simulate_sampled
from cloc_cli.stability.sampled_transitions import _macro_transitions

LAST, MOD = {}, {}
_orig = clarabel.DefaultSolver
LOG = Path(__file__).with_name("clarabelsettings.log")


class _Set:
    """Clarabel with the settings of MOD, recording its status and iterations."""

    def __init__(self, P, q, A, b, cones, st):
        for k, v in MOD.items():
            setattr(st, k, v)
        self.s = _orig(P, q, A, b, cones, st)

    def solve(self):
        r = self.s.solve()
        LAST.update(status=str(r.status), iterations=int(r.iterations))
        return r


clarabel.DefaultSolver = _Set
name = sys.argv[1] if len(sys.argv) > 1 else "CLOC-PI_1_testbed"
N, K = 49, 3
zl, _, _ = load(name)
runs = simulate_sampled(zl, starts(name), 3000, n_tail=N, macro=K)
trs = _macro_transitions(zl, N, K, {})
used = used_transitions(trs, runs)
S = [trs[q] for q, _ in used.most_common(20)]
with LOG.open("a") as f:
    f.write(f"--- {time.strftime('%H:%M:%S')} {name}: {[tr.label for tr in S]}\n")
for label, mod, pmax, tmin in [
        ("default, max t", {}, 1e6, None), ("p_max 1e3, max t", {}, 1e3, None),
        ("feasibility t >= 1e-6", {}, 1e6, 1e-6),
        ("no equilibration", {"equilibrate_enable": False}, 1e6, None),
        ("static regularisation 1e-6, 20 refinement steps",
         {"static_regularization_constant": 1e-6, "iterative_refinement_max_iter": 20}, 1e6, None),
        ("step fraction 0.9", {"max_step_fraction": 0.9, "min_terminate_step_length": 1e-6},
         1e6, None)]:
    MOD.clear()
    MOD.update(mod)
    t0 = time.time()
    sol = _solve_lmi(S, zl.n, p_max=pmax, t_min=tmin, accept_unfinished=True, max_iter=400)
    line = (f"  {label}: Clarabel {LAST['status']} after {LAST['iterations']} iterations, "
            f"t = {sol.t:.5g}, {time.time() - t0:.1f} s")
    print(line, flush=True)
    with LOG.open("a") as f:
        f.write(line + "\n")
