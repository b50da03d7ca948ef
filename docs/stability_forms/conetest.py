"""Is the copositive S-procedure (E' U E) what blocks one V_R on CLOC-PI 1's cycle intervals?

1. re-centre as recentre.py until the S-procedure optimum is P ~ I (its t*);
2. replace every S-procedure condition by the condition at sampled points of the transition's
   cone {E x >= 0} (hit-and-run inside cone and unit ball, from an LP interior point) plus the
   simulated checkpoints whose next interval is that one. These are necessary conditions of
   exact copositivity, so their max t bounds the exact form's t* from above: if it is < 0 too,
   no quadratic V_R works even with exact copositivity; if > 0, the S-procedure may block.

usage: conetest.py LOOP JS [points per cone] [rounds] [mixed]"""
import sys
import time

import cvxpy as cp
import numpy as np
import scipy.optimize
from common import load, starts
from datadual import record
from forms import build

from cloc_cli.stability.reset_map_lmi import _solve_lmi

name = sys.argv[1]
js = [int(s) for s in sys.argv[2].split(",")]
n_pts = int(sys.argv[3]) if len(sys.argv) > 3 else 1500
zl, _, _ = load(name)
x0 = starts(name)
Ttot = np.eye(zl.n)
for r in range(6):
    trs = build(zl, "single", js)
    sol = _solve_lmi(trs, zl.n, accept_unfinished=True, max_iter=150)
    Pk = (sol.P["R"] + sol.P["R"].T) / 2
    cond = np.linalg.cond(Pk)
    print(f"S-procedure round {r}: {sol.status} t = {sol.t:.5g}, cond P {cond:.3g}", flush=True)
    if cond < 1.05:
        break
    L = np.linalg.cholesky(Pk / np.linalg.eigvalsh(Pk)[0]).T
    zl = zl.transformed(L)
    Ttot = L @ Ttot
n = zl.n
rng = np.random.default_rng(0)
pts = []
for tr in trs:
    E = tr.E
    m = E.shape[0]
    # interior point: max s, E x >= s, -1 <= x <= 1
    res = scipy.optimize.linprog(np.r_[np.zeros(n), -1.0], A_ub=np.c_[-E, np.ones(m)],
                                 b_ub=np.zeros(m), bounds=[(-1, 1)] * n + [(None, 1)])
    x = res.x[:n] / (2 * np.linalg.norm(res.x[:n]))
    s_int = -res.fun
    X = []
    for _ in range(n_pts * 5):
        d = rng.standard_normal(n)
        # segment x + a d inside the cone and the unit ball
        Ed, Ex = E @ d, E @ x
        lo, hi = -np.inf, np.inf
        for a_, b_ in zip(Ed, Ex, strict=True):
            if a_ > 0:
                lo = max(lo, -b_ / a_)
            elif a_ < 0:
                hi = min(hi, -b_ / a_)
        qa, qb, qc = d @ d, 2 * x @ d, x @ x - 1
        disc = qb * qb - 4 * qa * qc
        r1, r2 = (-qb - np.sqrt(disc)) / (2 * qa), (-qb + np.sqrt(disc)) / (2 * qa)
        lo, hi = max(lo, r1), min(hi, r2)
        if hi > lo:
            x = x + rng.uniform(lo, hi) * d
        X.append(x / np.linalg.norm(x))
    X = np.array(X[n_pts * 4::1][:n_pts])
    assert np.all(E @ X.T >= -1e-12)
    pts.append(X)
    print(f"  {tr.rows}: {m} rows, interior margin {s_int:.3g}, {len(X)} points", flush=True)
# the simulated checkpoints (transformed), by their next interval
recs = record(zl, x0 @ Ttot.T)
real = {j: [] for j in js}
for rec in recs:
    for i in range(1, len(rec) - 1):
        j = rec[i + 1][3]
        if j in real:
            v = rec[i][1]
            v = v if (zl.c @ v) <= 0 else -v
            real[j].append(v / np.linalg.norm(v))
for tr, X in zip(trs, pts, strict=True):
    j = tr.rows[0]
    Xr = np.array(real[j][:1500]) if real[j] else np.zeros((0, n))
    X = np.vstack([X, Xr])
    print(f"  interval {j}: {len(X)} points (cone + simulated checkpoints)")


#: cones with at most this many rows keep the S-procedure (exact for m <= 4: Diananda), the
#: others are replaced by points ("mixed" mode, argv[5] = "mixed")
EXACT_ROWS = 4 if len(sys.argv) > 5 and sys.argv[5] == "mixed" else 0


def solve_points(pts):
    P = cp.Variable((n, n), symmetric=True)
    t = cp.Variable()
    cons = [P >> np.eye(n), P << 1e3 * np.eye(n)]
    for tr, X in zip(trs, pts, strict=True):
        m = tr.E.shape[0]
        if m <= EXACT_ROWS:
            U = cp.Variable((m, m), symmetric=True)
            Q = P - tr.M.T @ P @ tr.M - tr.E.T @ U @ tr.E
            cons += [U >= 0, cp.diag(U) == 0, (Q + Q.T) / 2 >> t * np.eye(n)]
            continue
        Y = X @ tr.M.T
        cons.append(cp.sum(cp.multiply(X @ P, X), axis=1)
                    - cp.sum(cp.multiply(Y @ P, Y), axis=1) >= t)
    prob = cp.Problem(cp.Maximize(t), cons)
    try:
        prob.solve(solver=cp.CLARABEL)
    except cp.error.SolverError:
        prob.solve(solver=cp.SCS, eps=1e-9, max_iters=50000)
    return prob.status, float(t.value), np.array(P.value)


def worst_points(Q, E, starts, k=80):
    """Local minima of x'Qx on {E x >= 0, |x| = 1} (SLSQP from the k lowest start points)."""
    vals = np.einsum("ij,jk,ik->i", starts, Q, starts)
    out = []
    for x in starts[np.argsort(vals)[:k]]:
        r = scipy.optimize.minimize(lambda z: z @ Q @ z, x, jac=lambda z: 2 * Q @ z,
                                    constraints=[{"type": "ineq", "fun": lambda z: E @ z,
                                                  "jac": lambda z: E},
                                                 {"type": "eq", "fun": lambda z: z @ z - 1,
                                                  "jac": lambda z: 2 * z}],
                                    method="SLSQP", options={"maxiter": 200})
        z = r.x / np.linalg.norm(r.x)
        if np.all(E @ z >= -1e-9):
            out.append((float(z @ Q @ z), np.clip(z, None, None)))
    return out


for it in range(int(sys.argv[4]) if len(sys.argv) > 4 else 5):
    t0 = time.time()
    st, tv, P = solve_points(pts)
    found = []
    for q, (tr, X) in enumerate(zip(trs, pts, strict=True)):
        if tr.E.shape[0] <= EXACT_ROWS:
            found.append(np.nan)
            continue
        Q = P - tr.M.T @ P @ tr.M
        rng_starts = np.vstack([X, rng.standard_normal((400, n))])
        rng_starts = rng_starts[np.all(rng_starts @ tr.E.T >= 0, axis=1)]
        rng_starts /= np.linalg.norm(rng_starts, axis=1)[:, None]
        wp = worst_points(Q, tr.E, rng_starts)
        lo = min(v for v, _ in wp) if wp else np.nan
        found.append(lo)
        pts[q] = np.vstack([X] + [z[None, :] for v, z in wp if v < tv * 0.999])
    print(f"cutting plane {it}: {st} t = {tv:.5g}; lowest x'Qx on the cones by local search "
          f"{np.round(found, 5).tolist()}; {time.time() - t0:.1f} s", flush=True)
    if np.nanmin(found) >= tv * 0.999:
        break
print(f"(S-procedure t* = {sol.t:.5g})")
