"""Refute a certificate form on simulated data, with a certificate checkable by numpy.

Pairs (x_a of kind a, x_b of kind b) of consecutive checkpoints of the form along the simulated
runs (as datatest.py). If weights w >= 0 (sum 1) make every
    S_k = sum_i w_i ( x_b x_b' [b_i = k] - x_a x_a' [a_i = k] )
positive definite, then for any family P_k >= 0 (not all 0)
    sum_i w_i (V_a(x_a) - V_b(x_b)) = -sum_k tr(P_k S_k) < 0,
so some real step makes V grow: no quadratic form of this kind structure (whatever its sign
rows, multipliers or bounds) can be a certificate. Solved as max s: S_k >= s I; s* > 0 refutes.
The check: w clipped at 0 and renormalised, S_k rebuilt in float64, lambda_min(S_k) > 0 by more
than the rounding bound n * eps * sum_i w_i (|x_a|^2 + |x_b|^2).

usage: datadual.py LOOP FORM [max_pairs] [lag]"""
import sys
import time

import cvxpy as cp
import numpy as np
from common import load, record, starts


def cls(j):
    return j if j <= 8 else 99


def kind_of(form, ints, i):
    prev, nxt = ints[i], ints[i + 1]
    prev2 = ints[i - 1] if i >= 2 else 0
    if form == "single":
        return "R"
    if form == "memory":
        return f"p{cls(prev)}"
    if form == "future":
        return f"f{cls(nxt)}"
    if form == "memory2":
        return f"p{cls(prev2)}_{cls(prev)}"
    if form == "memfut":
        return f"p{cls(prev)}_f{cls(nxt)}"
    if form == "skip1":
        return None if prev == 1 else "R"
    if form.startswith("skipshort"):
        return None if prev < int(form.split(":")[1]) else "R"
    if form == "skip1mem":
        return None if prev == 1 else f"p{cls(prev)}"
    raise SystemExit(f"unknown form {form}")


def pairs_of(recs, form, lag=1):
    out = []
    for rec in recs:
        ints = [q[3] for q in rec]
        ck = []
        for i in range(1, len(rec) - 1):
            k = kind_of(form, ints, i)
            if k is not None:
                ck.append((k, rec[i][1], rec[i][2]))
        for (ka, xa, la), (kb, xb, lb) in zip(ck[:-lag], ck[lag:], strict=False):
            s = np.linalg.norm(xa)
            out.append((ka, xa / s, kb, xb * np.exp(lb - la) / s))
    return out


def refute(pairs, n, seed=0, max_pairs=6000):
    rng = np.random.default_rng(seed)
    if len(pairs) > max_pairs:
        pairs = [pairs[i] for i in sorted(rng.choice(len(pairs), max_pairs, replace=False))]
    kinds = sorted({p[0] for p in pairs} | {p[2] for p in pairs})
    m = len(pairs)
    w = cp.Variable(m, nonneg=True)
    s = cp.Variable()
    np.triu_indices(n)
    cons = [cp.sum(w) == 1]
    for k in kinds:
        cols = []
        for ka, xa, kb, xb in pairs:
            D = np.zeros((n, n))
            if kb == k:
                D += np.outer(xb, xb)
            if ka == k:
                D -= np.outer(xa, xa)
            cols.append(D)
        Dk = np.array(cols)                      # (m, n, n)
        Sk = cp.reshape(w @ Dk.reshape(m, n * n), (n, n), order="C")
        cons.append((Sk + Sk.T) / 2 >> s * np.eye(n))
    prob = cp.Problem(cp.Maximize(s), cons)
    t0 = time.time()
    try:
        prob.solve(solver=cp.CLARABEL)
    except cp.error.SolverError:
        prob.solve(solver=cp.SCS, eps=1e-9, max_iters=20000)
    dt = time.time() - t0
    # numpy check
    wv = np.clip(np.asarray(w.value, float), 0, None)
    wv /= wv.sum()
    worst = np.inf
    for k in kinds:
        S = np.zeros((n, n))
        bound = 0.0
        for wi, (ka, xa, kb, xb) in zip(wv, pairs, strict=False):
            if wi == 0:
                continue
            if kb == k:
                S += wi * np.outer(xb, xb)
                bound += wi * xb @ xb
            if ka == k:
                S -= wi * np.outer(xa, xa)
                bound += wi * xa @ xa
        lam = np.linalg.eigvalsh((S + S.T) / 2).min()
        worst = min(worst, lam - n * np.finfo(float).eps * 4 * bound)
    support = int(np.sum(wv > 1e-9))
    return prob.status, float(s.value), worst, support, len(kinds), m, dt


if __name__ == "__main__":
    name, form = sys.argv[1], sys.argv[2]
    max_pairs = int(sys.argv[3]) if len(sys.argv) > 3 else 6000
    lag = int(sys.argv[4]) if len(sys.argv) > 4 else 1
    zl, _, _ = load(name)
    recs = record(zl, starts(name))
    pr = pairs_of(recs, form, lag)
    st, s, worst, support, nk, m, dt = refute(pr, zl.n, max_pairs=max_pairs)
    verdict = "REFUTED" if worst > 0 else "not refuted"
    print(f"{name} {form} lag {lag}: {m} of {len(pr)} pairs, {nk} kinds; {st} s* = {s:.3g}; "
          f"numpy min eig (minus rounding bound) = {worst:.3g} on {support} pairs -> {verdict}; "
          f"{dt:.1f} s", flush=True)
