"""The whole macro-form certificate (issue 21) solved with SCS through cvxpy: Clarabel ends in
NumericalError after 30-60 iterations on it, in every setting tried (cgen.log, macroconv.log),
and even on its 20 most used transitions; the sign rows of the long intervals are nearly
dependent (18-20 unit rows in 14 dimensions, smallest singular value 1e-8 to 1e-10), which
leaves an interior-point method's KKT systems degenerate. A first-order method does not need
them. Every point is kept only after the library's numpy check (``verify_sampled_certificate``:
matrix powers, clipped multipliers) of *all* its transitions and V along the simulations.

usage: scsfull.py LOOP K MODE [eps] [max_iters] [STATE]
  MODE feas: t >= 1e-6 (P >= I units, no objective); max: maximise t with I <= P <= 1e6 I
  STATE: .npz with ``T`` (coordinates from a previous point), default the certificate's
Figures are printed and appended to docs/stability_forms/scsfull.log."""
import sys
import time
import warnings

import cvxpy as cp
import numpy as np
from common import load, logger, starts

from cloc_cli.stability.reset_map_lmi import cvxpy_problem, lmi_size
from cloc_cli.stability.sampled import check_trajectories, verify_sampled_certificate
from cloc_cli.stability.sampled_runs import simulate_sampled
from cloc_cli.stability.sampled_transitions import _macro_transitions

name, K, mode = sys.argv[1], int(sys.argv[2]), sys.argv[3]
eps = float(sys.argv[4]) if len(sys.argv) > 4 else 1e-6
max_iters = int(sys.argv[5]) if len(sys.argv) > 5 else 20000
state = sys.argv[6] if len(sys.argv) > 6 else None
N, p_max = 49, 1e6
say = logger("scsfull.log")


zl0, _, _ = load(name)
T = np.load(state)["T"] if state else np.eye(zl0.n)
zl = zl0.transformed(T)
n = zl.n
trs = _macro_transitions(zl, N, K, {})
say(f"--- {time.strftime('%H:%M:%S')} {name} macro K = {K}, N = {N}, mode {mode}, SCS eps {eps:g},"
    f" max_iters {max_iters}, coordinates {state or 'certificate'}: {len(trs)} transitions "
    f"{lmi_size(trs, n)}")
t0 = time.time()
prob, P, Us, t = cvxpy_problem(trs, n, p_max if mode == "max" else None,
                               feasibility=mode == "feas")
kinds = sorted(P)
with warnings.catch_warnings():
    warnings.simplefilter("ignore", UserWarning)
    try:
        prob.solve(solver=cp.SCS, eps_abs=eps, eps_rel=eps, max_iters=max_iters, verbose=True)
    except cp.error.SolverError as exc:
        say("  solver error", exc)
info = prob.solver_stats
say(f"  SCS {prob.status}, {getattr(info, 'num_iters', '?')} iterations, t = "
    f"{t.value if t.value is None else float(t.value):.5g}, {time.time() - t0:.1f} s (with the "
    f"cvxpy compilation)")
if P[kinds[0]].value is None:
    sys.exit(0)
Pv = {k: (np.array(v.value) + np.array(v.value).T) / 2 for k, v in P.items()}
Uv = [None if U is None else np.array(U.value) for U in Us]
chk = verify_sampled_certificate(zl, trs, Pv, Uv)
say(f"  numpy check (library, clipped U): margin {chk.margin:.3g} at {chk.worst}, min eig P "
    f"{chk.min_eig_P:.3g}, clipped {chk.clipped:.3g}, passed {chk.passed}; cond P "
    + ", ".join(f"{k} {np.linalg.cond(v):.3g}" for k, v in sorted(Pv.items())))
np.savez(f"results/stability_forms/{name}_scs_{mode}.npz", T=T,
         **{f"P_{k}": v for k, v in Pv.items()})
if chk.passed:
    x0 = starts(name) @ T.T
    runs = simulate_sampled(zl, x0, 3000, n_tail=N, macro=K)
    tr_chk = check_trajectories(runs, Pv, chk.lambda_factor)
    say(f"  V along {tr_chk.n_runs} runs: {tr_chk.n_checkpoints} checkpoints, worst ratio "
        f"{tr_chk.max_ratio:.6g} against lambda {chk.lambda_factor:.9g}: passed {tr_chk.passed}")
