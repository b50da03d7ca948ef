"""``cloc simulate`` as one library call: :func:`simulate` -> :class:`SimulateResult`.

Example
-------
>>> import cloc_cli
>>> res = cloc_cli.simulate(["configs/controllers/pid.yaml"], reference="3")  # doctest: +SKIP
>>> res.rows()[0]["rms_error_nm"]                                            # doctest: +SKIP
>>> res.plot()                  # tracking errors and commands                # doctest: +SKIP
>>> res.save("results")         # results/simulate/3/: PID.csv, metrics.csv, tracking.png
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..arguments import check_seed
from ..errors import ParameterError, SpecError
from ._result import ArtifactMap, Result, csv, png

#: the repository's configs/ (the package runs from its checkout); ./configs otherwise
CONFIGS = Path(__file__).resolve().parents[2] / "configs"
if not CONFIGS.is_dir():
    CONFIGS = Path("configs")
#: the experiment ``cloc simulate`` and ``cloc table2`` run by default (the +-10 V testbed)
DEFAULT_EXPERIMENT = CONFIGS / "experiments" / "spyder.yaml"
#: the five paper controllers, in Table II order
PAPER_SPECS = tuple(CONFIGS / "controllers" / f"{n}.yaml"
                    for n in ("pid", "cglp_pid", "cglp_pi", "cloc_pi_1", "cloc_pi_2"))
#: most samples one run may hold (about 2 GB of time series at 5e7): longer runs are a typo,
#: not an experiment; checked (with the estimate) before anything is allocated
MAX_SAMPLES = 5e7


# ------------------------------------------------------------------------------ inputs


def load_experiment_arg(experiment, reference=None):
    """``experiment`` as an :class:`~cloc_cli.simulation.experiment.Experiment` (a path, an
    Experiment, or None for :data:`DEFAULT_EXPERIMENT`), with the samples of its ``samples``
    references read; a ``reference`` that names a CSV file (``*.csv``) is added as a samples
    reference named by the file's stem (feedforward on, sensor noise off).

    Returns
    -------
    (Experiment, reference key)
    """
    from dataclasses import replace

    from ..io.formats.simulate import read_reference_csv
    from ..simulation.experiment import Experiment, SamplesSpec

    if not isinstance(experiment, Experiment):
        from ..io.specs import load_experiment

        experiment = load_experiment(DEFAULT_EXPERIMENT if experiment is None else experiment)
    refs = dict(experiment.references)
    samples = dict(experiment.reference_samples)
    key = reference
    if isinstance(reference, Path) or (isinstance(reference, str)
                                       and reference.lower().endswith(".csv")):
        path = Path(reference)
        key = path.stem
        if key in refs:
            raise ParameterError("reference", f"expected a CSV whose name is not a reference "
                                 f"of the experiment; found {path.name} (reference {key!r} "
                                 "exists): rename the file")
        refs[key] = SamplesSpec(type="samples", file=str(path.resolve()),
                                description=f"samples of {path.name}")
    base = Path(experiment.references_source).parent if experiment.references_source \
        else Path.cwd()
    for name, spec in refs.items():
        if isinstance(spec, SamplesSpec) and name not in samples:
            if name != key and reference is not None:
                continue  # read only the reference this run uses
            samples[name] = read_reference_csv(base / spec.file)
    if refs != experiment.references or samples != experiment.reference_samples:
        experiment = replace(experiment, references=refs, reference_samples=samples)
    return experiment, key


def _same(a, b) -> bool:
    """The same plant spec (by file, else by name)."""
    if a.source and b.source:
        return Path(a.source).resolve() == Path(b.source).resolve()
    return a.name == b.name


def load_loop_controllers(controllers, plant, exp, resolve_kp: bool = False
                          ) -> tuple[list[tuple], list[str], Any, dict]:
    """Controllers compiled for the experiment's loop (loaded by :func:`cloc_cli.io.loops.
    load_loops`, the one loader).

    Parameters
    ----------
    controllers : sequence of (path or Controller), or None
        Specs or :class:`~cloc_cli.model.controller.Controller` objects (None: the five paper
        controllers).
    plant : path, Plant or None
        Design model, else the experiment's ``plant.model``, else each controller's own plant:
        the loop's plant (the feedforward inverts it).
    exp : Experiment
    resolve_kp : bool
        Re-solve ``kp: auto`` on the loop's plant; by default each controller keeps the K_p
        solved on its design plant (its spec's own plant).

    Returns
    -------
    entries : list of (file-safe name, display name, compiled controller, design plant)
    warnings : list of str
    model : Plant or None
        The ``plant`` argument, loaded.
    kp : dict
        File-safe name -> :func:`~cloc_cli.io.formats.kp.kp_cells` (the K_p used, per the
        loop plant's output unit, and where it came from).
    """
    from ..io.formats.kp import kp_cells
    from ..io.loops import load_loops
    from ..io.specs import load_plant
    from ..model.plant import Plant, as_plant

    if plant is None:
        override = None
    elif isinstance(plant, str | Path):
        override = load_plant(plant)
    else:
        override = plant if isinstance(plant, Plant) else as_plant(plant)
    model = override if override is not None else exp.model
    items = PAPER_SPECS if controllers is None else controllers
    loaded = load_loops(items, model, need_plant=True, resolve_kp=resolve_kp,
                        argument="controllers")
    out, warnings, kp = [], [], {}
    for name, c, the_plant in loaded:
        own = c.design_plant
        if override is None and own is not None and model is not None and not _same(own, model):
            warnings.append(f"{c.name}: designed and simulated on the experiment's plants "
                            f"({model.name}), not on its own plant {own.name!r} (give --plant "
                            "or another --experiment)")
        if the_plant.system is None:
            raise SpecError("expected a model plant for simulation; found a measured FRF",
                            file=c.source, key_path="plant")
        system, choice = c.compile_with_kp(the_plant)
        kp[name] = kp_cells(choice, the_plant)
        out.append((name, c.name, system, the_plant))
    return out, warnings, override, kp


def loop_plants(exp, override, entries):
    """(truth, model) of a run: the experiment's truth (else the design plant) and the design
    plant the feedforward inverts (None: each controller's own)."""
    model = entries[0][3] if override is not None else exp.model
    truth = exp.truth if exp.truth is not None and exp.truth is not exp.model else model
    return truth, model


def plant_text(exp, truth) -> str:
    """Where the loop ran, in words (titles, printed tables)."""
    if truth is None:
        return "on each controller's model"
    if exp.model is not None and truth is not exp.model:
        return f"on {truth.name} (model {exp.model.name})"
    return f"on {truth.name}"


def run_warnings(runs) -> list[str]:
    """One sentence per finding of a set of runs (unstable base loop, divergence, saturation,
    a position that never moved)."""
    out, warned = [], set()
    for run in runs:
        m = run.metrics
        if not m.base_linear_stable and run.name not in warned:
            warned.add(run.name)
            out.append(f"{run.label}: the base linear closed loop is unstable (reset must "
                       "stabilise it; the simulation shows whether it does)")
        if m.status == "diverged":
            clip = (f"; the command was clipped in {100 * m.saturated_fraction:.3g} % of the "
                    "samples before" if m.saturated_fraction else "")
            out.append(f"{run.label}: diverged at t = {m.diverged_at_s:.6g} s on reference "
                       f"{m.reference}: {m.divergence_text()}{clip}; not written")
        elif m.status == "saturated":
            out.append(f"{run.label}: the command saturated on reference {m.reference} "
                       f"({100 * m.saturated_fraction:.3g} % of the samples clipped; peak "
                       f"demand |u| = {m.peak_u:.4g})")
        if m.never_left_start:
            out.append(f"{run.label}: on reference {m.reference} the position never left its "
                       "start (the error equals the reference throughout): no control action "
                       "reached the encoder; check kp, the plant and its units")
    return out


def demand_warnings(exp, refs, plants) -> list[str]:
    """A sentence per reference that the actuator cannot follow on a design model: the
    command it needs at rest or along the move against the limit, and by how much."""
    from ..simulation.runs import reference_demand

    out, seen = [], set()
    for plant in plants:
        if plant is None or id(plant) in seen or plant.system is None:
            continue
        seen.add(id(plant))
        unit = getattr(plant, "input_unit", "")
        unit = "" if unit in ("", "command") else unit
        for ref in refs:
            d = reference_demand(plant, exp, ref)
            # along the move only when the run feeds the inverse forward (an unfiltered step
            # has no finite demand of its own)
            if d.limit is None or not (d.at_rest > d.limit or (
                    ref.feedforward and d.peak is not None and d.peak > d.limit)):
                continue
            if d.at_rest > d.limit:
                what = (f"holding {float(np.max(np.abs(ref.r))) * 1e6:.4g} um at rest needs "
                        f"|u| = {d.at_rest:.4g}{' ' + unit if unit else ''}, "
                        f"{d.at_rest / d.limit:.3g} x the limit")
            else:
                what = (f"its feedforward (the model inverse) needs a peak |u| = {d.peak:.4g}"
                        f"{' ' + unit if unit else ''} along the move, "
                        f"{d.peak / d.limit:.3g} x the limit")
            out.append(f"reference {ref.name} is infeasible for the actuator limit "
                       f"{d.limit:.4g}{' ' + unit if unit else ''} on {plant.name}: {what} "
                       "(the command clips whatever the controller; lower or slow the move, or "
                       "raise the limit)")
    return out


def check_duration(duration, exp) -> float | None:
    """``duration`` (s) as a positive float whose run fits :data:`MAX_SAMPLES`."""
    import math

    if duration is None:
        return None
    try:
        value = float(duration)
    except (TypeError, ValueError):
        raise ParameterError("duration", f"expected a duration in s; found {duration!r}") \
            from None
    if not (math.isfinite(value) and value > 0):
        raise ParameterError("duration", f"expected a positive duration; found {duration!r}")
    if value / exp.sample_time > MAX_SAMPLES:
        raise ParameterError("duration", f"expected at most {MAX_SAMPLES:.0e} samples; found "
                             f"{value} s at {1 / exp.sample_time:g} Hz")
    return value


# ------------------------------------------------------------------------------ result


@dataclass(repr=False)
class SimulateResult(Result):
    """Every controller on one reference of an experiment.

    Attributes
    ----------
    reference : str
        The reference's key (files go to ``OUT/simulate/<reference>/``).
    experiment : Experiment
    runs : list of RunResult
        One per controller (``.result`` the samples, ``.metrics`` the figures).
    where : str
        Which plant the loop ran on, in words.
    """

    command = "simulate"
    reference: str = ""
    experiment: Any = None
    runs: list = field(default_factory=list)
    where: str = ""
    command_unit: str = ""
    kp: dict = field(default_factory=dict)

    @property
    def folder(self) -> str:
        from ..io.artifacts import safe_name

        return safe_name(self.reference)

    @property
    def main_table(self) -> str:  # type: ignore[override]
        return f"{self.folder}/metrics.csv"

    @property
    def reference_spec(self):
        return self.experiment.references[self.reference]

    def title(self) -> str:
        """Title of the printed table."""
        return (f"cloc simulate: reference {self.reference} {self.where} "
                f"({self.experiment.name}; errors r - y_q in nm, command in plant input units)")

    def artifacts(self) -> ArtifactMap:
        from ..io.formats import simulate as fmt

        folder = self.folder
        out = ArtifactMap("cloc simulate")
        for run in self.runs:
            if not run.result.diverged:
                out[f"{folder}/{run.name}.csv"] = csv(fmt.timeseries_columns(run),
                                                      fmt.timeseries_rows(run))
        out[f"{folder}/metrics.csv"] = csv(fmt.metrics_columns(),
                                           fmt.metrics_rows(self.runs, self.kp))
        out[f"{folder}/tracking.png"] = png(lambda: self.plot())
        if self.reference_spec.type == "step":
            out[f"{folder}/step_responses.png"] = png(self.plot_step_responses)
        return out

    def plot(self, ax=None):
        """Tracking errors (and commands) of every run (``tracking.png``)."""
        from ..plotting.simulate import plot_tracking

        spec = self.reference_spec
        return plot_tracking(self.runs, axes=ax, title=(
            f"Tracking error r - y_q, reference {self.reference}, {self.where}\n"
            f"{spec.description or spec.type} ({self.experiment.name})"),
            command_unit=self.command_unit or None)

    def plot_step_responses(self, ax=None):
        """Step responses (paper Fig. 8; ``step_responses.png`` for a step reference)."""
        from ..plotting.simulate import plot_step_responses

        return plot_step_responses(self.runs, ax=ax, title=(
            f"Step responses, reference {self.reference}, {self.where}, "
            f"{self.experiment.name}"))

    def kp_lines(self) -> list[str]:
        """One printed line per run: the K_p it used and where it came from."""
        from ..io.formats.kp import kp_lines

        return kp_lines((r.label, self.kp[r.name]) for r in self.runs if r.name in self.kp)

    def _repr_fields(self) -> str:
        status = ", ".join(f"{r.label}: {r.metrics.status}" for r in self.runs)
        return f"reference {self.reference!r}, {len(self.runs)} runs ({status})"


def check_file_names(names: Sequence[str], reserved: Sequence[str], owner: str) -> None:
    """Refuse, before any run, controller names whose files would equal a fixed output."""
    m = ArtifactMap(owner)
    for r in reserved:
        m[r] = None  # type: ignore[assignment]
    try:
        for n in names:
            m[f"{n}.csv"] = None  # type: ignore[assignment]
    except ParameterError as err:
        raise ParameterError("controllers", err.detail) from None


def simulate(controllers: Sequence | None = None, *, reference: str, duration: float | None = None,
             seed: int | None = None, experiment=None, plant=None,
             resolve_kp: bool = False) -> SimulateResult:
    """Closed-loop simulation of controllers at the experiment's sampling rate.

    Parameters
    ----------
    controllers : sequence of (path or Controller), optional
        Controller specs or objects (default: the five paper controllers).
    reference : str or path
        A reference of the experiment (``--reference``): a key of the references file the
        experiment names (``"1"``, ``"2"``, ``"3"``, ``"step"``, ``"steady"``, ``"sine"`` in the
        shipped one), or a CSV file of samples (columns ``t_s`` and ``r_m``/``r_um``/``r_nm``;
        linear between samples, held after the last; feedforward on, sensor noise off).
    duration : float, optional
        Run length (s; ``--duration``); default from the experiment spec or the trajectory.
    seed : int, optional
        Sensor-noise seed (``--seed``; default: the experiment's).
    experiment : path or Experiment, optional
        Experiment spec (``--experiment``; default the +-10 V testbed,
        configs/experiments/spyder.yaml).
    plant : path, Plant or python-control system, optional
        Design model (``--plant``; overrides the experiment's ``plant.model`` and the specs'
        own).
    resolve_kp : bool
        Re-solve ``kp: auto`` on that model (``--resolve-kp``; else ``plant.model`` of the
        experiment); by default each controller keeps the K_p solved on its spec's own plant.
        ``metrics.csv``'s ``kp``, ``kp_unit`` and ``kp_source`` say which K_p each run used.

    Returns
    -------
    SimulateResult
        ``.save(out)`` writes ``OUT/simulate/<reference>/``: ``NAME.csv`` per run that did
        not diverge, ``metrics.csv``, ``tracking.png``, ``step_responses.png`` (step
        references).
    """
    from ..simulation.experiment import build_reference
    from ..simulation.runs import run_controller

    if seed is not None:
        seed = check_seed(seed)
    if not isinstance(reference, str | Path):
        raise ParameterError("reference", f"expected a reference name or a CSV file; found "
                             f"{reference!r}")
    exp, reference = load_experiment_arg(experiment, reference)
    duration = check_duration(duration, exp)
    ref = build_reference(exp, reference, duration)
    entries, warnings, override, kp = load_loop_controllers(controllers, plant, exp, resolve_kp)
    check_file_names([e[0] for e in entries], ["metrics.csv"], "cloc simulate")
    truth, model = loop_plants(exp, override, entries)
    runs = [run_controller(name, system, truth if truth is not None else p, exp, ref, seed,
                           label, model=model if model is not None else p)
            for name, label, system, p in entries]
    warnings += demand_warnings(exp, [ref], [model] if model is not None
                                else [e[3] for e in entries])
    sim_plant = truth if truth is not None else entries[0][3]
    unit = getattr(sim_plant, "input_unit", "")
    return SimulateResult(reference=reference, experiment=exp, runs=runs,
                          where=plant_text(exp, truth), warnings=warnings + run_warnings(runs),
                          command_unit="" if unit in ("", "command") else unit, kp=kp)
