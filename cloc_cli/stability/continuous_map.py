"""Reset-map certificate of the *continuous-time* loop (exact flow, zero-crossing resets).

The continuous analogue of :mod:`cloc_cli.stability.sampled` (after the impact maps and surface
Lyapunov functions of Goncalves, Megretski and Dahleh 2003, with the cone-copositive sign
conditions of Iervolino, Trenn and Vasca 2017). Closed loop ``xdot = A x``, ``e = c x``, reset
``x <- J x`` (``J = diag(a_r)``) at every zero of ``e`` after the last reset.

Checkpoints: ``R`` = the state just after a reset (``c z = 0``, the form is restricted to
``ker c``), ``T`` = an initial state or the state ``tau_max`` after the last checkpoint without a
zero of ``e``. The interval ``(0, tau_max]`` is cut into ``K`` cells ``[tau_k, tau_k + h]``. A
transition "the next zero lies in cell ``k``" has the map ``J expm(A tau)`` for some ``tau`` in
the cell; the LMI is written at ``tau_k``:

* sign rows ``c expm(A t_i) x >= 0`` at grid times ``t_i <= tau_k`` (``e`` keeps its sign
  before the zero; ``t_i > 0`` from ``R``), copositive multipliers as in the sampled case;
* "a zero lies in the cell": with ``w = expm(A tau_k) x``,
  ``h^2 L1^2 |w|^2 - (c w)^2 >= 0`` (``L1 = ||c A|| exp(||A|| h)`` bounds ``|de/dt|``);
* from ``R`` also Rolle's bound ``(tau_k + h)^2 L2^2 |x|^2 - (c A x)^2 >= 0``
  (``L2 = ||c A^2|| exp(||A|| (tau_k + h))``): a zero soon after a reset needs ``de/dt ~ 0``;

each with a non-negative multiplier. **Between grid points**
``expm(A tau) = expm(A s) expm(A tau_k)`` with ``||expm(A s) - I|| <= delta = exp(||A|| h) - 1``,
so by Young's inequality (``eta = delta``) ``V_out(J expm(A tau) x) <= (1 + eta) V_out(J F_k x) +
(1 + 1/eta) delta^2 rho |F_k x|^2`` for every ``tau`` in the cell, ``rho >= ||J' P_out J||`` (a
solver variable); the LMI is written with this bound, and the numpy check recomputes it with
the actual ``||J' P_out J||`` and its own ``expm(A tau_k)`` and demands ``VERIFY_MARGIN`` in
every cell. The tails ``R -> T``, ``T -> T`` (``expm(A tau_max)``) need no bound. ``K`` grows
with ``||A|| tau_max``; loops with fast modes and long intervals (the paper's at 150 Hz
crossover: ``||A|| ~ 1e4`` rad/s, intervals of milliseconds) need more cells than an LMI can
carry, and the result says so instead of trying.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg

from ..errors import AnalysisError
from ..model.closedloop import ClosedLoop
from .reset_map_lmi import (
    Transition,
    _solve_lmi,
    _unit,
    default_rows,
)
from .sampled_check import VERIFY_MARGIN

VERDICT_CONTINUOUS_MAP = "certified stable (continuous, reset-map LMI)"

#: the per-cell flow perturbation ``delta = exp(||A|| h) - 1`` the grid is built for
DELTA_TARGET = 0.02
#: most cells per interval range (an LMI of ``3 K`` blocks)
MAX_CELLS = 800


@dataclass(frozen=True)
class ContinuousCertificate:
    """Result of :func:`continuous_certificate`.

    Attributes
    ----------
    certified : bool
    attempted : bool
        False when the grid would need more than ``MAX_CELLS`` cells.
    tau_max : float
        Tail length (s).
    n_cells : int
    delta : float
        Flow perturbation per cell.
    lambda_factor : float
        Verified decrease of ``V`` per checkpoint.
    margin : float
        Smallest ``(lambda_min(Q) - between-grid bound) / lambda_max(P_in)`` over the cells.
    worst : str
    solve_seconds : float
    status : str
    blocking : tuple of str
    trajectory_max_ratio : float
        Largest ``V_next / V_prev`` along the simulated runs (NaN if not run).
    note : str
    P : dict of ndarray, optional
        The forms ``P["R"]``, ``P["T"]`` in the scaled coordinates ``_scaling(cl.A)``.
    U : list, optional
        The multipliers of each cell's transitions, as :func:`verify_continuous` takes them
        (so the certificate can be re-verified or perturbed without solving again).
    """

    certified: bool
    attempted: bool
    tau_max: float
    n_cells: int
    delta: float
    lambda_factor: float
    margin: float
    worst: str
    solve_seconds: float
    status: str
    blocking: tuple
    trajectory_max_ratio: float
    note: str = ""
    P: dict | None = field(repr=False, default=None)
    U: list | None = field(repr=False, default=None)

    def describe(self, timing: bool = True) -> str:
        """One sentence; ``timing=False`` leaves out the wall time (for byte-stable CSVs)."""
        if not self.attempted:
            return f"continuous reset-map LMI not attempted: {self.note}"
        if self.certified:
            took = f", {self.solve_seconds:.1f} s" if timing else ""
            return (f"continuous reset-map LMI: V shrinks by lambda = {self.lambda_factor:.6g}"
                    f" per reset (tau_max = {1e3 * self.tau_max:.4g} ms, {self.n_cells} cells,"
                    f" margin {self.margin:.3g}{took})")
        return f"continuous reset-map LMI: not certified ({self.note})"


@dataclass(frozen=True)
class _Cell:
    tr: Transition
    tau: float        # tau_k (0 for the tails' bookkeeping)
    bound: bool       # needs the between-grid bound


def _scaling(A: np.ndarray) -> np.ndarray:
    """``z = T x``: balancing, then ``chol(X)'`` with ``A_s' X + X A_s = -I``, ``A_s`` = the
    balanced ``A`` shifted to a stability margin of 1 % of its spectral radius."""
    n = A.shape[0]
    _, (d, _) = scipy.linalg.matrix_balance(A, permute=False, separate=True)
    Ab = A * d[None, :] / d[:, None]
    ev = np.linalg.eigvals(Ab)
    shift = max(float(np.max(ev.real)), 0.0) + 0.01 * float(np.max(np.abs(ev)))
    X = scipy.linalg.solve_continuous_lyapunov((Ab - shift * np.eye(n)).T, -np.eye(n))
    L = np.linalg.cholesky((X + X.T) / 2)
    return L.T / d[None, :]


def _young(delta: float) -> tuple[float, float]:
    """``(1 + eta, (1 + 1/eta) delta^2)`` with ``eta = delta``: Young's inequality for
    ``(a + b)' P (a + b)`` with ``|b| <= delta |F z|``."""
    return 1.0 + delta, (1.0 + 1.0 / delta) * delta**2


def _cells(A, J, c, tau_max: float, K: int, rows: dict) -> list[_Cell]:
    n = A.shape[0]
    h = tau_max / K
    delta = float(np.expm1(np.linalg.norm(A, 2) * h))
    grow, tail = _young(delta)
    step = scipy.linalg.expm(A * h)
    F = [np.eye(n)]
    for _ in range(K):
        F.append(step @ F[-1])
    cr = np.array([c @ Fk for Fk in F])          # e at t_i = i h
    nA = np.linalg.norm(A, 2)
    L1 = np.linalg.norm(c @ A) * np.exp(nA * h)
    cA, cA2 = c @ A, c @ A @ A
    Wc = scipy.linalg.null_space(c[None, :])
    out = []
    for k in range(K):
        w_near = F[k].T @ (h**2 * L1**2 * np.eye(n) - np.outer(c, c)) @ F[k]
        L2 = np.linalg.norm(cA2) * np.exp(nA * (k + 1) * h)
        rolle = ((k + 1) * h) ** 2 * L2**2 * np.eye(n) - np.outer(cA, cA)
        S_R = (w_near,) + ((rolle,) if ((k + 1) * h * L2) < np.linalg.norm(cA) else ())
        sel = tuple(i for i in rows.get(f"RR{k}", default_rows(k + 1)) if i >= 1)
        E = _unit(cr[list(sel)]) if sel else None
        # between grid points: V_out(J expm(A tau) x) <= (1 + eta) V_out(J F_k x)
        #   + (1 + 1/eta) delta^2 rho_R |F_k x|^2, rho_R I >= J' P_R J (solver variable)
        M = np.sqrt(grow) * (J @ F[k])
        G = tail * (F[k].T @ F[k])
        out.append(_Cell(Transition("RR", k, "R", "R", M, sel, E, Wc, S_R, G), k * h, True))
        sel = rows.get(f"TR{k}", default_rows(k + 1))
        out.append(_Cell(Transition("TR", k, "T", "R", M, tuple(sel), _unit(cr[list(sel)]),
                                    None, (w_near,), G), k * h, True))
    sel = tuple(i for i in rows.get("RT", default_rows(K + 1, 12)) if i >= 1)
    out.append(_Cell(Transition("RT", K, "R", "T", F[K], sel, _unit(cr[list(sel)]), Wc), 0.0,
                     False))
    sel = rows.get("TT", default_rows(K + 1, 12))
    out.append(_Cell(Transition("TT", K, "T", "T", F[K], tuple(sel), _unit(cr[list(sel)])), 0.0,
                     False))
    return out


def verify_continuous(A, J, c, tau_max: float, K: int, cells: list[_Cell], P: dict, U: list,
                      margin: float = VERIFY_MARGIN):
    """Numpy check: every map and sign row rebuilt with its own ``scipy.linalg.expm(A tau_k)``,
    negative multipliers clipped, and ``lambda_min(Q) >= between-grid bound + margin
    lambda_max(P_in)`` per cell. Returns ``(margin, worst label, lambda)``."""
    h = tau_max / K
    delta = float(np.expm1(np.linalg.norm(A, 2) * h))
    grow, tail = _young(delta)
    P = {k: (np.asarray(v) + np.asarray(v).T) / 2 for k, v in P.items()}
    top = {k: float(np.linalg.eigvalsh(v).max()) for k, v in P.items()}
    if min(float(np.linalg.eigvalsh(v).min()) for v in P.values()) <= 0:
        return -np.inf, "P", np.inf
    worst, label, lam_worst = np.inf, "", 0.0
    flows: dict = {}

    def flow(i: int) -> np.ndarray:
        # expm(A i h), each grid time once (the solver propagated one step instead)
        if i not in flows:
            flows[i] = scipy.linalg.expm(A * (i * h))
        return flows[i]

    for cell, Uq in zip(cells, U, strict=True):
        tr = cell.tr
        F = flow(tr.j)
        M = J @ F if tr.name in ("RR", "TR") else F
        W = np.eye(A.shape[0]) if tr.W is None else tr.W
        Pout = P[tr.kind_out]
        if cell.bound:
            # every tau in the cell (Young's inequality, module docstring)
            rho = float(np.linalg.eigvalsh(J.T @ Pout @ J).max())
            Q = P[tr.kind_in] - grow * M.T @ Pout @ M - tail * rho * F.T @ F
        else:
            Q = P[tr.kind_in] - M.T @ Pout @ M
        mult, mu = (Uq if isinstance(Uq, tuple) else (Uq, np.zeros(0)))
        if tr.E is not None and mult is not None:
            E = _unit(np.array([c @ flow(i) for i in tr.rows]))
            Q = Q - E.T @ np.clip((mult + mult.T) / 2, 0.0, None) @ E
        for Sk, m_k in zip(tr.S, mu, strict=False):
            Q = Q - max(float(m_k), 0.0) * Sk
        lam = float(np.linalg.eigvalsh(W.T @ ((Q + Q.T) / 2) @ W).min())
        rel = lam / top[tr.kind_in]
        lam_worst = max(lam_worst, 1.0 - rel)
        if rel < worst:
            worst, label = rel, tr.label
    return float(worst), label, float(lam_worst) if worst >= margin else float("nan")


def _simulate_checkpoints(A, J, c, x0: np.ndarray, tau_max: float, horizon: float,
                          n_sub: int = 64):
    """Event-driven runs of the continuous reset law, returning per run the checkpoint kinds,
    unit states and log scales: ``T`` at the start and exactly ``tau_max`` after a checkpoint
    without a zero of ``e``, ``R`` just after each reset (the zero located by bisection on
    ``expm``, 50 halvings of a step of ``tau_max / n_sub``). A run whose state after a reset is
    at the bisection's noise level (``1e-12`` of its norm before; the exact state is 0, as with a
    full reset of a first-order loop) ends there."""
    dt = tau_max / n_sub
    out = []
    for x in x0:
        x = x / np.linalg.norm(x)
        log = 0.0
        kinds, states, logs = ["T"], [x.copy()], [0.0]
        t, since = 0.0, 0.0
        sign = np.sign(c @ x)
        while t < horizon:
            if not np.any(x):   # the state reached 0 exactly (full reset of a first-order loop)
                break
            h = min(dt, tau_max - since)
            xn = scipy.linalg.expm(A * h) @ x
            en = float(c @ xn)
            if sign != 0 and en * sign <= 0.0:
                lo, hi = 0.0, h
                for _ in range(50):
                    mid = 0.5 * (lo + hi)
                    if float(c @ scipy.linalg.expm(A * mid) @ x) * sign > 0:
                        lo = mid
                    else:
                        hi = mid
                before = scipy.linalg.expm(A * hi) @ x
                x = J @ before
                if np.linalg.norm(x) <= 1e-12 * np.linalg.norm(before):
                    break
                t += hi
                since = 0.0
                kinds.append("R")
                # the sign of e just after the reset decides the next zero
                sign = np.sign(c @ A @ x) if np.sign(c @ A @ x) != 0 else -sign
            else:
                x = xn
                t += h
                since += h
                if en != 0.0:
                    sign = np.sign(en)
                if since >= tau_max * (1 - 1e-12):
                    kinds.append("T")
                    since = 0.0
                else:
                    continue
            states.append(x.copy())
            logs.append(log)
            nr = np.linalg.norm(x)
            if nr > 0:
                x = x / nr
                log += np.log(nr)
        out.append((kinds, states, logs))
    return out


def continuous_certificate(cl: ClosedLoop, reset_interval_max: float, seed: int = 0,
                           tail_factor: float = 1.5, n_runs: int = 8,
                           max_cells: int = MAX_CELLS) -> ContinuousCertificate:
    """Search and verify the continuous reset-map certificate of ``cl``.

    Parameters
    ----------
    cl : ClosedLoop
    reset_interval_max : float
        Longest reset interval seen in simulation (s); ``tau_max = tail_factor`` times it.
    seed : int
        Seed of the runs along which ``V`` is checked.
    max_cells : int
        Give up (``attempted = False``) when the grid would need more cells.
    """
    if not np.any(cl.reset_mask):
        raise AnalysisError("the reset-map LMI needs a controller with reset states")
    if not (np.isfinite(reset_interval_max) and reset_interval_max > 0):
        raise AnalysisError(f"expected a positive reset interval; found {reset_interval_max}")
    A0 = np.asarray(cl.A, float)
    T = _scaling(A0)
    Ti = np.linalg.inv(T)
    A = T @ A0 @ Ti
    J = T @ np.diag(cl.a_r) @ Ti
    c = np.asarray(cl.C_e, float) @ Ti
    tau_max = tail_factor * reset_interval_max
    nA = np.linalg.norm(A, 2)
    K = int(np.ceil(nA * tau_max / np.log1p(DELTA_TARGET)))
    delta = DELTA_TARGET
    if K > max_cells:
        return ContinuousCertificate(False, False, tau_max, K, delta, np.nan, np.nan, "", 0.0,
                                     "not solved", (), np.nan,
                                     note=f"||A|| tau_max = {nA * tau_max:.3g} needs {K} cells "
                                          f"(> {max_cells}) for delta = {DELTA_TARGET}")
    cells = _cells(A, J, c, tau_max, K, {})
    trs = [cell.tr for cell in cells]
    t0 = time.perf_counter()
    sol = _solve_lmi(trs, A.shape[0], rho_map=J)
    seconds = time.perf_counter() - t0
    blocking = ()
    if sol.P is not None and sol.duals.sum() > 0:
        order = np.argsort(-sol.duals)[:4]
        blocking = tuple(f"{trs[q].label} ({100 * sol.duals[q] / sol.duals.sum():.0f} %)"
                         for q in order if sol.duals[q] / sol.duals.sum() >= 0.01)
    if sol.P is None or sol.t <= 0:
        return ContinuousCertificate(False, True, tau_max, K, delta, np.nan, np.nan, "", seconds,
                                     sol.status, blocking, np.nan,
                                     note=f"LMI infeasible (t = {sol.t:.3g}; blocking: "
                                          f"{', '.join(blocking) or '-'})")
    margin, worst, lam = verify_continuous(A, J, c, tau_max, K, cells, sol.P, sol.U)
    if not margin >= VERIFY_MARGIN:
        return ContinuousCertificate(False, True, tau_max, K, delta, lam, margin, worst, seconds,
                                     sol.status, blocking, np.nan, P=sol.P, U=sol.U,
                                     note=f"numpy check failed at {worst} (margin {margin:.3g} "
                                          f"after the between-grid bound)")
    rng = np.random.default_rng(seed)
    runs = _simulate_checkpoints(A, J, c, rng.standard_normal((n_runs, A.shape[0])), tau_max,
                                 horizon=20 * tau_max)
    ratio = 0.0
    for kinds, states, logs in runs:
        V = [np.log(s @ sol.P[k] @ s) + 2 * lg for k, s, lg in zip(kinds, states, logs,
                                                                      strict=True)]
        if len(V) > 1:
            ratio = max(ratio, float(np.exp(np.max(np.diff(V)))))
    ok = ratio <= lam * (1 + 1e-9)
    return ContinuousCertificate(bool(ok), True, tau_max, K, delta, lam, margin, worst, seconds,
                                 sol.status, blocking, ratio, P=sol.P, U=sol.U,
                                 note="" if ok else f"V grew along a run (ratio {ratio:.6g})")
