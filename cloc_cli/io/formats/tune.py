"""Formats of ``cloc tune``: CSV columns and rows, npz bytes, ``tuned.yaml`` text (CLOC tuning,
CgLp design and the realisability-constrained design)."""

from __future__ import annotations

import copy
import dataclasses
import io
import math
import zipfile

import numpy as np
import yaml

from ...tuning.cglp_design import CGLP_COLUMNS, CglpDesign, cglp_row  # noqa: F401
from ...tuning.problem import TWO_PI, ClocProblem, TuneLoop
from ...tuning.run import LOOP_COLUMNS, MEASURE_COLUMNS, TuneResult
from ..specs import load_yaml

# ----------------------------------------------------------------------------- outputs

BEST_COLUMNS_TAIL = ("gain_slope_db_per_dec", "phase_slope_deg_per_dec", "objective", "source")


def best_columns(n: int, loop: bool = False) -> list[str]:
    """``best.csv``: gammas, the objective's own slopes, objective, source, then the named
    measures (and the loop figures with a loop)."""
    return ([f"gamma_{i + 1}" for i in range(n)] + list(BEST_COLUMNS_TAIL)
            + list(MEASURE_COLUMNS) + (list(LOOP_COLUMNS) if loop else []))


def best_rows(result: TuneResult) -> list[dict]:
    """Rows of ``best.csv``: the tuned point first (source ``family`` when chosen in the
    family), then the top grid/refined points, then the reference (source ``reference``)."""
    pts = ([result.chosen] if result.chosen is not None else []) + list(result.best)
    if result.reference is not None:
        pts.append(result.reference)
    return [_point_row(p) for p in pts]


def _point_row(p) -> dict:
    """One reported point: gammas, its objective's slopes, objective, source, measures."""
    out = {f"gamma_{i + 1}": float(g) for i, g in enumerate(p.gammas)}
    out.update(gain_slope_db_per_dec=p.gain_slope, phase_slope_deg_per_dec=p.phase_slope,
               objective=p.objective if math.isfinite(p.objective) else None, source=p.source)
    out.update(p.measures)
    return out


def _cell(v):
    v = float(v)
    return v if math.isfinite(v) else None


def family_columns(result: TuneResult) -> list[str]:
    return list(result.family.columns) if result.family is not None else []


def family_rows(result: TuneResult) -> list[dict]:
    """Rows of ``family.csv`` (one per sample of the solution family)."""
    if result.family is None:
        return []
    cols = result.family.columns
    return [{k: _cell(v[i]) for k, v in cols.items()} for i in range(result.family.size)]


SUMMARY_COLUMNS = ("quantity", "value")


def summary_rows(result: TuneResult, stage=None, warnings=None) -> list[tuple[str, object]]:
    """Key figures of a tuning run (deterministic: no timings): the run, the tuned and reference
    points, their loops, the stage checks (``stage``, :class:`~cloc_cli.tuning.stage.StageChecks`)
    and the warnings (default: the computation's)."""
    p = result.problem
    g, ph = p.target_slopes
    obj = p.slope_objective(result.model.omega.size if p.slope_objective().how != "local"
                            else None)
    f0, f1 = obj.region_hz
    rows: list[tuple[str, object]] = [
        ("alpha", p.alpha), ("beta", p.beta), ("f_l_hz", p.band_hz[0]), ("f_h_hz", p.band_hz[1]),
        ("n", p.n),
    ]
    rows += [(f"pole_{i + 1}_hz", float(v)) for i, v in enumerate(p.poles_hz)]
    rows += [(f"zero_{i + 1}_hz", float(v)) for i, v in enumerate(p.zeros_hz)]
    rows += [(f"nonreset_pole_{i + 1}_hz", float(v)) for i, v in enumerate(p.nonreset_hz)]
    rows += [
        ("objective", obj.describe()), ("objective_where", obj.where), ("objective_how", obj.how),
        ("objective_centre_hz", obj.centre_hz), ("objective_f0_hz", f0),
        ("objective_f1_hz", f1), ("criterion", p.criterion), ("choice", result.choice),
        ("constraints", p.constraints.describe()),
        ("step", result.step), ("points", result.model.omega.size),
        ("target_gain_slope_db_per_dec", g), ("target_phase_slope_deg_per_dec", ph),
        ("combinations", result.sweep.combinations),
        ("grid_df_evaluations", result.sweep.evaluations),
        ("refine_df_evaluations", result.refinement.evaluations),
        ("best_grid_objective", result.best_grid.objective),
        ("best_refined_objective", result.best_refined.objective),
        ("refinement_improvement", result.improvement),
        ("family_samples", 0 if result.family is None else result.family.size),
        ("tuned_source", result.tuned.source),
        ("tuned_objective", _cell(result.tuned.objective)),
    ]
    for i, v in enumerate(result.tuned_a_rho):
        rows.append((f"tuned_gamma_{i + 1}", float(v)))
    rows += [(f"tuned_{k}", v) for k, v in result.tuned.measures.items()]
    if result.reference is not None:
        r = result.reference
        rows += [(f"reference_gamma_{i + 1}", float(v)) for i, v in enumerate(r.gammas)]
        rows += [("reference_objective", r.objective if math.isfinite(r.objective) else None),
                 ("reference_gain_slope_db_per_dec", r.gain_slope),
                 ("reference_phase_slope_deg_per_dec", r.phase_slope)]
        rows += [(f"reference_{k}", v) for k, v in r.measures.items()]
    for label, s in result.loops.items():
        # gain margins: once, as {label}_gain_margin_db with its frequency (the same
        # definition, analysis.loop, as cloc bode)
        rows += [(f"{label}_loop_kp", s.kp), (f"{label}_loop_crossover_hz", s.crossover_hz),
                 (f"{label}_loop_phase_margin_deg", s.phase_margin_deg),
                 (f"{label}_loop_third_harmonic_db", s.third_harmonic_ratio_db)]
    if stage is not None:
        rows += stage.rows()
    warnings = result.warnings if warnings is None else warnings
    rows += [(f"warning_{i + 1}", w) for i, w in enumerate(warnings)]
    return rows


def cglp_rows(design: CglpDesign) -> list[dict]:
    """Rows of ``cglp.csv``: the chosen design first, then every other candidate evaluated."""
    return [cglp_row(design)] + [dict(c) for c in getattr(design, "candidates", ())]


def _npy_bytes(arr: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.lib.format.write_array(buf, np.ascontiguousarray(arr), allow_pickle=False)
    return buf.getvalue()


def npz_bytes(arrays: dict[str, np.ndarray]) -> bytes:
    """A compressed ``.npz`` with fixed timestamps (byte-identical for identical arrays)."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for key, arr in arrays.items():
            info = zipfile.ZipInfo(f"{key}.npy", date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            zf.writestr(info, _npy_bytes(np.asarray(arr)))
    return buf.getvalue()


def landscape_arrays(result: TuneResult) -> dict[str, np.ndarray]:
    """Arrays of ``landscape.npz``: ``values`` (G,), ``objective`` (G,)*N float32 (NaN =
    invalid; absent above ``LANDSCAPE_LIMIT``), ``slice_i_j`` (G, G), ``best_grid``,
    ``best_refined`` (N,), ``target`` [dB/dec, deg/dec], ``freq_hz`` (M,)."""
    out = {"values": result.sweep.values}
    if result.sweep.landscape is not None:
        out["objective"] = result.sweep.landscape
    for s in result.slices:
        out[f"slice_{s.i + 1}_{s.j + 1}"] = s.objective
    out["best_grid"] = result.best_grid.gammas
    out["best_refined"] = result.best_refined.gammas
    out["target"] = np.array(result.problem.target_slopes)
    out["freq_hz"] = result.model.omega / TWO_PI
    return out


def _block_data(block) -> dict:
    """A block spec as YAML data (only the keys that were set, floats as floats)."""
    return block.model_dump(mode="json", exclude_none=True, exclude_unset=True)


def _dump(data: dict) -> str:
    return yaml.safe_dump(data, sort_keys=False, default_flow_style=None, width=100)


def tuned_controller(problem: ClocProblem, a_rho, header: str = "") -> str:
    """``tuned.yaml``: a controller spec (loadable by ``cloc bode``/``simulate``) with the tuned
    ``a_rho``.

    * A referenced controller file: copied with its CLOC block's ``a_rho`` replaced.
    * A filter tuned from its target with a ``loop:``: the complete controller (the CLOC filter
      with the CRONE poles and zeros the tuner computed, then the loop's blocks, ``kp: auto`` at
      the loop's ``crossover_hz``).
    * Without a loop: a one-block controller (the filter; ``kp`` 1, no plant).

    ``plant:`` is written as an absolute path, so a copied ``tuned.yaml`` still finds it.
    """
    a_rho = [float(v) for v in a_rho]
    if problem.controller_path is not None:
        data = copy.deepcopy(load_yaml(problem.controller_path))
        data["controller"]["blocks"][problem.block]["a_rho"] = a_rho
        if data.get("plant") is not None:
            data["plant"] = str((problem.controller_path.parent / data["plant"]).resolve())
        data["name"] = f"{data.get('name') or problem.controller_path.stem} (tuned)"
        return header + _dump(data)
    block: dict = {"type": "cloc", "poles_hz": [float(v) for v in problem.poles_hz],
                   "zeros_hz": [float(v) for v in problem.zeros_hz],
                   "nonreset_poles_hz": [float(v) for v in problem.nonreset_hz],
                   "a_rho": a_rho, "alpha": problem.alpha, "beta": problem.beta,
                   "band_hz": [float(problem.band_hz[0]), float(problem.band_hz[1])]}
    data = {"name": f"{problem.name} (tuned)",
            "description": problem.description or "CLOC filter tuned by cloc tune"}
    if problem.loop is None:
        data["controller"] = {"blocks": [block]}
    else:
        lp = problem.loop
        blocks = [block if i == lp.index else _block_data(b) for i, b in enumerate(lp.blocks)]
        if lp.plant_path is not None:
            data["plant"] = str(lp.plant_path)
        data["controller"] = {"kp": "auto", "crossover_hz": lp.crossover_hz, "blocks": blocks}
    text = _dump(data)
    if problem.crone is not None:
        text = (f"# poles_hz / zeros_hz: CRONE placement of s^{problem.alpha:g} with N = "
                f"{problem.crone['n']} over [{problem.band_hz[0]:g}, {problem.band_hz[1]:g}] "
                "Hz, computed by cloc tune\n") + text
    return header + text


def cglp_controller(design: CglpDesign, description: str = "", header: str = "",
                    loop: TuneLoop | None = None) -> str:
    """``tuned.yaml`` of a CgLp design: a controller spec with the ``cglp`` block, and with a
    loop the complete controller (its blocks, ``kp: auto`` at its crossover, absolute plant)."""
    block = {"type": "cglp", "order": design.order, "f_r_hz": design.f_r_hz,
             "gamma": design.gamma, "f_f_hz": design.f_f_hz, "damping": design.damping}
    data = {"name": f"{design.name} (designed)",
            "description": description or f"CgLp designed by cloc tune ({design.mode} mode)"}
    if loop is None:
        data["controller"] = {"blocks": [block]}
    else:
        data["plant"] = str(loop.plant_path)
        data["controller"] = {"kp": "auto", "crossover_hz": loop.crossover_hz,
                              "blocks": [block, *(_block_data(b) for b in loop.blocks[1:])]}
    return header + _dump(data)


# ----------------------------------------------------------------------------- design

FRONT_COLUMNS = ("structure", "a_rho", "centre_hz", "decades", "f_l_hz", "f_h_hz",
                 "nonreset_factor", "nonreset_hz", "lowpass_hz", "gamma_values",
                 "phase_slope_deg_per_dec", "phase_margin_deg", "low_frequency_gain_db",
                 "gain_margin_db", "gain_margin_freq_hz", "lower_gain_margin_db",
                 "base_linear_stable", "validity_margin", "reset_jump_ratio",
                 "predicted_command_jump_per_unit_error", "kp", "df_ok", "df_reason",
                 "simulated", "plants_run", "simulations", "peak_command", "clip_fraction",
                 "table2_rms_nm", "realisable", "reason", "on_front", "chosen")


def _opt(v):
    if v is None:
        return None
    if isinstance(v, bool | np.bool_):
        return int(v)
    return _cell(v) if isinstance(v, float | np.floating) else v


def front_rows(design) -> list[dict]:
    """Rows of ``front.csv``: every DF candidate of a design (structure, ``A_rho``, DF figures,
    closed-loop verdict), by structure then phase slope."""
    out = []
    for c in design.candidates:
        s = c.structure
        f_l, f_h = s.band_hz
        out.append({
            "structure": s.index, "a_rho": c.label, "centre_hz": s.centre_hz,
            "decades": s.decades, "f_l_hz": f_l, "f_h_hz": f_h,
            "nonreset_factor": s.nonreset_factor, "nonreset_hz": s.nonreset_factor * f_h,
            "lowpass_hz": s.lowpass_hz,
            "gamma_values": " ".join(f"{g:.6g}" for g in c.a_rho),
            "phase_slope_deg_per_dec": c.phase_slope, "phase_margin_deg": c.phase_margin,
            "low_frequency_gain_db": c.low_frequency_gain_db,
            "gain_margin_db": _opt(c.gain_margin_db),
            "gain_margin_freq_hz": _opt(c.gain_margin_freq_hz),
            "lower_gain_margin_db": _opt(c.lower_gain_margin_db),
            "base_linear_stable": _opt(c.base_linear_stable), "validity_margin": c.validity,
            "reset_jump_ratio": c.jump_ratio, "predicted_command_jump_per_unit_error": c.jump,
            "kp": c.kp, "df_ok": int(c.df_ok), "df_reason": c.df_reason,
            "simulated": int(c.simulated), "plants_run": c.plants_run,
            "simulations": c.simulations, "peak_command": _opt(c.peak_command),
            "clip_fraction": _opt(c.clip_fraction), "table2_rms_nm": _opt(c.table2_rms_nm),
            "realisable": _opt(c.realisable), "reason": c.reason,
            "on_front": int(c.on_front), "chosen": int(c is design.chosen)})
    return out


def design_summary_rows(design, warnings=()) -> list[tuple[str, object]]:
    """Key figures of a design: its cost (DF evaluations, closed-loop simulations), the target,
    the chosen candidate and the warnings."""
    p = design.problem
    d = p.design
    rows: list[tuple[str, object]] = [
        ("alpha", p.alpha), ("beta", p.beta), ("n", p.n),
        ("crossover_hz", p.loop.crossover_hz), ("experiment", design.experiment),
        ("command_limit", design.limit), ("plants", design.plants),
        ("objective", design.objective), ("low_frequency_hz", d.low_frequency_hz),
        ("target_phase_slope_deg_per_dec", design.target_slope),
        ("min_phase_margin_deg", d.constraints.phase_margin_deg),
        ("min_validity_margin", d.constraints.validity_margin),
        ("max_clip_fraction", d.constraints.clip_fraction),
        ("structures", d.structures), ("a_rho_step", d.a_rho_step),
        ("df_evaluations", design.df_evaluations), ("df_candidates", len(design.candidates)),
        ("simulated_candidates", sum(c.simulated for c in design.candidates)),
        ("realisable_candidates", sum(bool(c.realisable) for c in design.candidates)),
        ("closed_loop_simulations", design.simulations),
    ]
    c = design.chosen
    if c is not None:
        row = front_rows(dataclasses.replace(design, candidates=[c]))[0]
        rows += [(f"chosen_{k}", v) for k, v in row.items() if k != "chosen"]
    rows += [(f"warning_{i + 1}", w) for i, w in enumerate(warnings)]
    return rows


def designed_controller(design, controller_data: dict | None = None) -> str:
    """``tuned.yaml`` of a design: the complete controller (CLOC block with explicit poles,
    zeros, non-reset poles and ``a_rho``, then the loop's blocks with the designed low-pass;
    ``kp: auto`` at the loop's crossover, plant by absolute path), commented with its figures."""
    c, p = design.chosen, design.chosen_problem
    if c is None:
        return "# no candidate: see front.csv\n"
    lp = p.loop
    block = {"type": "cloc", "poles_hz": [float(v) for v in p.poles_hz],
             "zeros_hz": [float(v) for v in p.zeros_hz],
             "nonreset_poles_hz": [float(v) for v in p.nonreset_hz],
             "a_rho": [float(v) for v in c.a_rho], "alpha": p.alpha, "beta": p.beta,
             "band_hz": [float(p.band_hz[0]), float(p.band_hz[1])]}
    blocks = [block if i == lp.index else _block_data(b) for i, b in enumerate(lp.blocks)]
    name = f"{design.problem.name} (designed)"
    if controller_data is not None and controller_data.get("name"):
        name = f"{controller_data['name']} designed"
    data = {"name": name,
            "description": f"{design.problem.description or 'CLOC-PI'}; designed by cloc tune "
                           f"for {design.experiment}"}
    if lp.plant_path is not None:
        data["plant"] = str(lp.plant_path)
    data["controller"] = {"kp": "auto", "crossover_hz": lp.crossover_hz, "blocks": blocks}
    real = "REALISABLE" if c.realisable else "NOT realisable"
    head = (f"# Designed by `cloc tune` (realisability-constrained design, docs/tune.md) on "
            f"{design.experiment}:\n"
            f"# {real} on {design.plants} plants (nominal + {design.plants - 1} perturbed) x 4 "
            f"Table II runs: peak |u| {c.peak_command:.4g} of {design.limit:g}, clipped "
            f"{100 * (c.clip_fraction or 0):.3g} % of samples.\n"
            f"# DF: phase slope {c.phase_slope:.4g} deg/dec at {lp.crossover_hz:g} Hz (target "
            f"{design.target_slope}), PM {c.phase_margin:.4g} deg, GM "
            f"{c.gain_margin_db if c.gain_margin_db is None else round(c.gain_margin_db, 2)} dB,"
            f" |L1| {c.low_frequency_gain_db:.4g} dB at "
            f"{design.problem.design.low_frequency_hz:g} Hz; K_p {c.kp:.6g} per output unit.\n"
            f"# Cost: {design.df_evaluations:,} DF evaluations, {design.simulations} closed-loop "
            "simulations.\n")
    return head + _dump(data)
