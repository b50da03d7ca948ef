"""Multiple shooting for a periodic orbit of a reset loop: the orbit equations, their exact
sparse Jacobian, Newton's method and the orbit's multipliers.

A periodic orbit of period ``P = k T`` (``T = 2 pi / w``; ``k > 1`` is a subharmonic response)
with ``m`` resets per orbit is found with the reset instants as unknowns: the post-reset states
``x_i`` and the instants ``t_0 < ... < t_{m-1}`` (``t_m = t_0 + P``, ``x_m = x_0``) solve the
``m (n + 1)`` equations

* ``e(t_{i+1}^-) = h expm(M (t_{i+1} - t_i)) z_i^+ = 0`` (each reset instant is a zero of ``e``),
* ``A_R [expm(M (t_{i+1} - t_i)) z_i^+]_x = x_{i+1}`` (flow, then reset),

with ``z_i^+ = [x_i; sin w t_i; cos w t_i]``. Newton's method uses the exact derivatives: the
end of a segment moves with ``M z^-``, its start with ``-M z^-`` plus the generator's phase; the
jump Jacobian of a reset instant, ``(A_R M - M A_R) z^-``, follows from these and the reset
(``expm(M s)`` commutes with ``M``). One segment per unknown block keeps the equations well
conditioned when the base linear loop is unstable (the CgLp-PI and CLOC-PI loops).

The multipliers of the orbit (Floquet-type: eigenvalues of the monodromy matrix) are those of the
product of flows and saltation matrices ``S = A_R + (f^+ - A_R f^-) c_e^T / e'(t_i^-)``
(``f^-``, ``f^+`` the state velocities before and after the reset); the steady state is
attracting when all have modulus below 1.
"""

from __future__ import annotations

import functools
import warnings

import numba
import numpy as np
import scipy.sparse
import scipy.sparse.linalg

from .flow import Flow

#: Newton steps that stop decreasing below this (relative) are the rounding level: orbits with
#: a thousand resets and microsecond intervals stall near 1e-10
STALL_STEP = 1e-8
#: Newton systems up to this many unknowns are assembled and solved dense (LAPACK)
DENSE_SIZE = 400


def _ends(times: np.ndarray, P: float) -> np.ndarray:
    return np.append(times[1:], times[0] + P)


def _residual(F: Flow, times: np.ndarray, X: np.ndarray, P: float, jacobian: bool = True,
              flip: bool = False):
    """Residuals of the orbit equations and their (sparse) Jacobian.

    Unknowns ``[x_0, ..., x_{m-1}, t_0, ..., t_{m-1}]``; equations: flow-and-reset continuity
    (``n`` per segment), then ``e = 0`` at each segment end. The Jacobian is block-cyclic
    bidiagonal: segment ``i`` involves ``x_i, x_{i+1}, t_i, t_{i+1}`` only. With ``flip`` the
    window is half of a half-wave symmetric orbit (``x(t + T/2) = -x(t)``): the last segment
    closes on ``-x_0``.

    Returns
    -------
    res : ndarray, shape (m (n + 1),)
    J : ndarray (up to :data:`DENSE_SIZE` unknowns) or scipy.sparse.csc_matrix, shape
        (m (n + 1), m (n + 1)), or None
    """
    n, m = F.n, times.size
    M, h, r = F.M, F.h, F.r
    spans = _ends(times, P) - times
    Z = np.concatenate([X, F.gen_batch(times)], axis=1)
    z_minus = F.propagate(Z, spans)
    nxt = (np.arange(m) + 1) % m
    close = np.ones(m)
    close[-1] = -1.0 if flip else 1.0  # x_m = +-x_0
    res = np.concatenate([((r * z_minus)[:, :n] - close[:, None] * X[nxt]).ravel(),
                          z_minus @ h])
    if not jacobian:
        return res, None
    f = z_minus @ M.T
    # the start's phase moves the generator: expm(M s) [0; g'(t_i)]
    dz_dti = F.propagate(np.concatenate([np.zeros((m, n)), F.gen_dot_batch(times)], axis=1),
                         spans) - f
    Exx = F.expm_x_batch(spans)  # expm(M s)[:n, :n]; its generator rows are zero
    rows, cols = _pattern(m, n)
    vals = np.concatenate([
        (r[None, :n, None] * Exx).reshape(-1),  # d continuity / d x_i: A_R expm
        -np.repeat(close, n),  # d / d x_{i+1}
        (r * dz_dti)[:, :n].ravel(),  # d / d t_i
        (r * f)[:, :n].ravel(),  # d / d t_{i+1}
        np.einsum("i,mij->mj", h[:n], Exx).ravel(),  # e(t_{i+1}^-) / d x_i
        dz_dti @ h,  # / d t_i
        f @ h])  # / d t_{i+1}
    size = m * (n + 1)
    if size <= DENSE_SIZE:  # the same entries, summed the same way (at most two per place)
        J = np.bincount(rows * size + cols, weights=vals, minlength=size * size)
        return res, J.reshape(size, size)
    J = scipy.sparse.csc_matrix((vals, (rows, cols)), shape=(size, size))  # duplicates summed
    return res, J


@functools.lru_cache(maxsize=64)
def _pattern(m: int, n: int):
    """Rows and columns of the Jacobian's entries (in the order :func:`_residual` lists their
    values; a place may occur twice when ``m = 1``, and the two are summed)."""
    seg = np.arange(m)
    nxt = (seg + 1) % m
    rows_c = seg[:, None] * n + np.arange(n)[None, :]  # (m, n)
    row_e = m * n + seg
    col_x = rows_c
    col_t = m * n + seg
    blocks = [
        (np.repeat(rows_c, n, axis=1), np.tile(col_x, (1, n))),
        (rows_c, col_x[nxt]),
        (rows_c, np.repeat(col_t[:, None], n, axis=1)),
        (rows_c, np.repeat(col_t[nxt][:, None], n, axis=1)),
        (np.repeat(row_e[:, None], n, axis=1), col_x),
        (row_e[:, None], col_t[:, None]),
        (row_e[:, None], col_t[nxt][:, None]),
    ]
    rows = np.concatenate([b[0].ravel() for b in blocks])
    cols = np.concatenate([b[1].ravel() for b in blocks])
    rows.flags.writeable = cols.flags.writeable = False
    return rows, cols


def _solve(J, rhs) -> np.ndarray:
    """Solve a (sparse) Newton system; dense LAPACK for small ones."""
    if isinstance(J, np.ndarray):
        return np.linalg.solve(J, rhs)
    if J.shape[0] <= DENSE_SIZE:
        return np.linalg.solve(J.toarray(), rhs)
    return scipy.sparse.linalg.spsolve(J, rhs)


def _fixed_time_states(F: Flow, times: np.ndarray, P: float, flip: bool = False
                       ) -> np.ndarray:
    """Post-reset states of the periodic solution for *fixed* reset instants, shape (m, n)."""
    n, m = F.n, times.size
    X = np.zeros((m, n))
    if _kernel_ready(F) and m * (n + 1) <= DENSE_SIZE:
        # the continuity rows from the kernel's blocks: A_R E_i x_i - (+-) x_{i+1} = -res_i
        res, E, *_ = _blocks(F, times, X, P, flip)
        J = np.zeros((m * n, m * n))
        eye = np.eye(n)
        for i in range(m):
            nxt = (i + 1) % m
            close = -1.0 if (flip and i == m - 1) else 1.0
            J[i * n:(i + 1) * n, i * n:(i + 1) * n] += F.r[:n, None] * E[i]
            J[i * n:(i + 1) * n, nxt * n:(nxt + 1) * n] -= close * eye
        return np.linalg.solve(J, -res[: m * n]).reshape(m, n)
    res, J = _residual(F, times, X, P, flip=flip)
    return _solve(J[: m * n, : m * n], -res[: m * n]).reshape(m, n)


def _newton(F: Flow, times, X, P, tol=1e-13, max_iter=40, flip: bool = False):
    """Newton on the orbit equations. Returns ``(times, X, iterations, step, ok)``.

    With the closed-form flow the residuals, blocks and (condensed) step come from the
    kernels (:func:`_newton_kernel`, :func:`_kernel_step`), otherwise from :func:`_residual`
    and :func:`_solve`."""
    n, m = F.n, times.size
    times = np.array(times, dtype=float)
    X = np.array(X, dtype=float)
    step = previous = np.inf
    done = 0
    if _kernel_ready(F):
        history = np.empty(max_iter)
        with np.errstate(all="ignore"):
            done, step, status = _newton_kernel(
                F.M, F.h, F.r, F.lam, F.V, F.Vinv, F.lamA, F.VA, F.VAinv,
                np.ascontiguousarray(F.k * F.omega), bool(F.const), times, X, float(P),
                bool(flip), F.omega, float(tol), int(max_iter), STALL_STEP, CONDENSED_RESIDUAL,
                DENSE_SIZE, history, *_kinds(F))
        if status != 2:
            return times, X, done, step, status == 0
        previous = history[done - 1] if done else np.inf  # on with the full solve
    fast = _kernel_ready(F)  # the blocks from the kernel, the full system solved
    for it in range(done + 1, max_iter + 1):
        if fast:
            res, delta = _kernel_step(F, times, X, P, flip, condensed=False)
            if delta is None:
                return times, X, it, np.inf, False
        else:
            res, J = _residual(F, times, X, P, flip=flip)
            try:
                with np.errstate(all="ignore"), warnings.catch_warnings():
                    warnings.simplefilter("ignore")  # a singular system shows as non-finite
                    delta = _solve(J, -res)
            except (np.linalg.LinAlgError, RuntimeError):
                return times, X, it, np.inf, False
        if not np.all(np.isfinite(delta)):
            return times, X, it, np.inf, False
        dX, dt = delta[: m * n].reshape(m, n), delta[m * n:]
        # keep the instants ordered: move none by more than a third of its smallest gap
        gaps = np.diff(np.append(times, times[0] + P))
        limit = np.minimum(gaps, np.roll(gaps, 1)) / 3
        scale = min(1.0, float(np.min(limit / np.maximum(np.abs(dt), 1e-300))))
        times = times + scale * dt
        X = X + scale * dX
        # balanced coordinates: one scale for all states (reset states may be exactly zero)
        step = max(np.max(np.abs(dt)) * F.omega, np.max(np.abs(dX)) / max(np.max(np.abs(X)),
                                                                          1e-300))
        if scale == 1.0 and (step < tol or (step < STALL_STEP and step > 0.5 * previous)):
            return times, X, it, step, True  # converged, or stalled at the rounding level
        previous = step
    return times, X, max_iter, step, False


def _multipliers(F: Flow, times, X, P, flip: bool = False) -> np.ndarray:
    """Eigenvalues of the monodromy matrix (flows and saltation matrices), by modulus.

    With ``flip`` (half of a symmetric orbit) the second half's linearisation equals the
    first's (flows and saltation matrices are even in the state), so the period's multipliers
    are the squares of the half's. With the closed-form flow the flows come from
    :func:`_blocks` and the product from :func:`_monodromy_kernel`."""
    n = F.n
    M, h, r = F.M, F.h, F.r
    if _kernel_ready(F):
        _, Exx, _, _, _, _, z_minus = _blocks(F, times, X, P, flip)
    else:
        spans = _ends(times, P) - times
        Exx = F.expm_x_batch(spans)
        z_minus = F.propagate(np.concatenate([X, F.gen_batch(times)], axis=1), spans)
    f_minus = z_minus @ M.T
    f_plus = (r * z_minus) @ M.T
    jump = (f_plus - r * f_minus)[:, :n] / (f_minus @ h)[:, None]
    Psi = np.eye(n)
    _monodromy_kernel(np.ascontiguousarray(Exx), np.ascontiguousarray(r[:n]),
                      np.ascontiguousarray(jump), np.ascontiguousarray(h[:n]), Psi)
    mu = np.linalg.eigvals(Psi)
    if flip:
        mu = mu**2
    return mu[np.argsort(-np.abs(mu))]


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


# -- the same equations in one numba kernel (closed-form flow), solved by condensing -----------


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


def _exp_kinds(lam: np.ndarray) -> np.ndarray:
    """Per eigenvalue of a real matrix: -1 real, ``p`` where it is the exact conjugate of an
    upper (positive imaginary part) eigenvalue ``p``, -2 otherwise (:func:`_exps`)."""
    kind = np.full(lam.size, -2, dtype=np.int64)
    kind[lam.imag == 0] = -1
    for i in np.flatnonzero(lam.imag > 0):
        mates = np.flatnonzero((lam == np.conj(lam[i])) & (kind == -2))
        if mates.size:
            kind[mates[0]] = i
    return kind


def _kinds(F: Flow):
    """:func:`_exp_kinds` of the augmented and the loop spectrum, once per flow."""
    if not hasattr(F, "_exp_kinds"):
        F._exp_kinds = (_exp_kinds(F.lam), _exp_kinds(F.lamA))
    return F._exp_kinds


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


#: the condensed Newton step is used when it solves the full system to this (relative to the
#: largest residual); otherwise the full system is solved (LAPACK or sparse LU)
CONDENSED_RESIDUAL = 1e-9


def _kernel_ready(F: Flow) -> bool:
    """The closed-form flow of both the augmented and the loop matrix (the kernels' path)."""
    return bool(F.eig and F.eig_a)


def _blocks(F: Flow, times, X, P, flip: bool = False):
    """:func:`_blocks_kernel` on ``F``: ``(res, E, a, b, alpha, beta, zm)``."""
    m, n = X.shape
    N = F.h.size
    res = np.empty(m * (n + 1))
    E = np.empty((m, n, n))
    a, b = np.empty((m, n)), np.empty((m, n))
    alpha, beta = np.empty(m), np.empty(m)
    zm = np.empty((m, N))
    _blocks_kernel(F.M, F.h, F.r, F.lam, F.V, F.Vinv, F.lamA, F.VA, F.VAinv,
                   np.ascontiguousarray(F.k * F.omega), bool(F.const),
                   np.ascontiguousarray(times, dtype=float), np.ascontiguousarray(X, dtype=float),
                   float(P), bool(flip), res, E, a, b, alpha, beta, zm, *_kinds(F))
    return res, E, a, b, alpha, beta, zm


def _kernel_step(F: Flow, times, X, P, flip: bool = False, condensed: bool = True):
    """Residuals and Newton step of the orbit equations by the kernels: condensed
    (:func:`_condensed_kernel`) when that solves the full system to
    :data:`CONDENSED_RESIDUAL`, else (or without ``condensed``) the full system assembled from
    the same blocks (:func:`_solve`). Returns ``(res, delta)`` (``delta`` None if singular)."""
    m, n = X.shape
    res, E, a, b, alpha, beta, _ = _blocks(F, times, X, P, flip)
    A = F.r[None, :n, None] * E
    c = np.ascontiguousarray(np.einsum("i,mij->mj", F.h[:n], E))
    delta = np.empty(res.size)
    rel = np.inf
    if condensed:
        with np.errstate(all="ignore"):
            rel = _condensed_kernel(res, A, a, b, c, alpha, beta, bool(flip), delta)
    if np.isfinite(rel) and rel <= CONDENSED_RESIDUAL and np.all(np.isfinite(delta)):
        return res, delta
    close = np.ones(m)
    close[-1] = -1.0 if flip else 1.0
    rows, cols = _pattern(m, n)
    vals = np.concatenate([A.reshape(-1), -np.repeat(close, n), a.ravel(), b.ravel(),
                           c.ravel(), alpha, beta])
    size = m * (n + 1)
    if size <= DENSE_SIZE:
        J = np.bincount(rows * size + cols, weights=vals, minlength=size * size)
        J = J.reshape(size, size)
    else:
        J = scipy.sparse.csc_matrix((vals, (rows, cols)), shape=(size, size))
    try:
        with np.errstate(all="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return res, _solve(J, -res)
    except (np.linalg.LinAlgError, RuntimeError):
        return res, None


@numba.njit(cache=True)
def _gauss_solve(A, rhs):  # pragma: no cover - compiled
    """``A x = rhs`` by Gaussian elimination with partial pivoting (``A``, ``rhs``
    overwritten); returns ``(x, ok)``, ``ok`` False on a zero or non-finite pivot."""
    q = rhs.size
    for k in range(q):
        p = k
        for i in range(k + 1, q):
            if abs(A[i, k]) > abs(A[p, k]):
                p = i
        if not (abs(A[p, k]) > 0.0 and np.isfinite(A[p, k])):
            return rhs, False
        if p != k:
            for j in range(q):
                A[k, j], A[p, j] = A[p, j], A[k, j]
            rhs[k], rhs[p] = rhs[p], rhs[k]
        for i in range(k + 1, q):
            f = A[i, k] / A[k, k]
            for j in range(k, q):
                A[i, j] -= f * A[k, j]
            rhs[i] -= f * rhs[k]
    for k in range(q - 1, -1, -1):
        acc = rhs[k]
        for j in range(k + 1, q):
            acc -= A[k, j] * rhs[j]
        rhs[k] = acc / A[k, k]
    return rhs, True


@numba.njit(cache=True)
def _newton_kernel(M, h, r, lam, V, Vinv, lamA, VA, VAinv, kw, const, times, X, P, flip,
                   omega, tol, max_iter, stall, limit_rel, dense_size, history, kind,
                   kindA):  # pragma: no cover - compiled
    """:func:`_newton`'s loop with the condensed step (:func:`_condensed_kernel`), ``times``
    and ``X`` updated in place; where the condensed step does not solve the full system to
    ``limit_rel``, the full system (up to ``dense_size`` unknowns) by Gaussian elimination
    with partial pivoting. Returns ``(iterations, step, status)``: 0 converged, 1 failed, 2 a
    larger system needs the full (sparse) solve (the caller goes on from here)."""
    m, n = X.shape
    N = h.size
    res = np.empty(m * (n + 1))
    E = np.empty((m, n, n))
    a, b = np.empty((m, n)), np.empty((m, n))
    alpha, beta = np.empty(m), np.empty(m)
    zms = np.empty((m, N))
    A = np.empty((m, n, n))
    c = np.empty((m, n))
    delta = np.empty(res.size)
    gaps = np.empty(m)
    previous = np.inf
    step = np.inf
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
        if scale == 1.0 and (step < tol or (step < stall and step > 0.5 * previous)):
            return it, step, 0
        previous = step
        history[it - 1] = step
    return max_iter, step, 1
