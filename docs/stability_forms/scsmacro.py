"""The whole macro-form certificate of the library (``sampled_transitions._macro_transitions``:
RR/RT/RZ after 0..K-1 one-sample intervals from R and C, RC, TR, TT, TZ; N = 49, 16 spread sign
rows) solved by the library's own assembly with SCS (scsbridge.py), then checked by the
library's numpy verification and V along the simulations with the macro checkpoint rule.

usage: scsmacro.py LOOP K MODE MAX_ITERS [STATE]   (MODE feas | max; SCS_EPS sets eps)
Figures printed and appended to docs/stability_forms/scsmacro.log."""
import os
import sys
import time

import numpy as np
import scsbridge
from common import load, logger, starts

from cloc_cli.stability.reset_map_lmi import _solve_lmi, lmi_size
from cloc_cli.stability.sampled import check_trajectories, verify_sampled_certificate
from cloc_cli.stability.sampled_runs import simulate_sampled
from cloc_cli.stability.sampled_transitions import _macro_transitions

name, K, mode, max_iters = sys.argv[1], int(sys.argv[2]), sys.argv[3], int(sys.argv[4])
state = sys.argv[5] if len(sys.argv) > 5 else None
N = 49
say = logger("scsmacro.log")


zl0, _, _ = load(name)
T = np.load(state)["T"] if state else np.eye(zl0.n)
zl = zl0.transformed(T)
trs = _macro_transitions(zl, N, K, {})
say(f"--- {time.strftime('%H:%M:%S')} {name} macro K = {K}, N = {N}, {mode}, SCS eps "
    f"{os.environ.get('SCS_EPS', '1e-6')}, max_iters {max_iters}, coordinates "
    f"{state or 'certificate'}: {len(trs)} transitions {lmi_size(trs, zl.n)}")
t0 = time.time()
sol = _solve_lmi(trs, zl.n, t_min=1e-6 if mode == "feas" else None, accept_unfinished=True,
                 max_iter=max_iters)
L = scsbridge.LAST
say(f"  {sol.status} ({L.get('status')}, {L.get('iterations')} iterations, residuals "
    f"{L.get('res_pri', np.nan):.3g} / {L.get('res_dual', np.nan):.3g}) t = {sol.t:.5g}, "
    f"{time.time() - t0:.1f} s")
if sol.P is None:
    if sol.duals.sum() > 0:
        w = sol.duals / sol.duals.sum()
        o = np.argsort(-w)[:8]
        say("  dual weight", [(trs[q].label, round(float(w[q]), 3)) for q in o])
    sys.exit(0)
chk = verify_sampled_certificate(zl, trs, sol.P, sol.U)
say(f"  numpy check (library, clipped U): margin {chk.margin:.3g} at {chk.worst}, min eig P "
    f"{chk.min_eig_P:.3g}, clipped {chk.clipped:.3g}, passed {chk.passed}; cond P "
    + ", ".join(f"{k} {np.linalg.cond(v):.3g}" for k, v in sorted(sol.P.items())))
np.savez(f"results/stability_forms/{name}_scsmacro_{mode}.npz", T=T,
         **{f"P_{k}": v for k, v in sol.P.items()})
if chk.passed:
    runs = simulate_sampled(zl, starts(name) @ T.T, 3000, n_tail=N, macro=K)
    tc = check_trajectories(runs, sol.P, chk.lambda_factor)
    say(f"  V along {tc.n_runs} runs: {tc.n_checkpoints} checkpoints, worst ratio "
        f"{tc.max_ratio:.6g} against lambda {chk.lambda_factor:.9g}: passed {tc.passed}")
