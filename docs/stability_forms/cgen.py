"""Constraint generation for the whole macro-form certificate (issue 21): the full LMI (353
transitions for CLOC-PI 1, N = 49, K = 3) ends in Clarabel NumericalError after about 56
iterations (macroconv.log), so solve it through small LMIs that converge instead.

Each round: maximise t with I <= P <= p_max I over a working set S of transitions (Clarabel,
small); then, for that P, the best margin of *every* transition of the certificate, each a small
SDP in its own multipliers only (``max t_q: P_in - M' P_out M - E' U E >= t_q lambda_max(P_in)
I``, U >= 0); add the transitions whose margin is below t_S to S; repeat until none is. The
optimum of S is then the optimum of the whole LMI in the box. Then re-centre (coordinates in
which the mean form of the kinds is I) and repeat the rounds. A point is kept as a certificate
only after the library's own numpy check (``verify_sampled_certificate``: matrix powers,
clipped multipliers) over all transitions.

usage: cgen.py LOOP K [recentrings] [p_max] [rows]
Every figure is printed and appended to docs/stability_forms/cgen.log."""
import sys
import time

import clarabel
import numpy as np
import scipy.sparse as sp
from common import load, logger, starts, used_transitions

from cloc_cli.stability.reset_map_lmi import _solve_lmi, _svec, _triu, lmi_size
from cloc_cli.stability.sampled import verify_sampled_certificate
from cloc_cli.stability.sampled_runs import simulate_sampled
from cloc_cli.stability.sampled_transitions import _macro_transitions

name, K = sys.argv[1], int(sys.argv[2])
recentrings = int(sys.argv[3]) if len(sys.argv) > 3 else 4
p_max = float(sys.argv[4]) if len(sys.argv) > 4 else 1e6
k_rows = int(sys.argv[5]) if len(sys.argv) > 5 else 16
N = 49
say = logger("cgen.log")


def margin_of(tr, P):
    """Best ``lambda_min(Q_q) / lambda_max(P_in)`` over the multipliers of ``tr`` for fixed P,
    and that U (a small SDP, Clarabel)."""
    Pin, Pout = P[tr.kind_in], P[tr.kind_out]
    top = float(np.linalg.eigvalsh(Pin).max())
    W = np.eye(tr.M.shape[0]) if tr.W is None else tr.W
    Q0 = W.T @ (Pin - tr.M.T @ Pout @ tr.M) @ W / top
    Q0 = (Q0 + Q0.T) / 2
    size = W.shape[1]
    if tr.E is None:
        return float(np.linalg.eigvalsh(Q0).min()), None
    m = tr.E.shape[0]
    ia, ib = _triu(m)
    pairs = [(a, b) for a, b in zip(ia, ib, strict=True) if a != b]
    EW = tr.E @ W
    cols = [_svec(np.outer(EW[a], EW[b]) + np.outer(EW[b], EW[a])) for a, b in pairs]
    cols.append(_svec(np.eye(size)))            # t
    A = np.column_stack(cols)                    # s = svec(Q0) - A x in PSD
    nu = len(pairs)
    A_all = sp.vstack([sp.csc_matrix(A), -sp.eye(nu + 1, format="csc")[:nu]], format="csc")
    b = np.concatenate([_svec(Q0), np.zeros(nu)])
    q = np.zeros(nu + 1)
    q[-1] = -1.0
    st = clarabel.DefaultSettings()
    st.verbose = False
    st.max_iter = 200
    sol = clarabel.DefaultSolver(sp.csc_matrix((nu + 1, nu + 1)), q, A_all, b,
                                 [clarabel.PSDTriangleConeT(size), clarabel.NonnegativeConeT(nu)],
                                 st).solve()
    x = np.array(sol.x)
    U = np.zeros((m, m))
    for (a, b_), v in zip(pairs, x[:nu], strict=True):
        U[a, b_] = U[b_, a] = max(v, 0.0)
    lam = float(np.linalg.eigvalsh(Q0 - EW.T @ U @ EW).min())
    return lam, U * top


zl, _, _ = load(name)
T = np.eye(zl.n)
# working set to start: the transitions the simulations use
runs = simulate_sampled(zl, starts(name), 3000, n_tail=N, macro=K)
trs = _macro_transitions(zl, N, K, {}, k_rows=k_rows)
used = used_transitions(trs, runs)
S = sorted(q for q, _ in used.most_common(20))
say(f"--- {time.strftime('%H:%M:%S')} {name} K = {K}, N = {N}, rows {k_rows}, p_max {p_max:g}: "
    f"{len(trs)} transitions {lmi_size(trs, zl.n)}; start with the {len(S)} most used in the "
    f"simulations ({len(used)} used)")
t_start = time.time()
for rc in range(recentrings):
    zl_r = zl.transformed(T)
    trs = _macro_transitions(zl_r, N, K, {}, k_rows=k_rows)
    for it in range(30):
        t0 = time.time()
        sub = [trs[q] for q in S]
        sol = _solve_lmi(sub, zl.n, p_max=p_max, accept_unfinished=True, max_iter=400)
        ts = time.time() - t0
        if sol.P is None:
            say(f"  centring {rc} round {it}: |S| = {len(S)}, {sol.status}, {ts:.1f} s")
            break
        P = {k: (v + v.T) / 2 for k, v in sol.P.items()}
        for k in ("R", "C", "T"):
            P.setdefault(k, np.eye(zl.n))
        t1 = time.time()
        res = [margin_of(tr, P) for tr in trs]
        lam = np.array([r[0] for r in res])
        worst = np.argsort(lam)
        new = [int(q) for q in worst[:8] if q not in S and lam[q] < lam[S].min() - 1e-9]
        say(f"  centring {rc} round {it}: |S| = {len(S)}, {sol.status} t = {sol.t:.4g} "
            f"({ts:.1f} s); margins of all {len(trs)}: min {lam.min():.3g} at "
            f"{trs[int(worst[0])].label}, min over S {lam[S].min():.3g}; {len(new)} added "
            f"({time.time() - t1:.1f} s); cond P "
            + ", ".join(f"{k} {np.linalg.cond(v):.3g}" for k, v in sorted(sol.P.items())))
        if lam.min() > 1e-9:
            U = [r[1] for r in res]
            chk = verify_sampled_certificate(zl_r, trs, P, U)
            say(f"  numpy check (library): margin {chk.margin:.3g} at {chk.worst}, passed "
                f"{chk.passed}; total {time.time() - t_start:.0f} s")
            if chk.passed:
                np.savez(f"results/stability_forms/{name}_macro{K}_cert.npz", T=T,
                         **{f"P_{k}": v for k, v in P.items()})
                say("  FEASIBLE: certificate saved")
                sys.exit(0)
        if not new:
            break
        S = sorted(S + new)
    say(f"  centring {rc} done: t* of the whole LMI in this box = {lam.min():.4g} (relative),"
        f" {len(S)} transitions active-set; {time.time() - t_start:.0f} s so far")
    Pk = sum(v / np.linalg.eigvalsh(v)[0] for k, v in sol.P.items())
    Pk = (Pk + Pk.T) / 2
    cond = np.linalg.cond(Pk)
    say(f"  re-centre on the mean form (cond {cond:.3g})")
    if cond < 1.05:
        say("  the optimum is P = I: the box is inactive; t* < 0 means infeasible")
        break
    T = np.linalg.cholesky(Pk / np.linalg.eigvalsh(Pk)[0]).T @ T
np.savez(f"results/stability_forms/{name}_macro{K}_cgen_state.npz", T=T, S=np.array(S))
