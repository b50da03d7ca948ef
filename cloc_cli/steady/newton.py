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
    res, J = _residual(F, times, X, P, flip=flip)
    return _solve(J[: m * n, : m * n], -res[: m * n]).reshape(m, n)


def _newton(F: Flow, times, X, P, tol=1e-13, max_iter=40, flip: bool = False):
    """Newton on the orbit equations. Returns ``(times, X, iterations, step, ok)``."""
    n, m = F.n, times.size
    times, X = times.copy(), X.copy()
    step = previous = np.inf
    for it in range(1, max_iter + 1):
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
    are the squares of the half's."""
    n = F.n
    M, h, r = F.M, F.h, F.r
    spans = _ends(times, P) - times
    Exx = F.expm_x_batch(spans)
    z_minus = F.propagate(np.concatenate([X, F.gen_batch(times)], axis=1), spans)
    f_minus = z_minus @ M.T
    f_plus = (r * z_minus) @ M.T
    jump = (f_plus - r * f_minus)[:, :n] / (f_minus @ h)[:, None]
    Psi = np.eye(n)
    for i in range(times.size):
        S = np.diag(r[:n]) + np.outer(jump[i], h[:n])
        Psi = S @ (Exx[i] @ Psi)
    mu = np.linalg.eigvals(Psi)
    if flip:
        mu = mu**2
    return mu[np.argsort(-np.abs(mu))]

