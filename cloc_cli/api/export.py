"""``cloc export`` as one library call: :func:`export` returns an :class:`ExportResult`.

The controllers are discretised exactly as ``cloc simulate`` runs them
(:func:`~cloc_cli.simulation.realisation.discrete_controller`), written as C99, JSON and MATLAB
(:mod:`cloc_cli.io.export`), optionally measured in single precision over recorded closed-loop
runs and compiled and checked sample by sample against the simulation kernel (``verify``).
Nothing is written until :meth:`ExportResult.save` (``cloc export`` calls it).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import AnalysisError, ParameterError, SpecError
from ._result import ArtifactMap, Result, csv, text

CONFIGS = Path(__file__).resolve().parents[2] / "configs"
if not CONFIGS.is_dir():
    CONFIGS = Path("configs")
#: The five paper controllers (the default ``specs``) and the default experiment.
PAPER_SPECS = tuple(CONFIGS / "controllers" / f"{n}.yaml"
                    for n in ("pid", "cglp_pid", "cglp_pi", "cloc_pi_1", "cloc_pi_2"))
DEFAULT_EXPERIMENT = CONFIGS / "experiments" / "spyder.yaml"
FORMATS = ("c", "json", "matlab")
#: Files of ``OUT/export/`` itself; a controller's folder (its file-safe name) may not equal one.
TOP_FILES = ("summary.csv",)
#: Most samples one recorded run may hold (the bound of ``cloc simulate --duration``).
MAX_RUN_SAMPLES = 50_000_000
#: Memory a recording may take (bytes), estimated as :data:`BYTES_PER_SAMPLE` per sample of the
#: longest run (signals, simulation outputs, feedforward, noise) plus :data:`BYTES_KEPT` per
#: sample of every run kept for the replay and the C.
MAX_RECORD_BYTES = 2 * 1024**3
BYTES_PER_SAMPLE = 130
BYTES_KEPT = 25
#: Measured cost of recording and replaying one sample (s), for the estimate in the refusal.
SECONDS_PER_SAMPLE = 0.6e-6


@dataclass(repr=False)
class ControllerExport:
    """One exported controller.

    Attributes
    ----------
    name : str
        File-safe name (its folder under ``OUT/export/``).
    prefix : str
        C and MATLAB identifier prefix.
    controller : DiscreteController
        The realisation written.
    provenance : Provenance
    files : dict of str to str
        Generated file name -> text (``<prefix>.c``, ``<prefix>.h``, ``<prefix>.json``,
        ``<prefix>_step.m``, as asked for by ``formats``).
    code : CCode or None
        The C pair (``"c"`` in ``formats``).
    runs : list of RecordedRun or None
        Closed-loop runs recorded for ``verify`` / single precision.
    conditioning : ConditioningReport or None
        Single-precision errors of every coordinate choice (``precision="single"``).
    verification : Verification or None
        The compiled C against the runs (``verify=True``).
    row : dict
        Its ``summary.csv`` row.
    """

    name: str
    prefix: str
    controller: object
    provenance: object
    files: dict
    code: object = None
    runs: list | None = None
    conditioning: object = None
    verification: object = None
    row: dict = field(default_factory=dict)

    def __repr__(self) -> str:
        return (f"ControllerExport({self.controller.name!r}, {self.prefix}, "
                f"{self.controller.n_states} states)")


@dataclass(repr=False)
class ExportResult(Result):
    """What :func:`export` produced (see the module docstring).

    Attributes
    ----------
    controllers : tuple of ControllerExport
    precision, coordinates, discretisation : str
    sample_rate_hz : float
    formats : tuple of str
    verify : bool
    """

    command = "export"
    main_table = "summary.csv"

    controllers: tuple = ()
    precision: str = "double"
    coordinates: str = "simulation"
    discretisation: str = "tustin"
    sample_rate_hz: float = 0.0
    formats: tuple = FORMATS
    verify: bool = False

    def artifacts(self) -> ArtifactMap:
        from ..io.formats.export import (
            PRECISION_COLUMNS,
            RUN_CHECK_COLUMNS,
            SUMMARY_COLUMNS,
            precision_rows,
            verify_rows,
        )

        out = ArtifactMap("cloc export")
        for c in self.controllers:
            for fname, body in c.files.items():
                out[f"{c.name}/{fname}"] = text(body)
            if c.verification is not None:
                out[f"{c.name}/verify.csv"] = csv(RUN_CHECK_COLUMNS, verify_rows(c.verification))
            if c.conditioning is not None:
                out[f"{c.name}/single_precision.csv"] = csv(PRECISION_COLUMNS,
                                                            precision_rows(c.conditioning))
        out["summary.csv"] = csv(SUMMARY_COLUMNS, [c.row for c in self.controllers])
        return out

    def kp_lines(self) -> list[str]:
        """One printed line per controller: the K_p exported and where it came from."""
        from ..io.formats.kp import kp_lines

        return kp_lines((c.controller.name, c.row) for c in self.controllers
                        if c.row.get("kp") is not None)

    def plot(self, ax=None):
        raise AnalysisError("expected a command with a figure; found cloc export, which writes "
                            "code and tables only (see .rows() and .controllers)")

    def _repr_fields(self) -> str:
        names = ", ".join(c.prefix for c in self.controllers)
        n = len(self.controllers)
        return (f"{n} controller{'s' if n != 1 else ''} [{names}], {self.discretisation}, "
                f"{self.sample_rate_hz:g} Hz, {self.precision}, {self.coordinates}"
                + (", verified" if self.verify else ""))


# --------------------------------------------------------------------------------------------


def _experiment(experiment, sample_rate_hz, discretisation):
    from ..arguments import check_sample_rate
    from ..io.specs import load_experiment
    from ..simulation.experiment import Experiment

    exp = experiment if isinstance(experiment, Experiment) else load_experiment(experiment)
    if sample_rate_hz is not None:
        rate = check_sample_rate(sample_rate_hz, "sample_rate_hz")
        if exp.noise_hold != 1:
            raise ParameterError("sample_rate_hz", "expected an experiment whose noise is drawn "
                                 "every sample to override its sample rate; found a noise hold "
                                 f"of {exp.noise_hold} samples in {exp.source} (edit the "
                                 "experiment spec instead)")
        exp = dataclasses.replace(exp, sample_time=1.0 / rate)
    if discretisation is not None:
        if discretisation not in ("tustin", "zoh"):
            raise ParameterError("discretisation", f"expected tustin or zoh; found "
                                 f"{discretisation!r}")
        exp = dataclasses.replace(exp, discretisation=discretisation)
    return exp


def export(specs: Sequence | str | Path | None = None, *, plant=None,
           experiment=DEFAULT_EXPERIMENT, sample_rate_hz: float | None = None,
           discretisation: str | None = None, formats: Sequence[str] | None = None,
           precision: str = "double", coordinates: str = "simulation", verify: bool = False,
           references: Sequence[str] | None = None, seed: int | None = None,
           resolve_kp: bool = False) -> ExportResult:
    """Export controllers for a real-time target: C99 (+ header), JSON data, MATLAB function.

    The library face of ``cloc export`` (same arguments, same files via ``.save(out)``).

    Parameters
    ----------
    specs : path, Controller or sequence of them, optional
        Controller specs (default: the five paper controllers, :data:`PAPER_SPECS`).
    plant : path or Plant, optional
        Plant overriding the specs' own (``--plant``): the runs use it; ``kp: auto`` keeps the
        K_p solved on the spec's own plant unless ``resolve_kp``.
    experiment : path or Experiment
        Sample rate, discretisation, saturation, references (``--experiment``).
    sample_rate_hz : float, optional
        Sample rate (Hz) overriding the experiment's (``--sample-rate``).
    discretisation : {"tustin", "zoh"}, optional
        Overrides the experiment's (``--discretisation``).
    formats : sequence of {"c", "json", "matlab"}, optional
        Default: all three (``--format``).
    precision : {"double", "single"}
    coordinates : {"simulation", "cascade"}
        ``simulation``: the kernel's states (bit for bit); ``cascade``: the compiled blocks'
        states (better conditioned in single precision).
    verify : bool
        Compile the C with the system compiler, drive it with recorded runs, compare sample by
        sample (needs ``"c"`` in ``formats`` and a model plant).
    references : sequence of str, optional
        Runs for the single-precision bound and ``verify`` (default: Table II's 1, 2, 3,
        steady).
    seed : int, optional
        Sensor-noise seed of the runs (default: the experiment spec's).
    resolve_kp : bool
        Re-solve ``kp: auto`` on ``plant`` (``--resolve-kp``); the header, the JSON and
        summary.csv (``kp``, ``kp_unit``, ``kp_source``) say which K_p was exported.

    Returns
    -------
    ExportResult

    Raises
    ------
    ParameterError
        An argument out of its domain (named by the argument).
    SpecError
        A spec problem (file and key path).
    AnalysisError
        No C compiler for ``verify``, or the compiled C differs from the simulation.
    """
    from ..arguments import check_seed
    from ..io.export.c import c_code
    from ..io.export.common import Provenance, check_precision, identifier
    from ..io.export.json import json_text
    from ..io.export.matlab import matlab_code
    from ..io.formats.export import summary_row
    from ..io.loops import load_loops
    from ..simulation.realisation import (
        COORDINATES,
        TABLE2_REFERENCES,
        conditioning,
        discrete_controller,
        record_runs,
    )

    formats = tuple(dict.fromkeys([formats] if isinstance(formats, str) else formats or FORMATS))
    bad = [f for f in formats if f not in FORMATS]
    if bad:
        raise ParameterError("formats", f"expected one of {FORMATS}; found {bad[0]!r}")
    check_precision(precision)
    if coordinates not in COORDINATES:
        raise ParameterError("coordinates", f"expected one of {COORDINATES}; found "
                             f"{coordinates!r}")
    if discretisation is not None and discretisation not in ("tustin", "zoh"):
        raise ParameterError("discretisation", f"expected tustin or zoh; found "
                             f"{discretisation!r}")
    if seed is not None:
        seed = check_seed(seed)
    if verify and "c" not in formats:
        raise ParameterError("verify", f"expected formats with c (it compiles the C); found "
                             f"{list(formats)}")
    compiler = None
    if verify:
        from ..io.export.verify import find_compiler

        compiler = find_compiler()
        if compiler is None:
            raise AnalysisError("expected a C compiler for --verify ($CC, cc, gcc or clang); "
                                "found none on PATH")
    exp = _experiment(experiment, sample_rate_hz, discretisation)
    refs = tuple(dict.fromkeys(references)) if references else TABLE2_REFERENCES
    loaded = load_loops(PAPER_SPECS if specs is None else specs, plant, resolve_kp=resolve_kp)
    for name, c, _ in loaded:
        if name.casefold() in {f.casefold() for f in TOP_FILES}:
            raise SpecError(f"expected a name whose folder differs from the export's own files "
                            f"{list(TOP_FILES)}; found {c.name!r}", file=c.source,
                            key_path="name")
    prefixes = [identifier(c.name) for _, c, _ in loaded]
    dupes = sorted({p for p in prefixes if prefixes.count(p) > 1})
    if dupes:
        raise SpecError(f"expected controller names giving distinct identifiers; found {dupes} "
                        "more than once", key_path="name")

    if verify or precision == "single":
        _check_run_lengths(exp, refs, sample_rate_hz is not None, len(loaded))
    opts = exp.options
    loop_options = dict(anti_windup=opts.anti_windup, tracking_time=opts.tracking_time,
                        blocks_reset=opts.saturation_blocks_reset)
    warnings: list[str] = []
    jobs = []
    for (name, c, the_plant), prefix in zip(loaded, prefixes, strict=True):
        system, choice = c.compile_with_kp(the_plant)
        kp = choice.value
        warnings.extend(_rate_warnings(c, exp, sample_rate_hz is not None))
        try:
            ctrl = discrete_controller(system, exp.sample_time, exp.discretisation,
                                       exp.options.saturation, c.name, coordinates, kp,
                                       c.source, **loop_options)
        except SpecError as err:  # anti-windup without an integrator: the experiment's key
            raise err.located(file=exp.source) from None
        _check_update(ctrl, exp, sample_rate_hz is not None)
        units = {} if the_plant is None else dict(
            output_unit=the_plant.output_unit, output_scale=the_plant.output_scale,
            input_unit=the_plant.input_unit)
        prov = Provenance(c.name, c.source, the_plant.name if the_plant else None, exp.source,
                          **units, kp_source=choice.source)
        runs = None
        model = the_plant is not None and the_plant.system is not None
        if (verify or precision == "single") and not model:
            if verify:
                raise SpecError("expected a model plant for --verify (it runs the loop); found "
                                + ("a measured FRF" if the_plant else "none"), file=c.source,
                                key_path="plant")
            warnings.append(f"{c.name}: " + ("the plant is a measured FRF" if the_plant
                                             else "no plant")
                            + ", so the single-precision error bound was not measured (give a "
                            "model plant with --plant)")
        elif verify or precision == "single":
            try:
                runs = record_runs(system, the_plant, exp, refs, seed)
            except SpecError as err:
                raise _feedforward_error(err, exp, the_plant, plant is not None) from None
            for run in runs:
                if run.diverged_at_s is not None:
                    warnings.append(f"{c.name}: the loop diverged at t = "
                                    f"{run.diverged_at_s:.6g} s on reference {run.reference}; "
                                    f"its {run.samples} samples up to there are used")
        jobs.append((name, prefix, ctrl, prov, runs))

    exports = []
    for name, prefix, ctrl, prov, runs in jobs:
        rep = None
        if precision == "single" and runs is not None:
            rep = conditioning(ctrl.continuous, ctrl.sample_time, ctrl.discretisation, runs,
                               coordinates, ctrl.saturation, loop_options=loop_options)
            warnings.extend(_conditioning_warnings(ctrl.name, coordinates, rep))
        files, code = {}, None
        if "c" in formats:
            code = c_code(ctrl, precision, prefix, prov)
            files[code.header_name] = code.header
            files[code.source_name] = code.source
        if "json" in formats:
            files[f"{prefix}.json"] = json_text(ctrl, precision, prefix, prov)
        if "matlab" in formats:
            fname, body = matlab_code(ctrl, precision, prefix, prov)
            files[fname] = body
        v = None
        if verify:
            from ..io.export.verify import verify as verify_code

            v = verify_code(ctrl, code, runs, compiler=compiler)
            if not v.passed:
                raise AnalysisError(f"{ctrl.name}: {v.failure()}")
        exports.append(ControllerExport(
            name, prefix, ctrl, prov, files, code, runs, rep, v,
            summary_row(ctrl, prefix, precision, kp=prov.kp_per_output_unit(ctrl),
                        kp_unit=prov.kp_unit, conditioning=rep,
                        verification=v, kp_source=prov.kp_source)))
    return ExportResult(tuple(exports), precision, coordinates, exp.discretisation,
                        1.0 / exp.sample_time, formats, bool(verify), warnings=warnings)


def _rate_warnings(c, exp, overridden: bool) -> list[str]:
    """A sentence when the sample rate puts Nyquist at or below the controller's crossover."""
    rate = 1.0 / exp.sample_time
    where = "--sample-rate" if overridden else f"sample_rate_hz of {exp.source}"
    out = []
    if c.crossover_hz is not None and rate / 2 <= c.crossover_hz:
        out.append(f"{c.name}: the sample rate {rate:g} Hz ({where}) puts the Nyquist "
                   f"frequency {rate / 2:g} Hz at or below the {c.crossover_hz:g} Hz crossover: "
                   "the sampled loop cannot hold that bandwidth (a sampled loop needs about "
                   f"{20 * c.crossover_hz:g} Hz or more)")
    return out


def _feedforward_error(err: SpecError, exp, plant, overridden: bool) -> SpecError:
    """A feedforward problem of the experiment for this plant, with the file and what to do
    (the message of :mod:`cloc_cli.simulation.feedforward` names neither)."""
    if not (err.key_path or "").startswith("feedforward"):
        return err.located(file=exp.source)
    source = "--plant" if overridden else "the controller spec's plant:"
    return SpecError(f"{err.detail}, for the plant {plant.name} ({source}): the experiment's "
                     "feedforward does not fit this plant; add poles to feedforward.poles_hz "
                     "(one more than the plant's relative degree, above the crossover), set "
                     "feedforward.type: none, or give an experiment for this plant with "
                     "--experiment", file=exp.source, key_path=err.key_path)


def _check_update(ctrl, exp, overridden: bool) -> None:
    """Refuse a sample time so short that the discrete update rounds to the identity: a pole
    ``lambda != 0`` of the controller with ``|lambda| T`` below 16 units of double precision's
    roundoff (``z = 1 + lambda T`` rounds to 1, so that state would not move)."""
    import numpy as np

    A = ctrl.continuous.A
    if not A.size:
        return
    lam = np.abs(np.linalg.eigvals(A))
    nonzero = lam > 1e-9 * lam.max() if lam.max() > 0 else lam > 0
    if np.any(nonzero):
        slowest = float(lam[nonzero].min())
        step = slowest * ctrl.sample_time
        if step < 16 * np.finfo(float).eps:
            raise _rate_error(f"expected a sample rate at which the controller's update differs "
                              f"from the identity; found its pole at "
                              f"{slowest / (2 * np.pi):.3g} Hz moving by {step:.2g} per sample "
                              f"at {ctrl.sample_rate_hz:g} Hz, below double precision (PHI "
                              "rounds to I): lower the sample rate", exp, overridden)


def _rate_error(message: str, exp, overridden: bool) -> Exception:
    """The error for a sample rate: of ``--sample-rate`` or of the experiment spec's key."""
    if overridden:
        return ParameterError("sample_rate_hz", message)
    return SpecError(message, file=exp.source, key_path="sample_rate_hz")


def _check_run_lengths(exp, refs, overridden: bool, controllers: int = 1) -> None:
    """Refuse, before simulating, runs shorter than 2 samples or longer than the bounds
    (:data:`MAX_RUN_SAMPLES`, :data:`MAX_RECORD_BYTES`), with the estimate."""
    from ..simulation.experiment import build_reference

    missing = [k for k in refs if k not in exp.references]
    if missing:
        raise SpecError(f"expected references {list(refs)}; found {sorted(exp.references)}",
                        file=exp.source)
    T = exp.sample_time
    coarse_T = max(T, 1e-4)  # sample each reference at most at 10 kHz to measure its length
    coarse = dataclasses.replace(exp, sample_time=coarse_T)
    lengths = {}
    for key in refs:
        try:
            n = build_reference(coarse, key).t.size
        except SpecError:  # shorter than 2 coarse samples
            n = 1
        lengths[key] = n * coarse_T / T
    rate = 1.0 / T
    short = [k for k, n in lengths.items() if n < 2 - 1e-9]
    if short:
        raise _rate_error(f"expected at least 2 samples per run; found run {short[0]!r} of "
                          f"{lengths[short[0]] * T:.3g} s at {rate:g} Hz "
                          f"({lengths[short[0]]:.3g} samples): raise the sample rate", exp,
                          overridden)
    longest = max(lengths, key=lengths.get)
    total = sum(lengths.values())
    need = BYTES_PER_SAMPLE * lengths[longest] + BYTES_KEPT * total * controllers
    if lengths[longest] > MAX_RUN_SAMPLES or need > MAX_RECORD_BYTES:
        raise _rate_error(f"expected runs within {MAX_RUN_SAMPLES:.0e} samples and "
                          f"{MAX_RECORD_BYTES / 1024**3:g} GiB; found {total:.3g} samples "
                          f"over {len(lengths)} runs at {rate:g} Hz (run {longest!r}: "
                          f"{lengths[longest]:.3g}) for {controllers} controllers, about "
                          f"{need / 1024**3:.3g} GiB and "
                          f"{total * controllers * SECONDS_PER_SAMPLE:.0f} s: lower the sample "
                          "rate or pick shorter runs (--reference step)", exp, overridden)


def _conditioning_warnings(name: str, coordinates: str, rep) -> list[str]:
    mine = rep.errors[coordinates]
    alt = rep.errors[rep.better] if rep.better is not None else None
    if rep.badly_conditioned:
        advice = (f"--coordinates {rep.better} bounds it at {alt.max_abs:.3g} "
                  f"({mine.max_abs / alt.max_abs:.2g}x smaller)" if alt is not None
                  else "no other coordinates do better")
        return [f"{name}: badly conditioned in single precision ({coordinates} coordinates: "
                f"the output's terms reach {mine.cancellation:.3g}x the output); {advice}"]
    if alt is not None:
        return [f"{name}: --coordinates {rep.better} has a smaller single-precision error "
                f"({alt.max_abs:.3g} against {mine.max_abs:.3g})"]
    return []
