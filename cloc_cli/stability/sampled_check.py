"""Independent (numpy-only) verification of a sampled certificate: every matrix inequality
rebuilt from the loop with matrix powers and clipped multipliers, and ``V`` along simulated
trajectories."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from ..errors import AnalysisError
from .reset_map_lmi import Transition, _unit
from .sampled_loop import SampledLoop
from .sampled_runs import SampledRuns

#: relative eigenvalue margin the numpy check demands of every matrix inequality,
#: ``lambda_min(Q_q) >= VERIFY_MARGIN * lambda_max(P_in)``: six orders of magnitude above the
#: rounding error of forming ``Q_q`` (about ``n * 1e-16 * ||M||^2 ||P||``, ``||M|| < 10^2`` here)
VERIFY_MARGIN = 1e-9
#: relative tolerance of the trajectory check ``V_next <= lambda V_prev (1 + tol)``
TRAJECTORY_TOL = 1e-9


# ----------------------------------------------------------------------------------------------
# verification (numpy only)
# ----------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class SampledCheck:
    """Independent check of a sampled certificate.

    Attributes
    ----------
    margin : float
        ``min_q lambda_min(Q_q) / lambda_max(P_in)`` with clipped ``U`` (must be
        ``>= VERIFY_MARGIN``).
    worst : str
        Label of the transition with the smallest margin.
    lambda_factor : float
        ``1 - margin``: the decrease of ``V`` per checkpoint the check proves.
    min_eig_P : float
        ``min_k lambda_min(P_k) / max_k lambda_max(P_k)``; must be > 0.
    clipped : float
        Largest negative ``U`` entry that was clipped, relative to ``max |U|`` (0 if none).
    passed : bool
    """

    margin: float
    worst: str
    lambda_factor: float
    min_eig_P: float
    clipped: float
    passed: bool


def _rebuild(loop: SampledLoop, tr: Transition) -> tuple[np.ndarray, np.ndarray | None,
                                                        np.ndarray | None]:
    """``(M, E, W)`` of ``tr`` from the loop with matrix powers (independent of
    :func:`_transitions` and :func:`_macro_transitions`). A transition out of a reset after
    ``k = tr.ones`` one-sample intervals (the macro form; ``k = 0`` otherwise) starts from
    ``(J Phi)^(k+1) v``, the error at the ``i``-th reset of the prefix being
    ``c (J Phi)^(i+1) v`` with the sign ``(-1)^i``; ``RC`` is ``tr.j`` of them to ``C``."""
    mp = np.linalg.matrix_power
    Phi, J, c = loop.Phi, loop.J, loop.c
    JP = J @ Phi
    k = int(getattr(tr, "ones", 0))
    prefix = [-c] + [(-1.0) ** i * (c @ mp(JP, i + 1)) for i in range(k)]
    A, s = mp(JP, k + 1), (-1.0) ** k    # the state after the prefix, the interval's sign
    if tr.name == "RR":
        M = mp(Phi, tr.j - 1) @ A
        E = prefix + [s * (c @ mp(Phi, i) @ A) for i in tr.rows] + [-s * (c @ mp(Phi, tr.j) @ A)]
    elif tr.name == "RT":
        M = mp(Phi, tr.j) @ A
        E = prefix + [s * (c @ mp(Phi, i) @ A) for i in tr.rows]
    elif tr.name == "RZ":
        return Phi @ A, None, scipy.linalg.null_space((c @ Phi @ mp(JP, k))[None, :])
    elif tr.name == "RC":
        K = tr.j
        E = ([-c] + [(-1.0) ** i * (c @ mp(JP, i + 1)) for i in range(K)]
             + [(-1.0) ** K * (c @ Phi @ mp(JP, K))])
        return mp(JP, K), _unit(np.array(E)), None
    elif tr.name == "TR":
        M = mp(Phi, tr.j - 1)
        E = [c @ mp(Phi, i) for i in tr.rows] + [-(c @ mp(Phi, tr.j))]
    elif tr.name == "TT":
        M = mp(Phi, tr.j)
        E = [c @ mp(Phi, i) for i in tr.rows]
    elif tr.name == "TZ":
        return Phi @ J, None, scipy.linalg.null_space(c[None, :])
    else:  # pragma: no cover - guarded by the dataclass users
        raise AnalysisError(f"unknown transition {tr.name!r}")
    return M, _unit(np.array(E)), None


def verify_sampled_certificate(loop: SampledLoop, transitions: list[Transition], P: dict,
                               U: list, margin: float = VERIFY_MARGIN) -> SampledCheck:
    """Recompute every matrix inequality with numpy (see :class:`SampledCheck`).

    ``loop`` must be in the coordinates of ``P`` (kind -> matrix; the scaled ones); ``U[q]`` is the
    multiplier of ``transitions[q]`` (None for the equality transitions). Negative entries of
    ``U`` are clipped to zero before use, so the S-procedure term is non-negative on the cone.
    """
    P = {k: (np.asarray(v, float) + np.asarray(v, float).T) / 2 for k, v in P.items()}
    top = {k: float(np.linalg.eigvalsh(v).max()) for k, v in P.items()}
    bottom = min(float(np.linalg.eigvalsh(v).min()) for v in P.values())
    min_eig_P = bottom / max(top.values())
    worst_margin, worst = np.inf, ""
    clipped = 0.0
    for tr, Uq in zip(transitions, U, strict=True):
        M, E, W = _rebuild(loop, tr)
        Q = P[tr.kind_in] - M.T @ P[tr.kind_out] @ M
        if E is not None:
            Uq = np.asarray(Uq, float)
            Uq = (Uq + Uq.T) / 2
            big = float(np.max(np.abs(Uq))) if Uq.size else 0.0
            if big > 0 and Uq.min() < 0:
                clipped = max(clipped, float(-Uq.min() / big))
            Uq = np.clip(Uq, 0.0, None)
            Q = Q - E.T @ Uq @ E
        else:
            Q = W.T @ Q @ W
        lam = float(np.linalg.eigvalsh((Q + Q.T) / 2).min()) / top[tr.kind_in]
        if lam < worst_margin:
            worst_margin, worst = lam, tr.label
    passed = bool(min_eig_P > 0 and worst_margin >= margin)
    return SampledCheck(float(worst_margin), worst, float(1.0 - worst_margin), float(min_eig_P),
                        float(clipped), passed)


@dataclass(frozen=True)
class TrajectoryCheck:
    """``V`` along simulated trajectories, at every checkpoint.

    Attributes
    ----------
    n_runs, n_checkpoints : int
    max_ratio : float
        Largest ``V_next / V_prev`` seen (must be ``<= lambda (1 + TRAJECTORY_TOL)``).
    passed : bool
    curves : tuple of (ndarray, ndarray)
        For the first 12 runs: checkpoint sample indices and ``log10(V / V_first)`` (for the
        figure).
    """

    n_runs: int
    n_checkpoints: int
    max_ratio: float
    passed: bool
    curves: tuple = ()


def check_trajectories(runs: SampledRuns, P: dict, lambda_factor: float,
                       tol: float = TRAJECTORY_TOL) -> TrajectoryCheck:
    """Evaluate ``V`` at every recorded checkpoint of ``runs`` (scaled coordinates; ``P``: kind
    -> matrix)."""
    P = {k: np.asarray(v, float) for k, v in P.items()}
    worst = -np.inf
    count = 0
    curves = []
    for kinds, states, logs, samples in runs.checkpoints:
        if kinds.size < 2:
            continue
        V = np.array([s @ P[k] @ s for k, s in zip(kinds, states, strict=True)])
        logV = np.log(V) + 2 * logs
        worst = max(worst, float(np.max(np.diff(logV))))
        count += kinds.size
        if len(curves) < 12:
            curves.append((np.asarray(samples), (logV - logV[0]) / np.log(10)))
    ratio = float(np.exp(worst)) if np.isfinite(worst) else 0.0
    return TrajectoryCheck(len(runs.checkpoints), count, ratio,
                           bool(ratio <= lambda_factor * (1 + tol)), tuple(curves))
