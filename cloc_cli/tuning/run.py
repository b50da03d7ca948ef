"""``tune_cloc``: sweep + refinement + the solution family and its choice, the named measures
of every reported point, the loop figures, and the result object ``cloc tune`` reports."""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..analysis.loop import LoopSummary, loop_summary
from ..model.crone import complex_order_response
from ..model.df import RHO_MARGIN, describing_function
from ..parallel import DEFAULT_TIMEOUT_S
from .family import refine_on_family, trace_family
from .model import (
    SlopeModel,
    build_model,
    evaluate,
    evaluate_loop,
    harmonics_batch,
    loop_model,
    reset_jump_ratio,
    reset_response,
    validity_margin,
)
from .objective import Objective, measures_from_response
from .problem import TWO_PI, ClocProblem, check_points, check_step, check_top
from .refine import Refinement, TunePoint, point, refine
from .sweep import (
    CHUNK_SIZE,
    LARGE_RUN_COMBINATIONS,
    CheckpointStore,
    ProgressFn,
    SweepPlan,
    SweepResult,
    check_grid,
    grid_values,
    sweep,
)

# ----------------------------------------------------------------------------- full tuning


@dataclass(frozen=True)
class LandscapeSlice:
    """Objective on the grid of ``gamma_i`` x ``gamma_j`` with the others at the grid optimum
    (``j = i`` for ``N = 1``: a 1-D curve). ``objective`` shape (G, G) or (G,), NaN invalid."""

    i: int
    j: int
    values: np.ndarray
    objective: np.ndarray


@dataclass(frozen=True)
class TuneResult:
    """Result of :func:`tune_cloc`.

    Attributes
    ----------
    best : list of TunePoint
        Top ``K`` of grid and refined points, best first (``best[0]`` is the best objective).
    best_grid, best_refined : TunePoint
    reference : TunePoint or None
        The referenced controller's ``a_rho`` (e.g. Table I) under the same objective.
    chosen : TunePoint or None
        The choice in the solution family by the second criterion (source ``family``); None
        when the objective has no family, no exact solution exists, or no family point meets
        the loop constraints.
    family : FamilyTable or None
    choice : str
        How the tuned point was chosen (one line).
    loops : dict of str to LoopSummary
        Core-path loop figures of the ``tuned`` and ``reference`` points (with a loop).
    warnings : tuple of str
        What a user must know about the result (no exact solution, constraints not met, no
        crossover, no loop around the filter).
    improvement : float
        Relative objective reduction of refinement over the best grid point.
    """

    problem: ClocProblem
    model: SlopeModel
    step: float
    sweep: SweepResult
    refinement: Refinement
    best: list[TunePoint]
    best_grid: TunePoint
    best_refined: TunePoint
    reference: TunePoint | None
    slices: list[LandscapeSlice] = field(default_factory=list)
    chosen: TunePoint | None = None
    family: FamilyTable | None = None
    choice: str = ""
    loops: dict[str, LoopSummary] = field(default_factory=dict)
    warnings: tuple[str, ...] = ()

    @property
    def improvement(self) -> float:
        g = self.best_grid.objective
        return (g - self.best_refined.objective) / g if g > 0 else 0.0

    @property
    def tuned(self) -> TunePoint:
        """The tuned point: the family choice, else the best objective."""
        return self.chosen if self.chosen is not None else self.best[0]

    @property
    def tuned_a_rho(self) -> np.ndarray:
        return self.tuned.gammas


@dataclass(frozen=True)
class RunEstimate:
    """Size and estimated duration of a sweep."""

    combinations: int
    evaluations: int
    chunks: int
    seconds: float
    large: bool


def estimate_run(problem: ClocProblem, step: float, points: int, workers: int = 1
                 ) -> RunEstimate:
    """Grid size and time estimate (from timing a small batch in this process)."""
    check_grid(problem.n, step)  # before anything is allocated
    model = build_model(problem, points)
    plan = SweepPlan(problem.n, grid_values(step))
    probe = np.random.default_rng(0).uniform(-1, 1, size=(4096, problem.n))
    evaluate(model, probe[:2])  # compile
    t0 = time.perf_counter()
    evaluate(model, probe)
    rate = probe.shape[0] / max(time.perf_counter() - t0, 1e-9)
    seconds = plan.total / rate / max(1, workers)
    return RunEstimate(plan.total, plan.total * model.points, plan.n_chunks, seconds,
                       plan.total > LARGE_RUN_COMBINATIONS)


def landscape_slices(model: SlopeModel, values: np.ndarray, centre: np.ndarray,
                     landscape: np.ndarray | None = None) -> list[LandscapeSlice]:
    """Slices of the objective through ``centre`` (a grid point) along every pair of axes:
    cut from the sweep's ``landscape`` when it was kept, evaluated otherwise."""
    n = centre.size
    out = []
    if landscape is not None:
        at = [int(np.argmin(np.abs(values - c))) for c in centre]
        pairs = [(0, 0)] if n == 1 else [(i, j) for i in range(n) for j in range(i + 1, n)]
        for i, j in pairs:
            index = list(at)
            index[i] = slice(None)
            index[j] = slice(None)
            out.append(LandscapeSlice(i, j, values, np.asarray(landscape[tuple(index)], float)))
        return out
    if n == 1:
        res = evaluate(model, values[:, None])
        return [LandscapeSlice(0, 0, values, np.where(res.valid, res.objective, np.nan))]
    gi, gj = np.meshgrid(values, values, indexing="ij")
    for i in range(n):
        for j in range(i + 1, n):
            combos = np.repeat(centre[None, :], gi.size, axis=0)
            combos[:, i] = gi.ravel()
            combos[:, j] = gj.ravel()
            res = evaluate(model, combos)
            obj = np.where(res.valid, res.objective, np.nan).reshape(gi.shape)
            out.append(LandscapeSlice(i, j, values, obj))
    return out


def tune_cloc(problem: ClocProblem, step: float | None = None, points: int | None = None,
              top: int | None = None, workers: int = 1, scheduler=None,
              checkpoints: CheckpointStore | None = None, progress: ProgressFn | None = None,
              chunk_size: int = CHUNK_SIZE, scheduler_timeout_s: float = DEFAULT_TIMEOUT_S
              ) -> TuneResult:
    """Grid sweep + refinement of ``A_rho`` for a CLOC problem (module docstring).

    ``step``, ``points``, ``top`` default to the problem's (spec) values; the engine arguments
    (``workers``, ``scheduler``, ``scheduler_timeout_s``, ``checkpoints``) are those of
    :func:`~cloc_cli.tuning.sweep.sweep`.
    """
    step = check_step(problem.step if step is None else step, "step")
    points = check_points(problem.points if points is None else points, "points")
    top = check_top(problem.top if top is None else top, "top")
    if points != problem.points:
        problem = dataclasses.replace(problem, points=points)
    model = build_model(problem, points)
    sw = sweep(model, step, top=top, workers=workers, scheduler=scheduler,
               checkpoints=checkpoints, progress=progress, chunk_size=chunk_size,
               scheduler_timeout_s=scheduler_timeout_s)
    grid_points = [TunePoint(g, float(o), float(a), float(p), "grid")
                   for g, o, a, p in zip(sw.gammas, sw.objective, sw.gain_slope, sw.phase_slope,
                                         strict=True)]
    ref = refine(model, sw.gammas)
    refined: list[TunePoint] = []
    for p in ref.points:
        if not any(np.allclose(p.gammas, q.gammas, atol=1e-7, rtol=0) for q in refined):
            refined.append(p)
    candidates = grid_points + refined
    order = sorted(range(len(candidates)),
                   key=lambda k: (candidates[k].objective, candidates[k].source != "refined", k))
    best = [candidates[k] for k in order[:top]]
    best_refined = min(refined, key=lambda p: p.objective)
    reference = None
    if problem.reference_a_rho is not None:
        reference = point(model, problem.reference_a_rho, "reference")
    slices = landscape_slices(model, sw.values, grid_points[0].gammas, sw.landscape)
    warnings: list[str] = []
    chosen, family, choice = choose_in_family(problem, model, [p.gammas for p in refined]
                                              + [p.gammas for p in grid_points], best[0],
                                              warnings)
    # every reported point gets the same named measures (and loop figures)
    pts = best + ([chosen] if chosen is not None else []) + \
        ([reference] if reference is not None else [])
    table = point_measures(problem, np.array([p.gammas for p in pts]))
    pts = [p.with_measures({k: _num(v[i]) for k, v in table.items()}) for i, p in
           enumerate(pts)]
    best = pts[:len(best)]
    if chosen is not None:
        chosen = pts[len(best)]
    if reference is not None:
        reference = pts[-1]
    tuned = chosen if chosen is not None else best[0]
    loops = {}
    if problem.loop is not None:
        loops["tuned"] = loop_figures(problem, tuned.gammas)
        if reference is not None:
            loops["reference"] = loop_figures(problem, reference.gammas)
        s = loops["tuned"]
        target = problem.loop.crossover_hz
        if s.crossover_hz is None:
            warnings.append(f"the tuned loop has no 0 dB crossover (K_p = {s.kp:.6g} solved for "
                            f"{target:g} Hz): tuned.yaml would not control this plant")
        elif abs(s.crossover_hz - target) > 1e-3 * target:
            warnings.append(f"the tuned loop's highest 0 dB crossover is at "
                            f"{s.crossover_hz:.6g} Hz, not at the {target:g} Hz K_p was solved "
                            "for: its |L| rises above 0 dB again above the target crossover")
    elif problem.controller_path is None:
        warnings.append("no loop in the tuning spec: tuned.yaml is the CLOC filter alone (kp 1, "
                        "no plant, no crossover) and is no controller for a plant; name the loop"
                        " (loop: plant, crossover_hz, blocks) to get a complete controller")
    else:
        warnings.append(problem.loop_note or f"{problem.controller_path.name} names no plant "
                        "with a crossover_hz: no loop figures, and the second criterion judges "
                        "the filter alone")
    return TuneResult(problem, model, step, sw, ref, best, grid_points[0], best_refined,
                      reference, slices, chosen, family, choice, loops, tuple(warnings))


def _num(v):
    """A finite float, or None (for CSV cells)."""
    v = float(v)
    return v if math.isfinite(v) else None


# ----------------------------------------------------------------------------- measures


#: Named slope measures reported beside every objective (same definitions for every row).
MEASURE_COLUMNS = (
    "local_gain_slope_db_per_dec", "local_phase_slope_deg_per_dec",
    "window_gain_slope_db_per_dec", "window_phase_slope_deg_per_dec",
    "band_gain_slope_db_per_dec", "band_phase_slope_deg_per_dec",
    "filter_third_harmonic_db", "validity_margin", "peak_command_ratio",
)
#: Loop figures reported with a loop: ``kp``, phase margin and ``|L3/L1|`` at the crossover by
#: the fast model (exact there); gain margins and their frequencies by the one definition of
#: :func:`cloc_cli.analysis.loop.loop_summary` (the one ``cloc bode`` reports; the fast model's
#: coarse margin grid only prunes the search); the violation of the loop constraints.
LOOP_COLUMNS = ("kp", "phase_margin_deg", "third_harmonic_db", "gain_margin_db",
                "gain_margin_freq_hz", "lower_gain_margin_db", "lower_gain_margin_freq_hz",
                "constraint_violation")


def measure_objectives(problem: ClocProblem) -> dict[str, Objective]:
    """The three named measures: ``local`` slopes at the centre, least squares over the window
    (the objective's width, default 1/3 decade, around the centre) and over the band (the
    objective band), with the problem's number of frequencies."""
    obj = problem.slope_objective()
    band = problem.objective_band_hz
    return {
        "local": Objective("point", "local", obj.centre_hz, band),
        "window": Objective("window", "least_squares", obj.centre_hz, band, obj.width_decades,
                            problem.points),
        "band": Objective("band", "least_squares", obj.centre_hz, band, points=problem.points),
    }


def point_measures(problem: ClocProblem, gammas, margins: bool = True
                   ) -> dict[str, np.ndarray]:
    """Named slope measures (:data:`MEASURE_COLUMNS`) and, with a loop, the fast-model loop
    figures (:data:`LOOP_COLUMNS`) of a batch of ``A_rho`` (S, N): each array (S,).

    ``filter_third_harmonic_db`` is ``20 log10 |G_3 / G_1|`` of the filter at the centre;
    ``third_harmonic_db`` is ``|L_3 / L_1|`` of the loop at its crossover;
    ``peak_command_ratio`` is the filter's output jump at a reset over its first-harmonic
    amplitude at the centre (:func:`cloc_cli.tuning.model.reset_jump_ratio`).
    """
    gammas = np.atleast_2d(np.asarray(gammas, float))
    system = problem.system(np.zeros(problem.n))
    g_t, p_t = problem.target_slopes
    scales = (abs(g_t) if g_t != 0 else 20.0, abs(p_t))
    out: dict[str, np.ndarray] = {}
    for label, obj in measure_objectives(problem).items():
        resp = reset_response(system, TWO_PI * obj.frequencies_hz())
        G, _ = harmonics_batch(resp, gammas)
        _, sg, sp = measures_from_response(G, obj.mode(), obj.coefficients(), obj.log10_step,
                                           (g_t, p_t), scales)
        out[f"{label}_gain_slope_db_per_dec"] = sg
        out[f"{label}_phase_slope_deg_per_dec"] = sp
    centre = reset_response(system, np.array([TWO_PI * problem.centre_hz]))
    G1, G3 = harmonics_batch(centre, gammas)
    out["filter_third_harmonic_db"] = 20 * np.log10(np.abs(G3[:, 0]) / np.abs(G1[:, 0]))
    out["validity_margin"] = validity_margin(gammas)
    out["peak_command_ratio"] = reset_jump_ratio(centre, gammas)[:, 0]
    if problem.loop is not None:
        out.update(loop_measures(problem, gammas, margins))
    return out


def loop_measures(problem: ClocProblem, gammas, margins: bool = True) -> dict[str, np.ndarray]:
    """:data:`LOOP_COLUMNS` of a batch (S, N): the fast model at the crossover, and with
    ``margins`` the gain margins of :func:`loop_figures` (one core-path summary per point; NaN
    without) with the gain-margin constraints added to the violation."""
    lf = evaluate_loop(loop_model(problem, margins=True), gammas)
    S = gammas.shape[0]
    cols = {k: np.full(S, np.nan) for k in ("gain_margin_db", "gain_margin_freq_hz",
                                             "lower_gain_margin_db", "lower_gain_margin_freq_hz")}
    c = problem.constraints
    # the fast model's PM and |L3/L1| shortfalls (as evaluate_loop sums them); gain margins
    # only by the one definition below
    violation = np.zeros(S)
    if c.phase_margin_deg is not None:
        violation += np.maximum(0.0, c.phase_margin_deg - lf.phase_margin_deg)
    if c.third_harmonic_max_db is not None:
        violation += np.maximum(0.0, lf.third_harmonic_max_db - c.third_harmonic_max_db)
    violation = np.where(np.isnan(violation), np.inf, violation)
    if margins:
        for i, g in enumerate(gammas):
            s = loop_figures(problem, g)
            for k in cols:
                v = getattr(s, k)
                cols[k][i] = np.nan if v is None else v
            if c.gain_margin_db is not None and s.gain_margin_db is not None:
                violation[i] += max(0.0, c.gain_margin_db - s.gain_margin_db)
            if c.lower_gain_margin_db is not None and s.lower_gain_margin_db is not None:
                violation[i] += max(0.0, c.lower_gain_margin_db + s.lower_gain_margin_db)
    # K_p per the plant's output unit, as cloc bode and LoopSummary report it
    out = dict(kp=lf.kp * problem.loop.plant.output_scale, phase_margin_deg=lf.phase_margin_deg,
               third_harmonic_db=lf.third_harmonic_db)
    if margins:  # not computed: not written (no second definition stands in)
        out.update(cols)
    out["constraint_violation"] = violation
    return out


def loop_figures(problem: ClocProblem, a_rho) -> LoopSummary:
    """Core-path loop summary (:func:`cloc_cli.analysis.loop.loop_summary`) of the whole
    controller with ``a_rho`` (``K_p`` solved for the crossover)."""
    ctrl = problem.loop.controller(problem.cloc_block(a_rho))
    shape = ctrl.shape()
    kp = ctrl.gain(shape=shape)
    return loop_summary(problem.name, shape.scaled(kp), problem.loop.plant, kp)


# ----------------------------------------------------------------------------- family


@dataclass(frozen=True)
class FamilyTable:
    """The sampled solution family with every sample's measures.

    ``columns`` maps a name to an array (K,): ``branch``, ``arclength``, ``gamma_i``, the
    named measures, loop figures, ``criterion`` (the second criterion, smaller is better),
    ``feasible`` (1 where the loop constraints hold) and ``chosen`` (1 at the chosen sample)."""

    columns: dict

    @property
    def size(self) -> int:
        return int(next(iter(self.columns.values())).size) if self.columns else 0


def _criterion_values(problem: ClocProblem, table: dict) -> np.ndarray:
    c = problem.criterion
    if c == "third_harmonic":
        return table["third_harmonic_db"] if problem.loop is not None \
            else table["filter_third_harmonic_db"]
    if c == "validity_margin":
        return -table["validity_margin"]
    return table["peak_command_ratio"]


def choose_in_family(problem: ClocProblem, model: SlopeModel, seeds, fallback: TunePoint,
                     warnings: list[str]):
    """Trace the solution family of an exact objective through ``seeds`` and choose in it by
    the problem's second criterion (among points meeting the loop constraints).

    Returns ``(chosen TunePoint or None, FamilyTable or None, description)``; ``warnings`` is
    extended when no exact solution exists or the constraints cannot be met on the family.
    """
    obj = problem.slope_objective()
    free = dataclasses.replace(model, loop=None)
    g_t, p_t = free.targets

    def F(a):
        res = evaluate(free, a)
        e = np.column_stack([(res.gain_slope - g_t) / free.scale_gain,
                             (res.phase_slope - p_t) / free.scale_phase])
        return np.where(res.valid[:, None], e, np.nan)

    def valid(a):
        return bool(np.all(np.abs(a) * free.rho_diag < 1 - RHO_MARGIN))

    if not obj.exact:
        return None, None, (f"{obj.how} has no family of exact solutions: the tuned point is "
                            "the objective's minimum")
    fam = trace_family(F, np.atleast_2d(seeds)[:12], valid)
    if fam.size == 0:
        b = fallback
        warnings.append(f"no A_rho in [-1, 1]^{problem.n} gives both target slopes "
                        f"({g_t:.4g} dB/dec, {p_t:.4g} deg/dec) by {obj.describe()}; the closest"
                        f" gives {b.gain_slope:.4g} dB/dec ({b.gain_slope - g_t:+.3g}) and "
                        f"{b.phase_slope:.4g} deg/dec ({b.phase_slope - p_t:+.3g})")
        return None, None, "no exact solution: the tuned point is the objective's minimum"
    table = {"branch": fam.branch.astype(float), "arclength": fam.arclength}
    for i in range(problem.n):
        table[f"gamma_{i + 1}"] = fam.gammas[:, i]
    # gain margins of the family by the core path only where a constraint needs them
    table.update(point_measures(problem, fam.gammas, problem.constraints.margins_needed))
    values = _criterion_values(problem, table)
    feasible = np.ones(fam.size, bool)
    if problem.constraints.any:
        feasible = table["constraint_violation"] <= 0
    crit_name = {"third_harmonic": "smallest |L3/L1| at crossover" if problem.loop is not None
                 else f"smallest filter |G3/G1| at {problem.centre_hz:.6g} Hz",
                 "validity_margin": "largest DF validity margin 1 - max|gamma_i|",
                 "peak_command": "smallest output jump at a reset (relative to |G_1|)"
                 }[problem.criterion]
    table["criterion"] = values
    table["feasible"] = feasible.astype(float)
    if not feasible.any():
        c = problem.constraints
        parts = []
        if c.phase_margin_deg is not None:
            parts.append(f"PM at most {np.nanmax(table['phase_margin_deg']):.4g} deg "
                         f"(asked >= {c.phase_margin_deg:g})")
        if c.third_harmonic_max_db is not None:
            parts.append(f"|L3/L1| at crossover at least "
                         f"{np.nanmin(table['third_harmonic_db']):.4g} dB (asked <= "
                         f"{c.third_harmonic_max_db:g})")
        if c.gain_margin_db is not None:
            parts.append(f"GM at most {np.nanmax(table['gain_margin_db']):.4g} dB")
        if c.lower_gain_margin_db is not None:
            parts.append(f"gain-reduction margin at most "
                         f"{np.nanmax(-table['lower_gain_margin_db']):.4g} dB")
        v = float(np.min(table["constraint_violation"]))
        warnings.append(f"no point of the slope family meets {c.describe()}: on the family "
                        + "; ".join(parts) + f" (least total shortfall {v:.4g}); the tuned "
                        "point is the best objective among the points that meet them, or the "
                        "least violating one")
        table["chosen"] = np.zeros(fam.size)
        return None, FamilyTable(table), "constraints not met on the family: " + crit_name
    k = int(np.flatnonzero(feasible)[np.argmin(values[feasible])])

    def crit_one(a):
        t = point_measures(problem, a[None], problem.constraints.margins_needed)
        v = _criterion_values(problem, t)[0]
        ok = not problem.constraints.any or t["constraint_violation"][0] <= 0
        return float(v) if ok else math.inf

    a = refine_on_family(F, fam, values, k, crit_one)
    res = evaluate(model, a[None])
    chosen = TunePoint(a, float(res.objective[0]), float(res.gain_slope[0]),
                       float(res.phase_slope[0]), "family")
    table["chosen"] = (np.arange(fam.size) == k).astype(float)
    return chosen, FamilyTable(table), f"{crit_name} on the family of {fam.size} samples"


@dataclass(frozen=True)
class DfComparison:
    """DF of candidate filters and the ideal complex-order target on a frequency grid.

    ``responses`` maps a label to the DF (K,) complex; ``target`` is ``(j w)^(alpha + j beta)``
    scaled in gain and rotated in phase to equal the first response at the objective centre
    (the crossover, else the band centre)."""

    freq_hz: np.ndarray
    responses: dict[str, np.ndarray]
    target: np.ndarray
    band_hz: tuple[float, float]
    target_label: str


def df_comparison(result: TuneResult, points: int = 400) -> DfComparison:
    """DF curves of the tuned filter, the best grid point, the reference (if any) and the linear
    CRONE filter over one decade beyond each band edge (core DF of the compiled block)."""
    p = result.problem
    f_l, f_h = p.band_hz
    freq = np.logspace(math.log10(f_l) - 1, math.log10(f_h) + 1, points)
    omega = TWO_PI * freq
    curves = {"tuned": result.tuned_a_rho, "best grid": result.best_grid.gammas}
    if result.reference is not None:
        curves["reference (spec a_rho)"] = result.reference.gammas
    curves["linear (A_rho = I)"] = np.ones(p.n)
    responses = {k: describing_function(p.system(g), omega).harmonic(1)
                 for k, g in curves.items()}
    centre = TWO_PI * p.centre_hz
    t = complex_order_response(omega, p.alpha, p.beta)
    t_c = complex_order_response(np.array([centre]), p.alpha, p.beta)[0]
    g_c = describing_function(p.system(result.tuned_a_rho), [centre]).harmonic(1)[0]
    target = t * (g_c / t_c)
    label = f"(j w)^({p.alpha:g} + {p.beta:g}j), aligned at {centre / TWO_PI:.4g} Hz"
    return DfComparison(freq, responses, target, (f_l, f_h), label)
