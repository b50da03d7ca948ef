"""Validation of tuning specs (:mod:`cloc_cli.tuning.schemas`, Hz) into problems
(:class:`~cloc_cli.tuning.problem.ClocProblem`, :class:`~cloc_cli.tuning.problem.CglpProblem`):
bands, targets, the filter (from a controller file or from the target), the loop and its
constraints, the objective and the second criterion. Every problem is a :class:`SpecError`
naming the file and key."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..errors import ParameterError, SpecError
from ..model.blocks import CLOC
from ..model.crone import band_from_centre, crone_poles_zeros
from .objective import (
    DEFAULT_CRITERION,
    DEFAULT_HOW,
    DEFAULT_WINDOW_DECADES,
    Objective,
    check_objective,
)
from .problem import (
    DEFAULT_NONRESET_FACTOR,
    DEFAULT_POINTS,
    DEFAULT_STEP,
    DEFAULT_TOP,
    TWO_PI,
    CglpProblem,
    ClocProblem,
    LoopConstraints,
    PlantInput,
    TuneLoop,
    check_points,
    check_step,
    check_top,
)
from .schemas import CglpTuneSpec, ClocTuneSpec, ConstraintsSpec, ObjectiveSpec


def _check_band(band, file, key_path="band_hz") -> tuple[float, float]:
    if band is None or len(band) != 2:
        found = "none" if band is None else f"{len(band)} entries"
        raise SpecError(f"expected a band [f_l, f_h] with 2 entries; found {found}", file=file,
                        key_path=key_path)
    f_l, f_h = float(band[0]), float(band[1])
    if not (math.isfinite(f_l) and math.isfinite(f_h) and f_l > 0):
        raise SpecError(f"expected positive finite band edges; found [{f_l}, {f_h}]", file=file,
                        key_path=key_path)
    if not f_l < f_h:
        raise SpecError(f"expected f_l < f_h; found [{f_l}, {f_h}]", file=file, key_path=key_path)
    return f_l, f_h


def _check_target(alpha, beta, file):
    if alpha is None:
        raise SpecError("expected the real part alpha of the target order; found it missing",
                        file=file, key_path="alpha")
    if beta is None:
        raise SpecError("expected the imaginary part beta of the target order; found it missing",
                        file=file, key_path="beta")
    if not beta > 0:
        raise SpecError(f"expected beta > 0 (a positive phase slope beta ln10 rad/dec); found "
                        f"beta = {beta} (phase slope {math.degrees(beta * math.log(10)):.6g} "
                        "deg/dec)", file=file, key_path="beta")


def _constraints(c: ConstraintsSpec | None, file: str) -> LoopConstraints:
    if c is None:
        return LoopConstraints()
    rng = None
    if c.third_harmonic_range_hz is not None:
        rng = _check_band(c.third_harmonic_range_hz, file, "constraints.third_harmonic_range_hz")
        if c.third_harmonic_max_db is None:
            raise SpecError("expected third_harmonic_max_db with its range; found only the "
                            "range", file=file, key_path="constraints.third_harmonic_max_db")
    return LoopConstraints(c.phase_margin_deg, c.gain_margin_db, c.lower_gain_margin_db,
                           c.third_harmonic_max_db, rng)


def _plant_input(plant: PlantInput | None, file: str) -> PlantInput:
    if plant is None:  # load_tuning_spec reads the plant of every loop: a caller's slip
        raise ParameterError("plant", f"expected (plant path, plant) for the loop: of {file}; "
                             "found none")
    return plant


def cglp_problem(spec: CglpTuneSpec, name: str, file: str, plant: PlantInput | None = None
                 ) -> CglpProblem:
    """Validate a CgLp design spec into a :class:`CglpProblem`.

    ``plant`` is ``(path, plant)`` of the plant the spec's ``loop:`` names (read by
    :func:`cloc_cli.io.specs.load_tuning_spec`), None without a loop.
    """
    given = [k for k in ("f_ralpha_hz", "gamma", "phase_lead_deg") if getattr(spec, k) is not None]
    tune_loop = None
    if spec.loop is not None:
        plant_path, loop_plant = _plant_input(plant, file)
        tune_loop = TuneLoop(loop_plant, plant_path, float(spec.loop.crossover_hz),
                             [None, *spec.loop.blocks], 0)
    if spec.constraints is not None and tune_loop is None:
        raise SpecError("expected loop: (plant, crossover_hz, blocks) to constrain; found "
                        "constraints without it", file=file, key_path="constraints")
    constraints = _constraints(spec.constraints, file)
    if tune_loop is not None:
        rng = loop_range_issue(tune_loop, constraints, not given)  # loop mode: least |L3/L1|
        if rng is not None:
            raise SpecError(rng[0], file=file, key_path="loop.crossover_hz" if rng[1] ==
                            "crossover" else "constraints" if rng[1] == "constraints"
                            else "loop.plant")
    if not given and tune_loop is not None:  # loop mode: (gamma, f_r) for a phase margin
        if constraints.phase_margin_deg is None:
            raise SpecError("expected constraints.phase_margin_deg (the loop mode designs gamma "
                            "and f_r for it); found it missing", file=file,
                            key_path="constraints.phase_margin_deg")
        if spec.f_r_range_hz is not None:
            f_r_range = _check_band(spec.f_r_range_hz, file, "f_r_range_hz")
        elif spec.f_r_hz is not None:
            f_r_range = (float(spec.f_r_hz), float(spec.f_r_hz))
        else:
            c = tune_loop.crossover_hz
            f_r_range = (c / 20, c)
        return CglpProblem(name=name, description=spec.description, spec=spec, source=file,
                           loop=tune_loop, constraints=constraints, f_r_range_hz=f_r_range)
    if spec.f_r_hz is None:
        raise SpecError("expected f_r_hz; found it missing", file=file, key_path="f_r_hz")
    if spec.f_r_range_hz is not None:
        raise SpecError("expected f_r_range_hz only in the loop mode (loop: and constraints."
                        "phase_margin_deg, none of f_ralpha_hz, gamma, phase_lead_deg); found it "
                        "with " + (", ".join(given) or "no loop"), file=file,
                        key_path="f_r_range_hz")
    if len(given) != 1:
        raise SpecError("expected exactly one of f_ralpha_hz, gamma or phase_lead_deg; found "
                        + (", ".join(given) if given else "none"), file=file)
    if spec.phase_lead_deg is not None:
        if spec.at_hz is None:
            raise SpecError("expected at_hz (the frequency of the required phase lead); found "
                            "it missing", file=file, key_path="at_hz")
        if not 0 < spec.phase_lead_deg < 90 * spec.order:
            raise SpecError(f"expected a phase lead in (0, {90 * spec.order}) deg; found "
                            f"{spec.phase_lead_deg}", file=file, key_path="phase_lead_deg")
    if spec.f_ralpha_hz is not None and spec.f_ralpha_hz > spec.f_r_hz:
        raise SpecError(f"expected f_ralpha_hz <= f_r_hz (the reset corner shifts upward); found "
                        f"{spec.f_ralpha_hz} > {spec.f_r_hz}", file=file, key_path="f_ralpha_hz")
    if spec.f_f_hz is None and spec.crossover_hz is None and tune_loop is None:
        raise SpecError("expected f_f_hz, or crossover_hz to default it from (10 x crossover); "
                        "found neither", file=file, key_path="f_f_hz")
    return CglpProblem(name=name, description=spec.description, spec=spec, source=file,
                       loop=tune_loop, constraints=constraints)


def _placeholder(poles, zeros, nonreset) -> CLOC:
    """The filter with every lag reset (``a_rho = 0``): the structure of any candidate."""
    return CLOC(type="cloc", poles_hz=[float(v) for v in poles],
                zeros_hz=[float(v) for v in zeros],
                nonreset_poles_hz=[float(v) for v in nonreset], a_rho=[0.0] * len(poles))


def _fast_loop_issue(tune_loop: TuneLoop, placeholder: CLOC) -> str | None:
    """Why the fast loop model cannot take this loop (None if it can): it needs the CLOC filter
    first in the chain (fed by the error) and as the only reset element."""
    if tune_loop.index != 0:
        return (f"the CLOC filter is block {tune_loop.index}, not the first one (fed by the "
                "error)")
    shape = tune_loop.controller(placeholder).shape()
    extra = int(np.count_nonzero(shape.reset_mask)) - len(placeholder.a_rho)
    if extra:
        return f"{extra} reset state(s) besides the CLOC filter's"
    return None


def loop_range_issue(tune_loop: TuneLoop, constraints: LoopConstraints, third_harmonic: bool
                     ) -> tuple[str, str] | None:
    """Why the loop's plant (an FRF, known only over its measured range) cannot give the loop
    figures asked for: ``(message, what)`` with ``what`` one of ``"crossover"``,
    ``"third_harmonic"`` (needed for the criterion or loop mode) or ``"constraints"``; None
    if it can."""
    lo, hi = (w / TWO_PI for w in tune_loop.plant.omega_range)
    c = tune_loop.crossover_hz
    known = f"the plant's FRF covers [{lo:.6g}, {hi:.6g}] Hz"
    if not lo * (1 - 1e-12) <= c <= hi * (1 + 1e-12):
        return f"expected a crossover inside the plant's range; found {c:g} Hz ({known})", \
            "crossover"
    rng = constraints.third_harmonic_range_hz
    if constraints.third_harmonic_max_db is not None and rng is not None and \
            not (lo * (1 - 1e-12) <= rng[0] and 3 * rng[1] <= hi * (1 + 1e-12)):
        return (f"expected the plant known at 1 and 3 x the third-harmonic range "
                f"[{rng[0]:g}, {rng[1]:g}] Hz; found {known}"), "constraints"
    if (third_harmonic or constraints.third_harmonic_max_db is not None) and \
            3 * c > hi * (1 + 1e-12):
        return (f"expected the plant known at 3 x the crossover ({3 * c:g} Hz) for |L3/L1|; "
                f"found {known}"), "third_harmonic"
    return None


_FILTER_KEYS = ("n", "band_hz", "centre_hz", "decades", "poles_hz", "zeros_hz",
                "nonreset_poles_hz", "nonreset_factor")


def cloc_problem(spec: ClocTuneSpec, name: str, path: Path,
                 controller: tuple[Path, list] | None = None,
                 crossover_hz: float | None = None,
                 plant: PlantInput | None = None) -> ClocProblem:
    """Validate a CLOC tuning spec into a :class:`ClocProblem`.

    ``controller`` is ``(path, blocks)`` of the controller spec the tuning spec names (read by
    :func:`cloc_cli.io.specs.load_tuning_spec`), or None when the filter is given here;
    ``crossover_hz`` is that controller's ``crossover_hz`` (None if it has none). ``plant`` is
    ``(path, plant)`` of the loop's plant, read there too: the controller spec's ``plant:`` (the
    loop exists when it has a crossover as well) or the plant of the tuning spec's ``loop:``.
    """
    file = str(path)
    step = check_step(spec.step if spec.step is not None else DEFAULT_STEP, "step", file)
    points = check_points(spec.points if spec.points is not None else DEFAULT_POINTS, "points",
                          file)
    top = check_top(spec.top if spec.top is not None else DEFAULT_TOP, "top", file)
    slope_band = None
    if spec.slope_band_hz is not None:
        slope_band = _check_band(spec.slope_band_hz, file, "slope_band_hz")
    experiment = None if spec.experiment is None else (path.parent / spec.experiment).resolve()
    if experiment is not None and not experiment.exists():
        raise SpecError(f"expected an existing experiment spec; found no {experiment}", file=file,
                        key_path="experiment")
    common = dict(name=name, description=spec.description, source=file, step=step, points=points,
                  top=top, slope_band_hz=slope_band, experiment_path=experiment,
                  design=spec.design)
    if spec.controller is not None:
        clash = [k for k in _FILTER_KEYS if getattr(spec, k) is not None]
        if clash:
            raise SpecError(f"expected the filter from the controller file only; found {clash[0]}"
                            " here as well", file=file, key_path=clash[0])
        ctrl_path, blocks = controller
        cloc_idx = [i for i, b in enumerate(blocks) if b.type == "cloc"]
        if spec.block is None:
            if len(cloc_idx) != 1:
                raise SpecError(f"expected exactly one cloc block in {ctrl_path} (or give block:);"
                                f" found {len(cloc_idx)}", file=file, key_path="controller")
            idx = cloc_idx[0]
        else:
            idx = spec.block
            if idx not in cloc_idx:
                raise SpecError(f"expected the index of a cloc block (one of {cloc_idx}); found "
                                f"{idx}", file=file, key_path="block")
        blk: CLOC = blocks[idx]
        alpha = spec.alpha if spec.alpha is not None else blk.alpha
        beta = spec.beta if spec.beta is not None else blk.beta
        _check_target(alpha, beta, file)
        band = blk.band()
        if band is None:
            raise SpecError("expected a band (band_hz or centre_hz + decades) on the controller's "
                            "cloc block to match slopes over; found none", file=str(ctrl_path),
                            key_path=f"controller.blocks[{idx}]")
        band = _check_band(band, str(ctrl_path), f"controller.blocks[{idx}].band_hz")
        try:
            poles, zeros = blk.poles_zeros_hz()
            nonreset = blk.nonreset_poles()
        except SpecError as err:
            raise err.located(file=str(ctrl_path), prefix=f"controller.blocks[{idx}]") from None
        if spec.loop is not None:
            raise SpecError("expected the loop from the controller file only (its plant, "
                            "crossover_hz and blocks); found loop here as well", file=file,
                            key_path="loop")
        tune_loop, note = None, ""
        if plant is not None and crossover_hz is not None:
            tune_loop = TuneLoop(plant[1], plant[0], float(crossover_hz), list(blocks), idx)
            try:
                issue = _fast_loop_issue(tune_loop, _placeholder(poles, zeros, nonreset))
            except SpecError as err:
                raise err.located(file=str(ctrl_path), prefix="controller") from None
            if issue is None:
                rng = loop_range_issue(tune_loop, _constraints(spec.constraints, file),
                                       (spec.choose or DEFAULT_CRITERION) == "third_harmonic")
                issue = None if rng is None else rng[0]
            if issue is not None:
                if spec.constraints is not None:
                    raise SpecError(f"expected a loop the fast tuning model takes (the CLOC "
                                    f"filter first, the only reset element) to constrain; found "
                                    f"in {ctrl_path}: {issue}", file=file, key_path="constraints")
                tune_loop = None
                note = (f"the loop of {ctrl_path.name} is not one the fast tuning model takes "
                        f"({issue}): no loop figures, and the second criterion judges the "
                        "filter alone")
        extra = _tuning_choices(spec, file, band, slope_band, points, tune_loop, crossover_hz)
        return ClocProblem(alpha=float(alpha), beta=float(beta), band_hz=band,
                           poles_hz=np.asarray(poles, float), zeros_hz=np.asarray(zeros, float),
                           nonreset_hz=np.asarray(nonreset, float),
                           reference_a_rho=np.asarray(blk.a_rho, float),
                           controller_path=ctrl_path, block=idx, loop=tune_loop, loop_note=note,
                           **extra, **common)
    if spec.block is not None:
        raise SpecError("expected block only together with controller; found no controller",
                        file=file, key_path="block")
    _check_target(spec.alpha, spec.beta, file)
    if spec.band_hz is not None and spec.centre_hz is not None:
        raise SpecError("expected band_hz or centre_hz + decades, not both", file=file,
                        key_path="centre_hz")
    if spec.band_hz is not None:
        band = _check_band(spec.band_hz, file)
    elif spec.centre_hz is not None or spec.decades is not None:
        if spec.centre_hz is None or spec.decades is None:
            raise SpecError("expected both centre_hz and decades; found only one", file=file,
                            key_path="centre_hz" if spec.centre_hz is None else "decades")
        if not (spec.centre_hz > 0 and spec.decades > 0):
            raise SpecError(f"expected centre_hz > 0 and decades > 0 (a non-empty band); found "
                            f"{spec.centre_hz}, {spec.decades}", file=file, key_path="decades")
        band = _check_band(band_from_centre(spec.centre_hz, spec.decades), file)
    else:
        raise SpecError("expected band_hz, or centre_hz and decades; found neither", file=file,
                        key_path="band_hz")
    crone = None
    if spec.poles_hz is not None or spec.zeros_hz is not None:
        if spec.poles_hz is None or spec.zeros_hz is None:
            raise SpecError("expected both poles_hz and zeros_hz; found only one", file=file,
                            key_path="poles_hz" if spec.poles_hz is None else "zeros_hz")
        if len(spec.poles_hz) != len(spec.zeros_hz) or not spec.poles_hz:
            raise SpecError(f"expected as many zeros as poles (>= 1); found {len(spec.zeros_hz)} "
                            f"zeros and {len(spec.poles_hz)} poles", file=file, key_path="zeros_hz")
        if spec.n is not None and spec.n != len(spec.poles_hz):
            raise SpecError(f"expected n = {len(spec.poles_hz)} (the list length); found {spec.n}",
                            file=file, key_path="n")
        poles, zeros = np.asarray(spec.poles_hz, float), np.asarray(spec.zeros_hz, float)
    else:
        if spec.n is None or isinstance(spec.n, bool) or spec.n < 1 or spec.n > 12:
            raise SpecError(f"expected N, the number of pole/zero pairs, an integer in [1, 12]; "
                            f"found {spec.n!r}", file=file, key_path="n")
        poles, zeros = crone_poles_zeros(spec.alpha, band[0], band[1], spec.n)
        crone = {"alpha": float(spec.alpha), "n": int(spec.n)}
    n = poles.size
    if spec.nonreset_poles_hz is not None:
        if spec.nonreset_factor is not None:
            raise SpecError("expected nonreset_poles_hz or nonreset_factor, not both", file=file,
                            key_path="nonreset_factor")
        if len(spec.nonreset_poles_hz) != n:
            raise SpecError(f"expected {n} non-reset poles (one per pair); found "
                            f"{len(spec.nonreset_poles_hz)}", file=file,
                            key_path="nonreset_poles_hz")
        nonreset = np.asarray(spec.nonreset_poles_hz, float)
    else:
        factor = spec.nonreset_factor if spec.nonreset_factor is not None \
            else DEFAULT_NONRESET_FACTOR
        nonreset = np.full(n, factor * band[1])
    tune_loop = None
    if spec.loop is not None:
        plant_path, loop_plant = _plant_input(plant, file)
        placeholder = _placeholder(poles, zeros, nonreset)
        tune_loop = TuneLoop(loop_plant, plant_path, float(spec.loop.crossover_hz),
                             [placeholder, *spec.loop.blocks], 0)
        try:
            issue = _fast_loop_issue(tune_loop, placeholder)
        except SpecError as err:
            raise err.located(file=file, prefix="loop") from None
        if issue is not None:
            raise SpecError(f"expected linear blocks after the CLOC filter (the fast tuning "
                            f"model takes the filter as the only reset element); found {issue}",
                            file=file, key_path="loop.blocks")
        rng = loop_range_issue(tune_loop, _constraints(spec.constraints, file),
                               (spec.choose or DEFAULT_CRITERION) == "third_harmonic")
        if rng is not None:
            hint = " (choose: validity_margin or peak_command does without |L3/L1|)" \
                if rng[1] == "third_harmonic" else ""
            raise SpecError(rng[0] + hint, file=file, key_path={"crossover": "loop.crossover_hz",
                                                         "third_harmonic": "choose",
                                                         "constraints": "constraints"}[rng[1]])
    extra = _tuning_choices(spec, file, band, slope_band, points, tune_loop,
                            None if tune_loop is None else tune_loop.crossover_hz)
    return ClocProblem(alpha=float(spec.alpha), beta=float(spec.beta), band_hz=band,
                       poles_hz=poles, zeros_hz=zeros, nonreset_hz=nonreset, crone=crone,
                       loop=tune_loop, **extra, **common)


def _tuning_choices(spec: ClocTuneSpec, file: str, band, slope_band, points: int,
                    loop: TuneLoop | None, crossover_hz: float | None) -> dict:
    """Objective, second criterion and loop constraints of a CLOC tuning spec."""
    o = spec.objective or ObjectiveSpec()
    if o.centre_hz is not None:
        centre, source = float(o.centre_hz), "spec"
    elif crossover_hz is not None:
        centre, source = float(crossover_hz), "crossover"
    else:
        centre, source = math.sqrt(band[0] * band[1]), "band centre"
    how = o.how or ("local" if o.where == "point" else DEFAULT_HOW)
    weights = None if o.weights is None else tuple((float(f), float(w)) for f, w in o.weights)
    objective = check_objective(Objective(
        o.where, how, centre, slope_band if slope_band is not None else band,
        float(o.width_decades) if o.width_decades is not None else DEFAULT_WINDOW_DECADES,
        points, weights, source), file)
    if spec.constraints is not None and loop is None:
        raise SpecError("expected a loop to constrain (a controller file with plant and "
                        "crossover_hz, or loop: with plant and crossover_hz); found "
                        "constraints without one", file=file, key_path="constraints")
    return dict(objective=objective, criterion=spec.choose or DEFAULT_CRITERION,
                constraints=_constraints(spec.constraints, file))
