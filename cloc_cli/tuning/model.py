"""The fast DF model for tuning, built from the compiled filter (or the whole controller), and
batch evaluation of the slope objective and the loop constraints.

**Filter.** The reset states ``x1`` of the compiled system (the series CLOC lags, first in the
chain) and its linear rest ``x2`` (downstream, never reset) give the DF and its third harmonic
as ``P + Q . g`` with only ``g = (I + A_rho E)^-1 A_rho u`` depending on ``A_rho``
(:class:`ResetResponse`; formulas in :mod:`cloc_cli.tuning.kernel`).

**Loop.** With a plant and the whole controller around the CLOC filter (the filter first, fed by
the error, then linear blocks such as a PI and a low-pass), the controller's DF and its third
harmonic at any frequency are ``P + Q . g`` in the same ``g(A_rho)``: the :class:`ResetResponse`
of the compiled unit-gain controller. For a candidate ``A_rho`` the loop is
``L_n = K_p G_n(w) P(j n w)`` with ``K_p = 1 / |G_1(w_c) P(j w_c)|`` re-solved so the DF open
loop crosses 0 dB at ``w_c``; the phase margin at ``w_c`` and ``|L_3 / L_1|`` do not depend on
``K_p``. Gain margins come from the -180 deg crossings of the unwrapped phase on a log grid
(``MARGIN_GRID_HZ``), magnitudes interpolated in log frequency. A combination that violates a
constraint scores ``CONSTRAINT_OFFSET`` plus its shortfall, so feasible points rank first. The
tuned point's figures are re-computed by the core path (:func:`cloc_cli.tuning.run.loop_figures`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import AnalysisError
from ..model.df import (
    RHO_MARGIN,
    describing_function,
    expm_grid,
    periodic_validity,
    reset_relevant_states,
)
from ..model.plant import Plant
from ..model.system import ResetSystem
from .kernel import filter_response_batch, measure_objective_batch
from .objective import measures_from_response
from .problem import TWO_PI, ClocProblem, LoopConstraints, check_points

#: Grid of the fast gain-margin search (Hz, points): the same span as the analysis summary grid.
MARGIN_GRID_HZ = (0.1, 2.0e4, 400)
#: Frequencies of a ``third_harmonic_max_db`` range.
THIRD_HARMONIC_POINTS = 25
#: Score of a combination that violates a loop constraint: this offset plus the violation
#: (deg or dB), so feasible points always rank first and infeasible ones by how far they are.
CONSTRAINT_OFFSET = 1.0e6
#: Weight of the squared violation (per deg or dB) added to ``J`` during refinement.
CONSTRAINT_PENALTY = 1.0


# ----------------------------------------------------------------------------- fast DF model


@dataclass(frozen=True)
class ResetResponse:
    """The ``A_rho``-independent part of a reset system's DF at frequencies ``omega``.

    The system's reset states ``x1`` must be a lower-triangular chain fed by its input (the
    series CLOC lags, first in the chain) and the rest ``x2`` linear and downstream. Then, with
    ``g = (I + diag(a) E)^-1 diag(a) u`` (forward substitution)::

        G_1(w; a) = P + Q . g          G_3(w; a) = P3 + Q3 . g

    Shapes: ``E`` (M, N, N), ``u`` (M, N), ``P``/``P3`` (M,), ``Q``/``Q3`` (M, N) complex;
    ``jump`` (M, N): the output jump at a reset is ``w (u - (I + E) g) . C1`` (see
    :func:`reset_jump_ratio`), ``C1`` = ``c1`` (N,).
    """

    omega: np.ndarray
    E: np.ndarray
    u: np.ndarray
    P: np.ndarray
    Q: np.ndarray
    P3: np.ndarray
    Q3: np.ndarray
    c1: np.ndarray


def reset_response(system: ResetSystem, omega: np.ndarray) -> ResetResponse:
    """Precompute :class:`ResetResponse` of ``system`` at ``omega`` (rad/s), shape (M,).

    Derivation (Guo-Wang-Xie, REFERENCE.md): with ``c^T(w) = C1 + C2 (jwI - A22)^-1 A21`` and
    ``d(w) = D + C2 (jwI - A22)^-1 B2`` the downstream part seen from ``x1``,
    ``r^T = c^T (jwI - A11)^-1``, ``Theta_D B = -kf Delta (g - lb)``, ``kf = 2 w^2 / pi``,
    ``lb = Lambda^-1 B1``, ``u = Delta lb``: ``G_1 = r B1 + d + j r Theta_D B`` and
    ``G_3 = j r_3 Theta_D B`` with ``r_3`` the same row at ``3 w``.
    """
    omega = np.asarray(omega, float)
    M = omega.size
    i1 = np.flatnonzero(system.reset_mask)
    i2 = np.flatnonzero(~system.reset_mask)
    if not np.array_equal(reset_relevant_states(system), system.reset_mask):
        raise AnalysisError("the fast tuning model needs the reset lags first in the chain (fed "
                            "by the error, nothing linear before them)")
    A, B = system.A[np.ix_(i1, i1)], system.B[i1]
    if np.any(np.triu(A, 1)):
        raise AnalysisError("the fast tuning model needs lower-triangular reset dynamics")
    n = A.shape[0]
    eye = np.eye(n)

    def rows(w):
        jw = (1j * w).reshape(-1, 1, 1)
        A22 = system.A[np.ix_(i2, i2)]
        h = np.linalg.solve(np.swapaxes(jw * np.eye(i2.size) - A22, 1, 2),
                            np.broadcast_to(system.C[i2].astype(complex).reshape(-1, 1),
                                            (w.size, i2.size, 1)))[..., 0]
        c_eff = system.C[i1] + h @ system.A[np.ix_(i2, i1)]
        d_eff = system.D + h @ system.B[i2]
        r = np.linalg.solve(np.swapaxes(jw * eye - A, 1, 2), c_eff[..., None])[..., 0]
        return r, d_eff

    E = np.tril(expm_grid(A, np.pi / omega))  # exact: A is lower triangular
    lam = omega.reshape(-1, 1, 1) ** 2 * eye + A @ A
    lb = np.linalg.solve(lam, np.broadcast_to(B.reshape(n, 1), (M, n, 1)))[..., 0]
    Delta = eye + E
    u = np.einsum("mij,mj->mi", Delta, lb)
    kf = 2 * omega**2 / np.pi
    r, d_eff = rows(omega)
    c1 = np.einsum("mi,mij->mj", r, Delta)
    P = r @ B + d_eff + 1j * kf * np.einsum("mi,mi->m", c1, lb)
    Q = -1j * kf[:, None] * c1
    r3, _ = rows(3 * omega)
    c3 = np.einsum("mi,mij->mj", r3, Delta)
    P3 = 1j * kf * np.einsum("mi,mi->m", c3, lb)
    Q3 = -1j * kf[:, None] * c3
    return ResetResponse(omega, np.ascontiguousarray(E), np.ascontiguousarray(u), P,
                         np.ascontiguousarray(Q), P3, np.ascontiguousarray(Q3),
                         np.asarray(system.C[i1], float))


def reset_g(resp: ResetResponse, gammas: np.ndarray) -> np.ndarray:
    """``g`` of every combination at every frequency, shape (S, M, N) (numpy path)."""
    gammas = np.asarray(gammas, float)
    S, N = gammas.shape
    M = resp.E.shape[0]
    g = np.zeros((S, M, N))
    for m in range(N):
        acc = np.broadcast_to(resp.u[:, m], (S, M)).copy()
        for k in range(m):
            acc -= resp.E[:, m, k] * g[:, :, k]
        a = gammas[:, m : m + 1]
        g[:, :, m] = a * acc / (1.0 + a * resp.E[:, m, m])
    return g


def harmonics_batch(resp: ResetResponse, gammas) -> tuple[np.ndarray, np.ndarray]:
    """``(G_1, G_3)`` of a batch, each shape (S, M) complex."""
    g = reset_g(resp, np.atleast_2d(gammas))
    return resp.P + np.einsum("mn,smn->sm", resp.Q, g), \
        resp.P3 + np.einsum("mn,smn->sm", resp.Q3, g)


def reset_jump_ratio(resp: ResetResponse, gammas) -> np.ndarray:
    """Output jump at a reset relative to the first-harmonic amplitude, shape (S, M).

    In the periodic response to ``sin(w t)`` the reset states jump at each zero crossing by
    ``Delta x1 = w (u - (I + E) g)`` (from ``x(0+) = -w g`` and half-wave antisymmetry), and the
    output by ``C1 Delta x1``: ``C1`` is the high-frequency gain of what follows the reset
    states (the CLOC filter's linear part). The ratio ``|C1 Delta x1| / |G_1|`` is independent
    of the output gain ``K_p``."""
    gammas = np.atleast_2d(np.asarray(gammas, float))
    g = reset_g(resp, gammas)
    dx = resp.omega[None, :, None] * (resp.u[None] - g - np.einsum("mij,smj->smi", resp.E, g))
    G1 = resp.P + np.einsum("mn,smn->sm", resp.Q, g)
    return np.abs(dx @ resp.c1) / np.abs(G1)


# ----------------------------------------------------------------------------- loop model


@dataclass(frozen=True)
class LoopFigures:
    """Fast-model loop figures of a batch, each shape (S,) (NaN where undefined)."""

    kp: np.ndarray
    phase_margin_deg: np.ndarray
    third_harmonic_db: np.ndarray        # at the crossover
    third_harmonic_max_db: np.ndarray    # over the constraint range (= at crossover without)
    gain_margin_db: np.ndarray
    lower_gain_margin_db: np.ndarray
    violation: np.ndarray                # sum of shortfalls (deg or dB); 0 = feasible

    @property
    def feasible(self) -> np.ndarray:
        return self.violation <= 0


@dataclass(frozen=True)
class LoopModel:
    """The ``A_rho``-independent part of the loop (see module docstring).

    ``resp`` holds the unit-gain controller at the frequencies ``[w_c, range..., grid...]``;
    ``plant1``/``plant3`` the plant at ``w`` and ``3 w`` there; ``n_range``/``n_grid`` the
    sizes of the third-harmonic range and the margin grid (0 when not needed).
    """

    crossover_hz: float
    resp: ResetResponse
    plant1: np.ndarray
    plant3: np.ndarray
    n_range: int
    n_grid: int
    constraints: LoopConstraints = field(default_factory=LoopConstraints)

    def fingerprint(self) -> list:
        c = self.constraints
        return [self.crossover_hz, self.n_range, self.n_grid, c.phase_margin_deg,
                c.gain_margin_db, c.lower_gain_margin_db, c.third_harmonic_max_db,
                list(c.third_harmonic_range_hz or ())]

    def arrays(self):
        r = self.resp
        return (r.omega, r.E, r.u, r.P, r.Q, r.P3, r.Q3, self.plant1, self.plant3)


def build_loop_model(shape: ResetSystem, plant: Plant, crossover_hz: float,
                     constraints: LoopConstraints | None = None,
                     margins: bool | None = None) -> LoopModel:
    """Loop model of the unit-gain controller ``shape`` (ResetSystem, CLOC lags first) with
    ``plant`` (:class:`cloc_cli.model.plant.Plant`) for a crossover at ``crossover_hz``.

    ``margins`` forces the margin grid on (default: when a gain-margin constraint is set).
    """
    constraints = constraints or LoopConstraints()
    w_c = TWO_PI * crossover_hz
    omega = [np.array([w_c])]
    n_range = 0
    rng = constraints.third_harmonic_range_hz
    if constraints.third_harmonic_max_db is not None and rng is not None:
        omega.append(TWO_PI * np.logspace(math.log10(rng[0]), math.log10(rng[1]),
                                          THIRD_HARMONIC_POINTS))
        n_range = THIRD_HARMONIC_POINTS
    n_grid = 0
    if constraints.margins_needed if margins is None else margins:
        f0, f1, n = MARGIN_GRID_HZ
        lo, hi = plant.omega_range
        grid = TWO_PI * np.logspace(math.log10(f0), math.log10(f1), n)
        grid = grid[(grid >= lo) & (grid <= hi)]
        omega.append(grid)
        n_grid = grid.size
    omega = np.concatenate(omega)
    resp = reset_response(shape, omega)
    plant1 = plant.frequency_response(omega, outside="nan")
    plant3 = plant.frequency_response(3 * omega, outside="nan")
    if not np.isfinite(plant1[0]):
        raise AnalysisError(f"the plant is not known at the crossover {crossover_hz:g} Hz")
    return LoopModel(float(crossover_hz), resp, plant1, plant3, n_range, n_grid, constraints)


def _margins_batch(omega: np.ndarray, L: np.ndarray):
    """Gain margins ``(gm_db, lower_gm_db)`` (S,) from loops ``L`` (S, K) on ``omega`` (K,):
    the smallest increase at a -180 deg crossing with ``|L| < 1`` and the reduction closest to
    0 dB at one with ``|L| > 1`` (negative), NaN where there is none (as
    :func:`cloc_cli.analysis.loop.gain_margin`)."""
    ph = np.degrees(np.unwrap(np.angle(L), axis=1))
    d = np.mod(ph + 180.0, 360.0)
    d = np.where(d > 180, d - 360, d)
    cross = (np.sign(d[:, :-1]) != np.sign(d[:, 1:])) & (np.abs(d[:, :-1] - d[:, 1:]) < 180)
    t = np.where(cross, d[:, :-1] / np.where(cross, d[:, :-1] - d[:, 1:], 1.0), 0.0)
    logmag = np.log10(np.abs(L))
    mag = 10.0 ** (logmag[:, :-1] + t * (logmag[:, 1:] - logmag[:, :-1]))
    below = cross & (mag < 1)
    above = cross & (mag > 1)
    with np.errstate(divide="ignore", invalid="ignore"):
        gm = np.where(below.any(1), -20 * np.log10(np.max(np.where(below, mag, 0), axis=1)),
                      np.nan)
        lgm = np.where(above.any(1),
                       -20 * np.log10(np.min(np.where(above, mag, np.inf), axis=1)), np.nan)
    return gm, lgm


def evaluate_loop(lm: LoopModel, gammas, batch: int = 2048) -> LoopFigures:
    """Loop figures of a batch of ``A_rho`` (S, N) by the fast model, each (S,)."""
    gammas = np.atleast_2d(np.asarray(gammas, float))
    parts = [_evaluate_loop(lm, gammas[i:i + batch]) for i in range(0, gammas.shape[0], batch)]
    if not parts:
        parts = [_evaluate_loop(lm, gammas)]
    return LoopFigures(*(np.concatenate([getattr(p, f) for p in parts])
                         for f in LoopFigures.__dataclass_fields__))


def _evaluate_loop(lm: LoopModel, gammas) -> LoopFigures:
    G1, G3 = harmonics_batch(lm.resp, gammas)
    L1 = G1 * lm.plant1
    L3 = G3 * lm.plant3
    kp = 1.0 / np.abs(L1[:, 0])
    pm = np.mod(np.degrees(np.angle(L1[:, 0])) + 180.0, 360.0)
    pm = np.where(pm > 180.0, pm - 360.0, pm)
    with np.errstate(divide="ignore"):
        ratio = 20 * np.log10(np.abs(L3) / np.abs(L1))
    h3c = ratio[:, 0]
    c = lm.constraints
    s = slice(1, 1 + lm.n_range)
    h3max = np.max(ratio[:, s], axis=1) if lm.n_range else h3c
    S = gammas.shape[0]
    gm = lgm = np.full(S, np.nan)
    if lm.n_grid:
        g = slice(1 + lm.n_range, 1 + lm.n_range + lm.n_grid)
        gm, lgm = _margins_batch(lm.resp.omega[g], kp[:, None] * L1[:, g])
    v = np.zeros(S)
    if c.phase_margin_deg is not None:
        v += np.maximum(0.0, c.phase_margin_deg - pm)
    if c.third_harmonic_max_db is not None:
        v += np.maximum(0.0, h3max - c.third_harmonic_max_db)
    if c.gain_margin_db is not None:  # no crossing with |L| < 1: no upper limit, met
        v += np.maximum(0.0, c.gain_margin_db - np.nan_to_num(gm, nan=np.inf))
    if c.lower_gain_margin_db is not None:  # no crossing with |L| > 1: met
        v += np.maximum(0.0, c.lower_gain_margin_db - np.nan_to_num(-lgm, nan=np.inf))
    # a constrained figure the plant cannot give (NaN, e.g. beyond an FRF) is no feasibility
    v = np.where(np.isnan(v), np.inf, v)
    return LoopFigures(kp, pm, h3c, h3max, gm, lgm, v)


# ----------------------------------------------------------------------------- slope model


@dataclass(frozen=True)
class SlopeModel:
    """Everything about a problem's DF at the objective frequencies that does not depend on
    ``A_rho``.

    Attributes
    ----------
    omega : ndarray, shape (M,)
        Objective frequencies (rad/s).
    E, u, P, Q : ndarray
        Fast-model arrays (:class:`ResetResponse`), shapes (M, N, N), (M, N), (M,), (M, N).
    log10_step : float
        Spacing of the objective frequencies (decades).
    target_gain, target_phase : float
        ``20 alpha`` dB/dec and ``beta ln10`` in deg/dec.
    scale_gain, scale_phase : float
        Normalisers ``n_g``, ``n_p`` of the objective.
    mode : int
        Kernel mode (linear measure, RMS or worst of interval slopes;
        :mod:`cloc_cli.tuning.objective`).
    coef : ndarray
        Measure coefficients (M,) or interval weights (M - 1,).
    rho_diag : ndarray, shape (N,)
        Diagonal of ``expm(pi A / w)`` at the highest frequency the DF must be valid at (the
        band top or the objective's top): validity is ``|a_m| rho_diag_m < 1``.
    loop : LoopModel or None
        Loop-constraint model (only when the problem has constraints).
    """

    omega: np.ndarray
    E: np.ndarray
    u: np.ndarray
    P: np.ndarray
    Q: np.ndarray
    log10_step: float
    target_gain: float
    target_phase: float
    scale_gain: float
    scale_phase: float
    mode: int
    coef: np.ndarray
    rho_diag: np.ndarray
    loop: LoopModel | None = None

    @property
    def n(self) -> int:
        return self.u.shape[1]

    @property
    def points(self) -> int:
        """DF evaluations per combination (objective and loop frequencies)."""
        return self.omega.size + (0 if self.loop is None else self.loop.resp.omega.size)

    @property
    def targets(self) -> tuple[float, float]:
        return self.target_gain, self.target_phase

    @property
    def scales(self) -> tuple[float, float]:
        return self.scale_gain, self.scale_phase

    def fingerprint(self) -> tuple[list, list[np.ndarray]]:
        """What identifies this model (for checkpoint keys): scalars and arrays."""
        scalars = [self.target_gain, self.target_phase, self.scale_gain, self.scale_phase,
                   self.log10_step, self.mode]
        arrays = [self.omega, self.E, self.u, self.P, self.Q, self.coef, self.rho_diag]
        if self.loop is not None:
            scalars += self.loop.fingerprint()
            arrays += list(self.loop.arrays())
        return scalars, arrays


def build_model(problem: ClocProblem, points: int | None = None) -> SlopeModel:
    """Precompute the ``A_rho``-independent part of the filter DF at the objective's
    frequencies (``points`` overrides the problem's), and the loop model when the problem has
    loop constraints.

    Works on the compiled CLOC filter (:meth:`ClocProblem.system`, the core model): its reset
    states (the series lags) and the linear rest, downstream and never reset
    (:func:`reset_response`).
    """
    M = check_points(problem.points if points is None else points)
    obj = problem.slope_objective(M)
    f = obj.frequencies_hz()
    system = problem.system(np.zeros(problem.n))  # structure only: every lag reset
    resp = reset_response(system, TWO_PI * f)
    i1 = np.flatnonzero(system.reset_mask)
    w_top = TWO_PI * max(float(f[-1]), problem.band_hz[1])
    rho_diag = np.exp(np.pi * np.diag(system.A[np.ix_(i1, i1)]) / w_top)
    gain, phase = problem.target_slopes
    loop = None
    if problem.loop is not None and problem.constraints.any:
        loop = loop_model(problem)
    return SlopeModel(omega=resp.omega, E=resp.E, u=resp.u, P=resp.P, Q=resp.Q,
                      log10_step=obj.log10_step, target_gain=gain, target_phase=phase,
                      scale_gain=abs(gain) if gain != 0 else 20.0, scale_phase=abs(phase),
                      mode=obj.mode(), coef=np.ascontiguousarray(obj.coefficients()),
                      rho_diag=np.ascontiguousarray(rho_diag), loop=loop)


def loop_model(problem: ClocProblem, margins: bool | None = None) -> LoopModel:
    """Fast loop model of a problem with a loop (unit-gain controller around the filter)."""
    if problem.loop is None:
        raise AnalysisError("this tuning problem has no loop (plant and crossover)")
    lp = problem.loop
    shape = lp.controller(problem.cloc_block(np.zeros(problem.n))).shape()
    if int(np.count_nonzero(shape.reset_mask)) != problem.n:
        raise AnalysisError("tuning against the loop needs the CLOC filter as the only reset "
                            "element; the other blocks must be linear")
    if lp.index != 0:
        raise AnalysisError("tuning against the loop needs the CLOC filter first in the chain "
                            f"(fed by the error); it is block {lp.index}")
    return build_loop_model(shape, lp.plant, lp.crossover_hz, problem.constraints, margins)


@dataclass(frozen=True)
class BatchObjective:
    """Score, measured slopes and validity of a batch of combinations, each shape (S,).

    ``objective`` is the slope objective ``J`` where the loop constraints hold (all of them
    without constraints) and ``CONSTRAINT_OFFSET + violation`` elsewhere (+inf where the DF is
    invalid); ``raw`` is ``J`` and ``violation`` the constraint shortfall (zeros without
    constraints)."""

    objective: np.ndarray
    gain_slope: np.ndarray
    phase_slope: np.ndarray
    valid: np.ndarray
    raw: np.ndarray
    violation: np.ndarray


def _constrained(model: SlopeModel, gammas: np.ndarray, obj, gs, ps, ok) -> BatchObjective:
    obj = np.where(ok, obj, np.inf)
    v = np.zeros(obj.size)
    score = obj
    if model.loop is not None and ok.any():
        v[ok] = evaluate_loop(model.loop, gammas[ok]).violation
        score = np.where(v > 0, CONSTRAINT_OFFSET + v, obj)
    return BatchObjective(score, gs, ps, ok, obj, v)


def evaluate(model: SlopeModel, gammas) -> BatchObjective:
    """Objective (:mod:`cloc_cli.tuning.objective`) of many combinations at once (numba
    kernel), and the loop constraints when the model has them.

    Parameters
    ----------
    gammas : array_like, shape (S, N)
        Reset factors in [-1, 1], one combination per row.

    Returns
    -------
    BatchObjective
        ``objective`` is +inf where the DF is invalid.
    """
    gammas = np.ascontiguousarray(np.atleast_2d(np.asarray(gammas, dtype=float)))
    S = gammas.shape[0]
    obj = np.empty(S)
    gs = np.empty(S)
    ps = np.empty(S)
    ok = np.empty(S, dtype=np.bool_)
    measure_objective_batch(model.E, model.u, np.ascontiguousarray(model.P.real),
                            np.ascontiguousarray(model.P.imag),
                            np.ascontiguousarray(model.Q.real),
                            np.ascontiguousarray(model.Q.imag), gammas, model.rho_diag,
                            model.mode, model.coef, model.log10_step, model.target_gain,
                            model.target_phase, model.scale_gain, model.scale_phase, obj, gs,
                            ps, ok)
    return _constrained(model, gammas, obj, gs, ps, ok)


def _valid_numpy(model: SlopeModel, gammas: np.ndarray) -> np.ndarray:
    return np.all(np.abs(gammas) * model.rho_diag < 1 - RHO_MARGIN, axis=1)


def _objective_of_responses(model: SlopeModel, G: np.ndarray, gammas, ok) -> BatchObjective:
    J, gs, ps = measures_from_response(G, model.mode, model.coef, model.log10_step,
                                       model.targets, model.scales)
    return _constrained(model, np.atleast_2d(np.asarray(gammas, float)), J, gs, ps, ok)


def evaluate_numpy(model: SlopeModel, gammas) -> BatchObjective:
    """Same as :func:`evaluate` through the numpy batched response (vectorised reference)."""
    gammas = np.atleast_2d(np.asarray(gammas, dtype=float))
    G, _ = filter_response_batch(model.E, model.u, model.P, model.Q, gammas)
    return _objective_of_responses(model, G, gammas, _valid_numpy(model, gammas))


def evaluate_reference(problem: ClocProblem, gammas, points: int | None = None
                       ) -> BatchObjective:
    """One combination at a time through the core :func:`cloc_cli.model.df.describing_function`
    of the compiled CLOC block (slow reference for tests and benchmarks); validity by the core
    :func:`cloc_cli.model.df.periodic_validity` at the objective frequencies and the band top."""
    model = build_model(problem, points)
    gammas = np.atleast_2d(np.asarray(gammas, dtype=float))
    check = np.append(model.omega, TWO_PI * problem.band_hz[1])
    G, ok = [], []
    for g in gammas:
        sys = problem.system(g)
        G.append(describing_function(sys, model.omega).harmonic(1))
        ok.append(bool(np.all(periodic_validity(sys, check)[0])))
    return _objective_of_responses(model, np.array(G), gammas, np.array(ok))


def validity_margin(gammas) -> np.ndarray:
    """DF validity margin ``1 - max_i |gamma_i|``, shape (S,): ``1 - sup_w rho(A_rho E(w))``
    (``E`` lower triangular with diagonal ``exp(-pi w_p,i / w)``, which tends to 1 as
    ``w -> inf``)."""
    return 1.0 - np.max(np.abs(np.atleast_2d(gammas)), axis=1)
