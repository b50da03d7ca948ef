"""The compiled kernels of :mod:`cloc_cli.steady.newton` (each tested against the Python/numpy
path it replaces, ``tests/steady/test_orbit_batches.py``): the monodromy product, the
per-segment exponentials and blocks of the orbit equations, the condensed Newton step, a
pivoted dense solve and the whole Newton iteration. Private; newton re-exports the names."""

from __future__ import annotations

import numba
import numpy as np

from ..model._df_kernel import gauss_solve as _gauss_solve


@numba.njit(cache=True)
def _monodromy_kernel(E, r, jump, h, Psi):  # pragma: no cover - compiled
    """``Psi <- S_i E_i Psi`` for every segment in order, ``S_i = diag(r) + jump_i h^T``."""
    m, n, _ = E.shape
    W = np.empty((n, n))
    for i in range(m):
        for k in range(n):
            for j in range(n):
                acc = 0.0
                for l in range(n):
                    acc += E[i, k, l] * Psi[l, j]
                W[k, j] = acc
        for j in range(n):
            hw = 0.0
            for l in range(n):
                hw += h[l] * W[l, j]
            for k in range(n):
                Psi[k, j] = r[k] * W[k, j] + jump[i, k] * hw



@numba.njit(cache=True)
def _exps(lam, kind, s, ex):  # pragma: no cover - compiled
    """``ex_l = e^{lam_l s}`` (real part of the exponent floored at -700) by ``kind``
    (:func:`_blocks_kernel`): complex and real ones first, then the conjugates."""
    for l in range(lam.size):
        if kind[l] == -1:
            ex[l] = complex(np.exp(max(lam[l].real * s, -700.0)), 0.0)
        elif kind[l] == -2:
            e = lam[l] * s
            ex[l] = np.exp(complex(max(e.real, -700.0), e.imag))
    for l in range(lam.size):
        if kind[l] >= 0:
            ex[l] = np.conj(ex[kind[l]])



@numba.njit(cache=True)
def _blocks_kernel(M, h, r, lam, V, Vinv, lamA, VA, VAinv, kw, const, times, X, P, flip,
                   res, E, a, b, alpha, beta, zms, kind, kindA):  # pragma: no cover - compiled
    """Residuals of the orbit equations (the layout of :func:`_residual`) and, per segment
    ``i``, the flow's loop block ``E_i = expm(A s_i)``, the state ``zms_i`` before the
    reset at its end and the Jacobian's blocks ``a_i``, ``b_i`` (d continuity / d t_i,
    d t_{i+1}), ``alpha_i``, ``beta_i`` (d e / d t_i, d t_{i+1}) (:func:`_blocks`).

    ``kind`` (``kindA`` for ``lamA``, :func:`_exp_kinds`) per eigenvalue: -1 real (a real
    exponential: the complex one's value, without its cosine and sine), -2 complex, ``p >= 0``
    the conjugate of eigenvalue ``p`` (the conjugate of its exponential: the same value)."""
    m, n = X.shape
    N = h.size
    J = kw.size
    z = np.empty(N)
    gd = np.empty(N)
    zm = np.empty(N)
    dz = np.empty(N)
    f = np.empty(N)
    w = np.empty(N, dtype=np.complex128)
    wd = np.empty(N, dtype=np.complex128)
    ex = np.empty(N, dtype=np.complex128)
    exA = np.empty(n, dtype=np.complex128)
    WAr, WAi = np.empty(n), np.empty(n)
    VAr, VAi = np.ascontiguousarray(VAinv.real), np.ascontiguousarray(VAinv.imag)
    for i in range(m):
        t = times[i]
        s = (times[i + 1] if i + 1 < m else times[0] + P) - t
        for k in range(n):
            z[k] = X[i, k]
            gd[k] = 0.0
        for j in range(J):
            ph = kw[j] * t
            z[n + j] = np.sin(ph)
            z[n + J + j] = np.cos(ph)
            gd[n + j] = kw[j] * np.cos(ph)
            gd[n + J + j] = -kw[j] * np.sin(ph)
        if const:
            z[N - 1] = 1.0
            gd[N - 1] = 0.0
        _exps(lam, kind, s, ex)
        for l in range(N):
            acc = 0j
            accd = 0j
            for k in range(N):
                acc += Vinv[l, k] * z[k]
                accd += Vinv[l, k] * gd[k]
            w[l] = acc * ex[l]
            wd[l] = accd * ex[l]
        for k in range(N):
            acc = 0j
            accd = 0j
            for l in range(N):
                acc += V[k, l] * w[l]
                accd += V[k, l] * wd[l]
            zm[k] = acc.real
            dz[k] = accd.real
        for k in range(N):
            acc = 0.0
            for l in range(N):
                acc += M[k, l] * zm[l]
            f[k] = acc
        for k in range(N):
            dz[k] -= f[k]
        close = -1.0 if (flip and i == m - 1) else 1.0
        nxt = i + 1 if i + 1 < m else 0
        ev = 0.0
        al = 0.0
        be = 0.0
        for k in range(N):
            ev += h[k] * zm[k]
            al += h[k] * dz[k]
            be += h[k] * f[k]
        for k in range(n):
            res[i * n + k] = r[k] * zm[k] - close * X[nxt, k]
            a[i, k] = r[k] * dz[k]
            b[i, k] = r[k] * f[k]
        res[m * n + i] = ev
        alpha[i] = al
        beta[i] = be
        _exps(lamA, kindA, s, exA)
        for k in range(N):
            zms[i, k] = zm[k]
        for k in range(n):  # E = Re(VA diag(exA) VAinv): only the real part is summed
            for l in range(n):
                wA = VA[k, l] * exA[l]
                WAr[l], WAi[l] = wA.real, wA.imag
            for q in range(n):
                acc = 0.0
                for l in range(n):
                    acc += WAr[l] * VAr[l, q] - WAi[l] * VAi[l, q]
                E[i, k, q] = acc



@numba.njit(cache=True)
def _condensed_kernel(res, A, a, b, c, alpha, beta, flip, delta):  # pragma: no cover
    """Newton step ``delta`` of :func:`_residual`'s system by condensing: each segment's
    ``e = 0`` row gives ``dt_{i+1}`` from ``(dx_i, dt_i)``, its continuity rows ``dx_{i+1}``:
    ``w_{i+1} = G_i w_i + g_i`` (``w = (dx, dt)``), closed by ``w_m = (+-dx_0, dt_0)``, one
    ``(n + 1)`` system; then the rows' residual of the full system (returned, relative to the
    largest right-hand side: the caller falls back to the full solve when it is not small)."""
    m, n = a.shape
    q = n + 1
    Phi = np.zeros((m + 1, q, q))
    phi = np.zeros((m + 1, q))
    for k in range(q):
        Phi[0, k, k] = 1.0
    G = np.empty((q, q))
    g = np.empty(q)
    for i in range(m):
        be = beta[i]
        for k in range(n):
            for l in range(n):
                G[k, l] = A[i, k, l] - b[i, k] * c[i, l] / be
            G[k, n] = a[i, k] - b[i, k] * alpha[i] / be
            g[k] = res[i * n + k] - b[i, k] * res[m * n + i] / be
        for l in range(n):
            G[n, l] = -c[i, l] / be
        G[n, n] = -alpha[i] / be
        g[n] = -res[m * n + i] / be
        for k in range(q):
            acc = g[k]
            for l in range(q):
                acc += G[k, l] * phi[i, l]
            phi[i + 1, k] = acc
            for j in range(q):
                acc = 0.0
                for l in range(q):
                    acc += G[k, l] * Phi[i, l, j]
                Phi[i + 1, k, j] = acc
    sign = -1.0 if flip else 1.0
    D = np.zeros((q, q))
    for k in range(n):
        D[k, k] = sign
    D[n, n] = 1.0
    w0, ok = _gauss_solve(D - Phi[m], phi[m].copy())
    if not ok:
        return np.inf
    for i in range(m):
        for k in range(q):
            acc = phi[i, k]
            for l in range(q):
                acc += Phi[i, k, l] * w0[l]
            if k < n:
                delta[i * n + k] = acc
            else:
                delta[m * n + i] = acc
    # the full system's rows at this solution
    worst = 0.0
    scale = 0.0
    for i in range(m):
        nxt = i + 1 if i + 1 < m else 0
        close = -1.0 if (flip and i == m - 1) else 1.0
        dt0 = delta[m * n + i]
        dt1 = delta[m * n + nxt]
        for k in range(n):
            acc = res[i * n + k] + a[i, k] * dt0 + b[i, k] * dt1 - close * delta[nxt * n + k]
            for l in range(n):
                acc += A[i, k, l] * delta[i * n + l]
            worst = max(worst, abs(acc))
            scale = max(scale, abs(res[i * n + k]))
        acc = res[m * n + i] + alpha[i] * dt0 + beta[i] * dt1
        for l in range(n):
            acc += c[i, l] * delta[i * n + l]
        worst = max(worst, abs(acc))
        scale = max(scale, abs(res[m * n + i]))
    return worst / scale if scale > 0 else 0.0



@numba.njit(cache=True)
def _newton_kernel(M, h, r, lam, V, Vinv, lamA, VA, VAinv, kw, const, times, X, P, flip,
                   omega, tol, max_iter, stall, limit_rel, dense_size, history, E, zms, kind,
                   kindA, lost_step, lost_runs):  # pragma: no cover - compiled
    """:func:`_newton`'s loop with the condensed step (:func:`_condensed_kernel`), ``times``
    and ``X`` updated in place; where the condensed step does not solve the full system to
    ``limit_rel``, the full system (up to ``dense_size`` unknowns) by Gaussian elimination
    with partial pivoting. Returns ``(iterations, step, status)``: 0 converged, 1 failed, 2 a
    larger system needs the full (sparse) solve (the caller goes on from here). ``E`` (m, n, n)
    and ``zms`` (m, N) are work arrays left holding the blocks at the last step's start."""
    m, n = X.shape
    res = np.empty(m * (n + 1))
    a, b = np.empty((m, n)), np.empty((m, n))
    alpha, beta = np.empty(m), np.empty(m)
    A = np.empty((m, n, n))
    c = np.empty((m, n))
    delta = np.empty(res.size)
    gaps = np.empty(m)
    previous = np.inf
    step = np.inf
    full = False
    lost = 0
    for it in range(1, max_iter + 1):
        _blocks_kernel(M, h, r, lam, V, Vinv, lamA, VA, VAinv, kw, const, times, X, P, flip,
                       res, E, a, b, alpha, beta, zms, kind, kindA)
        for i in range(m):
            for q in range(n):
                acc = 0.0
                for k in range(n):
                    acc += h[k] * E[i, k, q]
                c[i, q] = acc
            for k in range(n):
                for q in range(n):
                    A[i, k, q] = r[k] * E[i, k, q]
        rel = _condensed_kernel(res, A, a, b, c, alpha, beta, flip, delta)
        finite = np.isfinite(rel)
        for k in range(delta.size):
            if not np.isfinite(delta[k]):
                finite = False
        if not finite or rel > limit_rel:
            if res.size > dense_size:
                return it - 1, step, 2  # the caller solves the sparse system
            # the full system, dense (as :func:`_residual` assembles it), by elimination
            J = np.zeros((res.size, res.size))
            for i in range(m):
                nxt = i + 1 if i + 1 < m else 0
                close = -1.0 if (flip and i == m - 1) else 1.0
                for k in range(n):
                    row = i * n + k
                    for l in range(n):
                        J[row, i * n + l] += A[i, k, l]
                    J[row, nxt * n + k] += -close
                    J[row, m * n + i] += a[i, k]
                    J[row, m * n + nxt] += b[i, k]
                row = m * n + i
                for l in range(n):
                    J[row, i * n + l] += c[i, l]
                J[row, m * n + i] += alpha[i]
                J[row, m * n + nxt] += beta[i]
            sol, ok = _gauss_solve(J, -res)
            if not ok:
                return it, np.inf, 1
            for k in range(delta.size):
                delta[k] = sol[k]
                if not np.isfinite(sol[k]):
                    return it, np.inf, 1
        # keep the instants ordered: move none by more than a third of its smallest gap
        for i in range(m):
            gaps[i] = (times[i + 1] if i + 1 < m else times[0] + P) - times[i]
        scale = 1.0
        for i in range(m):
            lim = min(gaps[i], gaps[i - 1 if i > 0 else m - 1]) / 3
            scale = min(scale, lim / max(abs(delta[m * n + i]), 1e-300))
        big_dt = 0.0
        big_dx = 0.0
        big_x = 0.0
        for i in range(m):
            dt = delta[m * n + i]
            times[i] += scale * dt
            big_dt = max(big_dt, abs(dt))
            for k in range(n):
                dx = delta[i * n + k]
                X[i, k] += scale * dx
                big_dx = max(big_dx, abs(dx))
        for i in range(m):
            for k in range(n):
                big_x = max(big_x, abs(X[i, k]))
        step = max(big_dt * omega, big_dx / max(big_x, 1e-300))
        # converged: below tol, stalled at the rounding level, or (two full steps, the rate
        # quadratic) the next step predicted below tol
        rate = step / previous if full and previous > 0 else np.inf
        if scale == 1.0 and (step < tol or (step < stall and (step > 0.5 * previous or
                                                              step * rate * rate < tol))):
            return it, step, 0
        full = scale == 1.0
        previous = step
        history[it - 1] = step
        lost = lost + 1 if step >= lost_step else 0
        if lost >= lost_runs:
            return it, step, 1
    return max_iter, step, 1
