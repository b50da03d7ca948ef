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
from typing import NamedTuple

import numpy as np
import scipy.sparse
import scipy.sparse.linalg

from ._newton_kernels import (  # noqa: F401 (re-exported: tests reach the kernels here)
    _blocks_kernel,
    _condensed_kernel,
    _exps,
    _gauss_solve,
    _monodromy_kernel,
    _newton_kernel,
)
from .flow import Flow

#: Newton steps that stop decreasing below this (relative) are the rounding level: orbits with
#: a thousand resets and microsecond intervals stall near 1e-10
STALL_STEP = 1e-8
#: a run whose steps stay at or above this (relative: instants moving by half a radian of the
#: input, states by half their size) for this many iterations in a row has lost its way: it
#: fails there instead of at the iteration cap (HOSISF guesses with a few resets for orbits
#: with tens to hundreds bounce at 1-1e4 for 30-39 iterations in a row; of the runs that
#: converged on the paper loops' 50 frequencies, one, CgLp-PI at 30.3 Hz, had 22 such steps
#: before converging, the others at most 8: that one now goes to the forward run, which
#: finds the same orbit to 1e-13)
LOST_STEP, LOST_RUNS = 0.5, 16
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


def _python_step(F: Flow, times, X, P, flip: bool = False):
    """Residuals and Newton step from :func:`_residual` and :func:`_solve` (the path without
    the closed-form flow): ``(res, delta)``, ``delta`` None where the system is singular."""
    res, J = _residual(F, times, X, P, flip=flip)
    try:
        with np.errstate(all="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore")  # a singular system shows as non-finite
            return res, _solve(J, -res)
    except (np.linalg.LinAlgError, RuntimeError):
        return res, None


class NewtonRun(NamedTuple):
    """What :func:`_newton` returns: the last iterate, the iterations run, the last step's
    size (relative), whether it converged, and ``before``: the last step's starting point as
    ``(times, X, blocks)`` (``times``, ``X`` None on the kernel's path, which updates them in
    place; ``blocks`` None off it), the orbit one Newton step away (:func:`multiplier_accuracy`)."""

    times: np.ndarray
    X: np.ndarray
    iterations: int
    step: float
    ok: bool
    before: tuple | None = None


def _newton(F: Flow, times, X, P, tol=1e-13, max_iter=40, flip: bool = False) -> NewtonRun:
    """Newton on the orbit equations (:class:`NewtonRun`).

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
        E, zms = np.empty((m, n, n)), np.empty((m, F.h.size))
        with np.errstate(all="ignore"):
            done, step, status = _newton_kernel(
                F.M, F.h, F.r, F.lam, F.V, F.Vinv, F.lamA, F.VA, F.VAinv,
                np.ascontiguousarray(F.k * F.omega), bool(F.const), times, X, float(P),
                bool(flip), F.omega, float(tol), int(max_iter), STALL_STEP, CONDENSED_RESIDUAL,
                DENSE_SIZE, history, E, zms, *_kinds(F), LOST_STEP, LOST_RUNS)
        if status != 2:
            before = (None, None, (None, E, None, None, None, None, zms)) if status == 0 \
                else None
            return NewtonRun(times, X, done, step, status == 0, before)
        previous = history[done - 1] if done else np.inf  # on with the full solve
    fast = _kernel_ready(F)  # the blocks from the kernel, the full system solved
    full = False  # (the kernel's last step, if any, is not known to be full: no rate yet)
    lost = 0
    for it in range(done + 1, max_iter + 1):
        blocks = _blocks(F, times, X, P, flip) if fast else None
        res, delta = _kernel_step(F, times, X, P, flip, condensed=False, blocks=blocks) \
            if fast else _python_step(F, times, X, P, flip)
        if delta is None or not np.all(np.isfinite(delta)):
            return NewtonRun(times, X, it, np.inf, False)
        dX, dt = delta[: m * n].reshape(m, n), delta[m * n:]
        # keep the instants ordered: move none by more than a third of its smallest gap
        gaps = np.diff(np.append(times, times[0] + P))
        limit = np.minimum(gaps, np.roll(gaps, 1)) / 3
        scale = min(1.0, float(np.min(limit / np.maximum(np.abs(dt), 1e-300))))
        before = (times, X, blocks)
        times = times + scale * dt
        X = X + scale * dX
        # balanced coordinates: one scale for all states (reset states may be exactly zero)
        step = max(np.max(np.abs(dt)) * F.omega, np.max(np.abs(dX)) / max(np.max(np.abs(X)),
                                                                          1e-300))
        # converged: below tol, stalled at the rounding level, or (two full steps, the rate
        # quadratic) the next step predicted below tol
        rate = step / previous if full and previous > 0 else np.inf
        if scale == 1.0 and (step < tol or (step < STALL_STEP and (step > 0.5 * previous or
                                                                   step * rate**2 < tol))):
            return NewtonRun(times, X, it, step, True, before)
        full = scale == 1.0
        previous = step
        lost = lost + 1 if step >= LOST_STEP else 0
        if lost >= LOST_RUNS:
            return NewtonRun(times, X, it, step, False)
    return NewtonRun(times, X, max_iter, step, False)


def _multipliers(F: Flow, times, X, P, flip: bool = False, blocks=None) -> np.ndarray:
    """Eigenvalues of the monodromy matrix (flows and saltation matrices), by modulus.

    With ``flip`` (half of a symmetric orbit) the second half's linearisation equals the
    first's (flows and saltation matrices are even in the state), so the period's multipliers
    are the squares of the half's. With the closed-form flow the flows come from
    :func:`_blocks` (or ``blocks``, their value at this orbit) and the product from
    :func:`_monodromy_kernel`."""
    n = F.n
    M, h, r = F.M, F.h, F.r
    if _kernel_ready(F):
        _, Exx, _, _, _, _, z_minus = _blocks(F, times, X, P, flip) if blocks is None else blocks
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


def multipliers_with_accuracy(F: Flow, times, X, P, flip: bool = False, before=None):
    """``(mu, accuracy of max |mu|)`` (:func:`_multipliers`, :func:`multiplier_accuracy`), the
    orbit's blocks computed once for both."""
    blocks = _blocks(F, times, X, P, flip) if _kernel_ready(F) else None
    mu = _multipliers(F, times, X, P, flip, blocks)
    return mu, multiplier_accuracy(F, times, X, P, flip, mu, blocks, before)


def multiplier_accuracy(F: Flow, times, X, P, flip: bool, mu: np.ndarray,
                        blocks=None, before=None) -> float:
    """How far ``max |mu|`` moves between the orbit ``(times, X)`` and its Newton neighbours
    (absolute; NaN if no neighbour is known): the larger of its change over one more Newton
    step from the orbit and, with ``before`` (:attr:`NewtonRun.before`), over the run's last
    step. The orbit is known to about those steps (the rounding level, ~1e-11 of a period on
    chattering orbits, or a step the quadratic rate accepted), and the multipliers of an orbit
    with hundreds of resets move by up to some 10 % under them (a product of hundreds of
    saltation matrices): the digits of ``max |mu|`` this estimate allows are the ones written.
    One step is one sample of that spread: on 20 CLOC-PI orbits the last step alone gave a
    median 0.29 and a minimum 0.0007 of the spread over 8 Newton re-runs from perturbed
    orbits, the larger of the two a median 0.52 and a minimum 0.043 (review, 2026-12-18)."""
    m, n = X.shape
    top = float(np.max(np.abs(mu)))
    changes = []
    with np.errstate(all="ignore"):
        if before is not None:  # its blocks (kernel path) or its instants and states
            changes.append(abs(float(np.max(np.abs(
                _multipliers(F, before[0], before[1], P, flip, before[2])))) - top))
        _, delta = _kernel_step(F, times, X, P, flip, blocks=blocks) if _kernel_ready(F) \
            else _python_step(F, times, X, P, flip)
        if delta is not None and np.all(np.isfinite(delta)):
            moved = _multipliers(F, times + delta[m * n:], X + delta[: m * n].reshape(m, n), P,
                                 flip)
            changes.append(abs(float(np.max(np.abs(moved))) - top))
    changes = [c for c in changes if np.isfinite(c)]
    return max(changes) if changes else float("nan")


# -- the same equations in one numba kernel (closed-form flow), solved by condensing -----------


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


def _kernel_step(F: Flow, times, X, P, flip: bool = False, condensed: bool = True,
                 blocks=None):
    """Residuals and Newton step of the orbit equations by the kernels: condensed
    (:func:`_condensed_kernel`) when that solves the full system to
    :data:`CONDENSED_RESIDUAL`, else (or without ``condensed``) the full system assembled from
    the same blocks (:func:`_solve`). Returns ``(res, delta)`` (``delta`` None if singular)."""
    m, n = X.shape
    res, E, a, b, alpha, beta, _ = _blocks(F, times, X, P, flip) if blocks is None else blocks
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
