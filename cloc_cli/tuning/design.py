"""Realisability-constrained CLOC design (issue 20 item 2): a CLOC-PI whose sampled loop runs at
the actuator limit on every Table II run of an experiment, across a plant family.

Decision variables
    ``A_rho`` (always; a grid of step ``a_rho_step`` in ``[-1, 1]^N``) and the structure: the CRONE
    band centre ``sqrt(f_l f_h)`` and width ``log10(f_h / f_l)`` (poles and zeros by the CRONE
    formula of the target's ``alpha``), the non-reset poles ``w~_p = factor x f_h`` and the corner
    of the loop's ``lowpass1``. Structures are a seeded scrambled Sobol sample of the given ranges
    (log scale), structure 0 being the spec's own filter.
Constraints
    DF (fast model, every ``A_rho`` of every structure): phase margin at the crossover, DF
    validity margin ``1 - max |gamma_i|``; on the DF front's candidates: gain margins by the
    bode definition (:func:`cloc_cli.analysis.loop.loop_summary`), optionally a stable base
    linear loop; closed loop (**realisability**): every Table II run (references 1, 2, 3,
    steady) of the experiment on the nominal truth and on ``plants - 1`` perturbed plants
    (:func:`cloc_cli.simulation.campaign.draw_samples` / ``sample_plant``, the campaign's own
    perturbation code) converges, keeps the demanded command inside the range (``|u| <= u_max``)
    and clips at most ``clip_fraction`` of its samples.
Convergence (scale-free, stated here until the simulation's own verdict is scale-free)
    the runs drop the experiment's raw state-norm bound (:func:`scale_free_experiment`); a run
    converges when the simulation did not stop on the error or command bound, every sample is
    finite, and over its last fifth the error's RMS is at most :data:`CONVERGED_ERROR_FRACTION`
    of the reference's peak-to-peak span (or :data:`CONVERGED_ERROR_COUNTS` encoder counts when
    the reference is constant) and the command's RMS there is at most the range's half-width.
Objectives
    ``phase_slope``: the controller's DF phase slope at the crossover (the figure ``cloc bode``
    reports, :func:`cloc_cli.analysis.loop.local_slopes`), larger is better up to the complex
    order's own ``beta ln 10`` (125 deg/dec for CLOC-1, 150 for CLOC-2), then the smaller peak
    command;
    ``low_frequency_gain``: ``|L_1|`` at ``low_frequency_hz``; ``table2_rms``: mean Table II RMS
    (nm) over the family.
Search
    fast DF model first (every structure x every ``A_rho``), its non-dominated set in
    (phase slope up, reset command jump down) per structure, the global front of those, and
    closed-loop runs only for up to ``candidates`` of them that pass the DF constraints (nominal
    plant first: a candidate failing there is not run on the family). Runs go through
    :func:`cloc_cli.parallel.map_chunks` (one chunk per candidate), checkpointed per candidate.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..model.crone import crone_poles_zeros
from ..model.df import RHO_MARGIN
from .model import harmonics_batch, reset_jump_ratio, reset_response, validity_margin
from .problem import TWO_PI, ClocProblem

#: Run converged: last-fifth error RMS at most this fraction of the reference's span.
CONVERGED_ERROR_FRACTION = 0.05
#: ... or, for a constant reference, at most this many encoder counts (1 um without encoder).
CONVERGED_ERROR_COUNTS = 50
#: Central-difference step of the local phase slope (decades), as analysis.loop.local_slopes.
SLOPE_STEP_DECADES = 1e-3
#: Half-width (decades) of the wider phase slope the local one must agree with: a local slope
#: that differs from it by more than :data:`SLOPE_AGREEMENT` (relative, at least 10 deg/dec) sits
#: on a phase jump of the DF (a near-zero |G_1|), not on a complex-order slope, and is refused.
WIDE_STEP_DECADES = 0.05
SLOPE_AGREEMENT = 0.25
#: Slope levels (fractions of the target) at which each structure's least-jump point is kept.
LEVELS = (0.0, 0.25, 0.5, 0.75, 1.0, 1.25)
#: Version of the closed-loop checkpoint arrays.
CHECKPOINT_VERSION = 1


@dataclass(frozen=True)
class Structure:
    """A filter structure (Hz): CRONE band centre and width, non-reset factor, low-pass."""

    index: int
    centre_hz: float
    decades: float
    nonreset_factor: float
    lowpass_hz: float | None

    @property
    def band_hz(self) -> tuple[float, float]:
        h = 10.0 ** (self.decades / 2)
        return self.centre_hz / h, self.centre_hz * h


@dataclass(eq=False)
class Candidate:
    """One design candidate: structure, ``A_rho``, DF figures, closed-loop verdict."""

    structure: Structure
    a_rho: np.ndarray
    phase_slope: float            # controller DF phase slope at crossover (deg/dec)
    phase_margin: float           # DF PM (deg)
    low_frequency_gain_db: float  # |L1| at low_frequency_hz (dB)
    validity: float
    jump_ratio: float             # filter output jump / |G1| at crossover
    jump: float                   # predicted command per unit error (per output unit)
    kp: float                     # per output unit
    gain_margin_db: float | None = None
    gain_margin_freq_hz: float | None = None
    lower_gain_margin_db: float | None = None
    base_linear_stable: bool | None = None
    df_ok: bool = True
    df_reason: str = ""
    simulated: bool = False
    plants_run: int = 0
    simulations: int = 0
    realisable: bool | None = None
    peak_command: float | None = None       # max |u demand| over the runs (plant input unit)
    clip_fraction: float | None = None
    table2_rms_nm: float | None = None      # mean of the RMS columns over the runs
    reason: str = ""
    on_front: bool = False

    @property
    def label(self) -> str:
        return f"s{self.structure.index}:" + ",".join(f"{g:+.2f}" for g in self.a_rho)


@dataclass(frozen=True)
class DesignResult:
    """Result of :func:`design_cloc`."""

    problem: ClocProblem
    chosen_problem: ClocProblem | None
    candidates: list
    chosen: Candidate | None
    simulations: int
    df_evaluations: int
    plants: int
    experiment: str
    limit: float
    target_slope: float | None
    objective: str
    warnings: tuple[str, ...] = ()
    closest: list = field(default_factory=list)

    def describe(self) -> str:
        c = self.chosen
        head = (f"{len(self.candidates)} DF candidates from {self.df_evaluations:,} DF "
                f"evaluations; {self.simulations} closed-loop simulations on {self.plants} "
                f"plants of {self.experiment}")
        if c is None:
            return head + "; no candidate is realisable"
        return (head + f"; chosen {c.label}: phase slope {c.phase_slope:.4g} deg/dec, PM "
                f"{c.phase_margin:.4g} deg, peak |u| {c.peak_command:.4g} (limit "
                f"{self.limit:g}), realisable {c.realisable}")


# ----------------------------------------------------------------------------- structures


def _sobol(n: int, d: int, seed: int) -> np.ndarray:
    if d == 0:
        return np.zeros((n, 0))
    import scipy.stats

    m = max(0, math.ceil(math.log2(max(n, 1))))
    return scipy.stats.qmc.Sobol(d, scramble=True, seed=seed).random_base2(m)[:n]


def structures(problem: ClocProblem) -> list[Structure]:
    """Structure 0 (the spec's filter) and ``design.structures - 1`` Sobol points (log scale)."""
    d = problem.design
    f_l, f_h = problem.band_hz
    base = dict(centre_hz=math.sqrt(f_l * f_h), decades=math.log10(f_h / f_l),
                nonreset_factor=float(np.max(problem.nonreset_hz)) / f_h,
                lowpass_hz=_lowpass(problem))
    ranges = {k: getattr(d.variables, k) for k in ("centre_hz", "decades", "nonreset_factor",
                                                     "lowpass_hz") if getattr(d.variables, k)}
    out = [Structure(0, **base)]
    u = _sobol(max(d.structures - 1, 0), len(ranges), d.seed)
    for i, row in enumerate(u):
        vals = dict(base)
        for (k, (lo, hi)), x in zip(ranges.items(), row, strict=True):
            vals[k] = float(lo * (hi / lo) ** x)
        out.append(Structure(i + 1, **vals))
    return out


def _lowpass(problem: ClocProblem) -> float | None:
    for b in problem.loop.blocks:
        if b is not None and getattr(b, "type", None) == "lowpass1":
            return float(b.f_hz)
    return None


def structure_problem(problem: ClocProblem, s: Structure) -> ClocProblem:
    """The problem with structure ``s``: CRONE poles/zeros over its band, its non-reset poles
    and low-pass corner."""
    f_l, f_h = s.band_hz
    poles, zeros = crone_poles_zeros(problem.alpha, f_l, f_h, problem.n)
    lp = problem.loop
    blocks = [b.model_copy(update={"f_hz": s.lowpass_hz})
              if b is not None and getattr(b, "type", None) == "lowpass1" and s.lowpass_hz
              else b for b in lp.blocks]
    return dataclasses.replace(
        problem, band_hz=(f_l, f_h), poles_hz=np.asarray(poles, float),
        zeros_hz=np.asarray(zeros, float), nonreset_hz=np.full(problem.n, s.nonreset_factor * f_h),
        loop=dataclasses.replace(lp, blocks=blocks), crone={"alpha": problem.alpha,
                                                            "n": problem.n})


# ----------------------------------------------------------------------------- DF stage


def a_rho_grid(n: int, step: float) -> np.ndarray:
    v = np.arange(-1.0, 1.0 + 1e-12, step)
    v = v[np.abs(v) < 1 - RHO_MARGIN]
    return np.stack(np.meshgrid(*([v] * n), indexing="ij"), -1).reshape(-1, n)


def df_figures(p: ClocProblem, gammas: np.ndarray, low_hz: float) -> dict[str, np.ndarray]:
    """Fast-model figures of a batch (S, N) on structure problem ``p``: phase slope of the
    whole controller's DF at the crossover, PM, ``|L_1|`` at ``low_hz``, ``K_p`` (SI), the
    filter's reset jump ratio and the predicted command jump ``K_p r_j |G_1^filter|``."""
    lp = p.loop
    shape = lp.controller(p.cloc_block(np.zeros(p.n))).shape()
    w_c = TWO_PI * lp.crossover_hz
    h, hw = 10.0 ** SLOPE_STEP_DECADES, 10.0 ** WIDE_STEP_DECADES
    omega = np.array([w_c / h, w_c, w_c * h, TWO_PI * low_hz, w_c / hw, w_c * hw])
    G1 = harmonics_batch(reset_response(shape, omega), gammas)[0]
    P = lp.plant.frequency_response(omega[[1, 3]])
    slope = np.degrees(np.angle(G1[:, 2] / G1[:, 0])) / (2 * SLOPE_STEP_DECADES)
    wide = np.degrees(np.angle(G1[:, 5] / G1[:, 4])) / (2 * WIDE_STEP_DECADES)
    smooth = np.abs(slope - wide) <= np.maximum(SLOPE_AGREEMENT * np.abs(wide), 10.0)
    L_c = G1[:, 1] * P[0]
    kp = 1.0 / np.abs(L_c)
    pm = np.mod(np.degrees(np.angle(L_c)) + 180.0, 360.0)
    pm = np.where(pm > 180.0, pm - 360.0, pm)
    lf = 20 * np.log10(kp * np.abs(G1[:, 3] * P[1]))
    fresp = reset_response(p.system(np.zeros(p.n)), np.array([w_c]))
    Gf = np.abs(harmonics_batch(fresp, gammas)[0][:, 0])
    ratio = reset_jump_ratio(fresp, gammas)[:, 0]
    return dict(phase_slope=slope, phase_margin=pm, low_frequency_gain_db=lf, kp=kp,
                jump_ratio=ratio, jump=kp * ratio * Gf, validity=validity_margin(gammas),
                smooth=smooth)


def _non_dominated(slope: np.ndarray, jump: np.ndarray) -> np.ndarray:
    """Indices of the points no other point beats in both (slope up, jump down), by slope."""
    order = np.lexsort((jump, -slope))
    keep, best = [], math.inf
    for k in order:
        if jump[k] < best:
            keep.append(k)
            best = jump[k]
    return np.array(keep, dtype=int)


def slope_levels(problem: ClocProblem) -> np.ndarray:
    """Phase-slope levels (deg/dec) of the candidate selection: :data:`LEVELS` of the target
    (the design's ``phase_slope_deg_per_dec``, else the complex-order target ``beta ln 10``)."""
    t = problem.design.constraints.phase_slope_deg_per_dec
    t = problem.target_slopes[1] if t is None else t
    return np.array(LEVELS) * t


def df_stage(problem: ClocProblem, structs: list[Structure]) -> tuple[list[Candidate], int]:
    """DF figures of every ``A_rho`` of every structure; per structure and per slope level
    (:func:`slope_levels`) the DF-feasible point reaching the level with the smallest predicted
    command jump. Returns the candidates and the number of DF evaluations."""
    d = problem.design
    c = d.constraints
    grid = a_rho_grid(problem.n, d.a_rho_step)
    levels = slope_levels(problem)
    out, evaluations = [], 0
    for s in structs:
        p = structure_problem(problem, s)
        fig = df_figures(p, grid, d.low_frequency_hz)
        evaluations += grid.shape[0] * 6
        ok = (fig["phase_margin"] >= c.phase_margin_deg) & (fig["validity"] >= c.validity_margin)
        ok &= np.isfinite(fig["phase_slope"]) & np.isfinite(fig["jump"]) & fig["smooth"]
        idx = np.flatnonzero(ok)
        if idx.size == 0:
            continue
        # per slope level: the DF-feasible point reaching it with the smallest command jump
        nd = []
        for level in levels:
            at = idx[fig["phase_slope"][idx] >= level]
            if at.size:
                nd.append(int(at[np.argmin(fig["jump"][at])]))
        nd = sorted(set(nd))
        scale = p.loop.plant.output_scale
        for k in nd:
            out.append(Candidate(s, grid[k].copy(), float(fig["phase_slope"][k]),
                                 float(fig["phase_margin"][k]),
                                 float(fig["low_frequency_gain_db"][k]),
                                 float(fig["validity"][k]), float(fig["jump_ratio"][k]),
                                 float(fig["jump"][k] * scale), float(fig["kp"][k] * scale)))
    return out, evaluations


def exact_checks(problem: ClocProblem, cand: Candidate) -> None:
    """Gain margins (bode definition) and the base linear loop of a candidate, in place; sets
    ``df_ok`` / ``df_reason`` against the gain-margin and base-linear constraints."""
    from ..analysis.loop import loop_summary
    from ..model.closedloop import close_loop

    c = problem.design.constraints
    p = structure_problem(problem, cand.structure)
    ctrl = p.loop.controller(p.cloc_block(cand.a_rho))
    shape = ctrl.shape()
    kp = ctrl.gain(shape=shape)
    s = loop_summary(p.name, shape.scaled(kp), p.loop.plant, kp)
    cand.gain_margin_db, cand.gain_margin_freq_hz = s.gain_margin_db, s.gain_margin_freq_hz
    cand.lower_gain_margin_db = s.lower_gain_margin_db
    base = p.loop.controller(p.cloc_block(np.ones(p.n))).shape().scaled(kp)
    cand.base_linear_stable = bool(close_loop(p.loop.plant, base).base_linear_stable)
    reasons = []
    if c.gain_margin_db is not None and s.gain_margin_db is not None and \
            s.gain_margin_db < c.gain_margin_db:
        reasons.append(f"GM {s.gain_margin_db:.3g} dB < {c.gain_margin_db:g}")
    if c.lower_gain_margin_db is not None and s.lower_gain_margin_db is not None and \
            -s.lower_gain_margin_db < c.lower_gain_margin_db:
        reasons.append(f"gain-reduction margin {-s.lower_gain_margin_db:.3g} dB < "
                       f"{c.lower_gain_margin_db:g}")
    if c.base_linear_stable and not cand.base_linear_stable:
        reasons.append("base linear loop unstable")
    cand.df_ok = not reasons
    cand.df_reason = "; ".join(reasons)


# ----------------------------------------------------------------------------- closed loop


def converged(sim, quantum: float, half_range: float) -> tuple[bool, str]:
    """The scale-free convergence verdict of one run (module docstring)."""
    u = sim.u_demand if sim.u_demand is not None else sim.u
    if sim.diverged:
        k = min(sim.diverged_index, sim.e.size - 1)
        return False, (f"diverged at {sim.diverged_at * 1e3:.4g} ms (|e| {abs(sim.e[k]):.3g} m, "
                       f"|u| {abs(u[k]):.3g} there)")
    if not (np.all(np.isfinite(sim.e)) and np.all(np.isfinite(u))):
        return False, "non-finite samples"
    k = max(1, sim.e.size // 5)
    e_rms = float(np.sqrt(np.mean(sim.e[-k:] ** 2)))
    span = float(np.ptp(sim.r))
    bound = CONVERGED_ERROR_FRACTION * span if span > 0 else \
        CONVERGED_ERROR_COUNTS * (quantum if quantum > 0 else 2e-8)
    if e_rms > bound:
        return False, f"error RMS {e_rms:.3g} m over the last fifth > {bound:.3g} m"
    u_rms = float(np.sqrt(np.mean(u[-k:] ** 2)))
    if u_rms > half_range:
        return False, f"command RMS {u_rms:.3g} over the last fifth > {half_range:g}"
    return True, ""


def scale_free_experiment(experiment):
    """``experiment`` without the raw state-norm divergence bound (``max_state``, which
    compares state components whose scale depends on units and realisation: a stable nm/A
    loop trips it, issue 19 item 2). The error and command bounds stay; convergence is then
    judged by :func:`converged`, scale-free, until the simulation's own verdict is."""
    opts = dataclasses.replace(experiment.options, max_state=math.inf)
    return dataclasses.replace(experiment, options=opts)


def closed_loop_task(systems, experiment, samples, refs, ff, clip_max, chunk: int
                     ) -> tuple[int, dict]:
    """Run candidate ``chunk`` on the plant family (module-level for the pool): nominal first,
    stop at the first plant with a failing run. Arrays: ``peak`` (plants, 4), ``clip``,
    ``rms`` (nm, NaN where not run or diverged), ``ok`` (1 realisable run, 0 failed, -1 not
    run), ``reason`` code index into the returned text."""
    from dataclasses import replace

    from ..simulation._blas import single_blas_thread
    from ..simulation.campaign import sample_plant
    from ..simulation.table2 import TABLE2_REFERENCES, table2

    system, model = systems[chunk]
    sat = experiment.options.saturation
    half = min(abs(sat[0]), abs(sat[1])) if sat is not None else math.inf
    n = len(samples)
    shape = (n, len(TABLE2_REFERENCES))
    peak, clip, rms = (np.full(shape, np.nan) for _ in range(3))
    ok = np.full(shape, -1, dtype=np.int8)
    reason = ""
    with single_blas_thread():
        for i, sample in enumerate(samples):
            truth = sample_plant(experiment.truth, sample)
            exp_s = experiment if sample.delay_samples == experiment.delay else \
                replace(experiment, delay=sample.delay_samples)
            res = table2([("c", "c", system, model)], exp_s, sample.noise_seed, truth=truth,
                         model=model, references=refs, feedforward=ff)
            failed = False
            for j, key in enumerate(TABLE2_REFERENCES):
                run = res.runs[key][0]
                m, sim = run.metrics, run.result
                u = sim.u_demand if sim.u_demand is not None else sim.u
                peak[i, j] = float(np.max(np.abs(u))) if u.size else np.nan
                clip[i, j] = float(np.mean(sim.clipped)) if u.size else np.nan
                rms[i, j] = np.nan if m.rms_error_nm is None else m.rms_error_nm
                good, why = converged(sim, experiment.options.quantum, half)
                if good and peak[i, j] > half * (1 + 1e-12) and clip_max == 0:
                    good, why = False, f"peak |u| {peak[i, j]:.4g} > {half:g}"
                if good and clip[i, j] > clip_max:
                    good, why = False, f"clipped {100 * clip[i, j]:.3g} % of samples"
                ok[i, j] = int(good)
                if not good and not reason:
                    reason = f"plant {i} ({'nominal' if i == 0 else 'perturbed'}), " \
                             f"reference {key}: {why}"
                    failed = True
            if failed:
                break
    return chunk, {"peak": peak, "clip": clip, "rms": rms, "ok": ok,
                   "reason": np.frombuffer(reason.encode(), dtype=np.uint8).copy()}


def _systems(problem: ClocProblem, cands: list[Candidate], model) -> list:
    out = []
    for c in cands:
        p = structure_problem(problem, c.structure)
        ctrl = p.loop.controller(p.cloc_block(c.a_rho))
        shape = ctrl.shape()
        design_plant = model if model is not None else p.loop.plant
        out.append((shape.scaled(ctrl.gain(design_plant, shape)), design_plant))
    return out


def _key(problem: ClocProblem, cands: list[Candidate], plants: int, exp_name: str) -> str:
    h = hashlib.sha256()
    d = problem.design
    h.update(json.dumps(dict(v=CHECKPOINT_VERSION, exp=exp_name, plants=plants,
                             design=d.model_dump(mode="json"))).encode())
    for c in cands:
        s = c.structure
        h.update(np.array([s.centre_hz, s.decades, s.nonreset_factor, s.lowpass_hz or 0.0,
                           *c.a_rho]).tobytes())
    return h.hexdigest()


def closed_loop_stage(problem: ClocProblem, cands: list[Candidate], experiment, workers: int,
                      checkpoints=None, progress=None) -> int:
    """Run every candidate on the family (in place); returns the simulations spent."""
    from ..parallel import map_chunks
    from ..simulation.campaign import draw_samples
    from ..simulation.table2 import TABLE2_REFERENCES, table2_references

    d = problem.design
    if not cands:
        return 0
    spec = d.perturbations
    if spec is None:
        from ..simulation.campaign import PerturbationsSpec

        spec = PerturbationsSpec()
    samples = draw_samples(spec, d.plants, d.seed, experiment)
    experiment = scale_free_experiment(experiment)
    refs = table2_references(experiment)
    systems = _systems(problem, cands, experiment.model)
    context = (systems, experiment, samples, refs, {}, d.constraints.clip_fraction)
    done: dict[int, dict] = {}
    if checkpoints is not None:
        stored = checkpoints.open(_key(problem, cands, d.plants, experiment.name), len(cands),
                                  lambda c: (c, c + 1))
        done.update({c: a for c, a in stored.items() if "ok" in a and a["ok"].shape ==
                     (d.plants, len(TABLE2_REFERENCES))})
    todo = [c for c in range(len(cands)) if c not in done]
    if progress:
        progress(len(done), len(cands))
    for chunk, arrays in map_chunks(closed_loop_task, context, todo, workers=workers):
        done[chunk] = arrays
        if checkpoints is not None:
            checkpoints.save(chunk, arrays)
        if progress:
            progress(len(done), len(cands))
    spent = 0
    for k, c in enumerate(cands):
        a = done[k]
        run = a["ok"] >= 0
        c.simulated = True
        c.simulations = int(run.sum())
        c.plants_run = int(run.any(axis=1).sum())
        spent += c.simulations
        c.reason = bytes(a["reason"].astype(np.uint8)).decode()
        c.realisable = bool(np.all(a["ok"] == 1))
        c.peak_command = float(np.nanmax(a["peak"])) if run.any() else None
        c.clip_fraction = float(np.nanmax(a["clip"])) if run.any() else None
        rms_cols = a["rms"][:, [0, 1, 2, 3]]
        c.table2_rms_nm = float(np.nanmean(rms_cols)) if c.realisable else None
    return spent


# ----------------------------------------------------------------------------- the design


def _front(cands: list[Candidate]) -> None:
    """Mark the Pareto front of the simulated candidates in (phase slope up, peak command
    down)."""
    sim = [c for c in cands if c.simulated and c.peak_command is not None]
    if not sim:
        return
    slope = np.array([c.phase_slope for c in sim])
    peak = np.array([c.peak_command for c in sim])
    for k in _non_dominated(slope, peak):
        sim[k].on_front = True


def _score(c: Candidate, objective: str, order_slope: float) -> tuple[float, float]:
    """Larger is better. ``phase_slope``: the DF phase slope up to the complex order's own
    ``beta ln 10`` (a slope beyond the order asked is no better), ties broken by the smaller
    peak command."""
    peak = -(c.peak_command if c.peak_command is not None else math.inf)
    if objective == "phase_slope":
        return min(c.phase_slope, order_slope), peak
    if objective == "low_frequency_gain":
        return c.low_frequency_gain_db, peak
    return -(c.table2_rms_nm if c.table2_rms_nm is not None else math.inf), peak


def design_cloc(problem: ClocProblem, experiment, workers: int = 1, checkpoints=None,
                progress: Callable[[int, int], None] | None = None,
                log: Callable[[str], None] | None = None, experiment_named: bool = True,
                experiment_file: str | None = None) -> DesignResult:
    """The realisability-constrained design of ``problem.design`` on ``experiment``."""
    from ..errors import SpecError

    log = log or (lambda _m: None)
    d = problem.design
    if problem.loop is None:
        raise SpecError("expected a loop (a controller file with plant and crossover_hz, or "
                        "loop:) for a design; found none", file=problem.source, key_path="design")
    if _lowpass(problem) is None and d.variables.lowpass_hz is not None:
        raise SpecError("expected a lowpass1 block in the loop to vary; found none",
                        file=problem.source, key_path="design.variables.lowpass_hz")
    structs = structures(problem)
    cands, evaluations = df_stage(problem, structs)
    warnings: list[str] = []
    if not experiment_named:
        warnings.append(f"the tuning spec names no experiment: the design ran on the default "
                        f"testbed {experiment.name}")
    for c in cands:
        exact_checks(problem, c)
    target = d.constraints.phase_slope_deg_per_dec
    feasible = [c for c in cands if c.df_ok]
    # closed-loop candidates: per slope level, the least predicted jumps over all structures
    levels = slope_levels(problem)
    per = max(1, d.candidates // len(levels))
    front: list[Candidate] = []
    for level in levels[::-1]:
        at = sorted((c for c in feasible if c.phase_slope >= level and c not in front),
                    key=lambda c: c.jump)
        front += at[:per]
    front = front[:d.candidates]
    sat = experiment.options.saturation
    limit = min(abs(sat[0]), abs(sat[1])) if sat is not None else math.inf
    log(f"cloc tune {problem.name}: design on {experiment.name}: {len(structs)} structures x "
        f"{a_rho_grid(problem.n, d.a_rho_step).shape[0]:,} A_rho = {evaluations:,} DF "
        f"evaluations, {len(cands)} DF candidates, {len(front)} to simulate on {d.plants} "
        f"plants x 4 Table II runs")
    spent = closed_loop_stage(problem, front, experiment, workers, checkpoints, progress)
    _front(cands)
    ok = [c for c in front if c.realisable and (target is None or c.phase_slope >= target)]
    real = [c for c in front if c.realisable]
    order_slope = problem.target_slopes[1]
    chosen = max(ok or real, key=lambda c: _score(c, d.objective, order_slope)) \
        if (ok or real) else None
    closest = sorted((c for c in front if target is None or c.phase_slope >= target),
                     key=lambda c: c.peak_command if c.peak_command is not None else math.inf)[:3]
    if target is not None and not ok:
        best = max(real, key=lambda c: c.phase_slope) if real else None
        near = "; ".join(f"{c.label} {c.phase_slope:.4g} deg/dec (predicted reset jump "
                         f"{c.jump:.3g} per output unit of error): {c.reason or 'realisable'}"
                         f" (peak |u| {c.peak_command:.4g})" for c in closest) or \
            "no DF candidate reaches it"
        warnings.append(
            f"no realisable design reaches the phase slope target {target:g} deg/dec at "
            f"{problem.loop.crossover_hz:g} Hz within +-{limit:g}: the best realisable one gives "
            + (f"{best.phase_slope:.4g} deg/dec (peak |u| {best.peak_command:.4g})" if best
               else "none (no candidate is realisable)")
            + f"; the closest designs at the target: {near} (front.csv)")
    if chosen is None:
        warnings.append("no candidate is realisable on the family: tuned.yaml holds the DF "
                        "candidate with the smallest peak command, NOT realisable")
        sim = [c for c in front if c.peak_command is not None]
        chosen = min(sim, key=lambda c: c.peak_command) if sim else None
    for k, v in d.variables.model_dump().items():
        if v is None or chosen is None:
            continue
        val = getattr(chosen.structure, k)
        if math.isclose(val, v[0], rel_tol=1e-3) or math.isclose(val, v[1], rel_tol=1e-3):
            warnings.append(f"the chosen {k} = {val:.4g} sits on a bound of its range "
                            f"[{v[0]:g}, {v[1]:g}]: the optimum may lie outside it")
    chosen_problem = None if chosen is None else structure_problem(problem, chosen.structure)
    name = experiment_file or experiment.name
    return DesignResult(problem, chosen_problem, cands, chosen, spent, evaluations, d.plants,
                        name, limit, target, d.objective, tuple(warnings), closest)
