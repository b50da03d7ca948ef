"""``cloc predict`` as one library function: :func:`predict` returns a :class:`PredictResult`.

Example
-------
>>> import cloc_cli
>>> res = cloc_cli.predict(["configs/controllers/cglp_pi.yaml"], freq=[5, 200])  # doctest: +SKIP
>>> res.rows()[0]["s1_mag"]                                                         # doctest: +SKIP
>>> res.save("results")                                                             # doctest: +SKIP
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import ParameterError, SpecError
from ._result import ArtifactMap, Result, csv, png

#: validation frequencies (Hz): 1 Hz .. 1 kHz, each a whole number of 10 kHz samples per
#: period or of periods per window (exact DFT in the sampled loops), crossover included
VALIDATION_FREQS_HZ = (1, 2, 5, 10, 20, 40, 50, 80, 100, 125, 150, 200, 250, 400, 500, 1000)
#: an exact orbit costs up to ~1 s (a thousand resets per period): bounded runs
MAX_FREQUENCIES = 2000
MAX_VALIDATION_FREQUENCIES = 200
#: the experiment spec of ``references=True`` by default
DEFAULT_EXPERIMENT = Path(__file__).resolve().parents[2] / "configs" / "experiments" / \
    "spyder.yaml"
_PAPER = ("pid", "cglp_pid", "cglp_pi", "cloc_pi_1", "cloc_pi_2")
#: the sampled loop run beside the stage's own rate, nearest the continuous loop (Hz)
NEAR_CONTINUOUS_RATE_HZ = 1e6


@dataclass(frozen=True)
class PredictedLoop:
    """One loop of a prediction: its file-safe name, controller, compiled system and plant,
    and the K_p it used (:func:`~cloc_cli.io.formats.kp.kp_cells`)."""

    file_name: str
    controller: object
    system: object
    plant: object
    kp: dict = field(default_factory=dict, compare=False)

    @property
    def name(self) -> str:
        return self.controller.name


@dataclass(repr=False)
class PredictResult(Result):
    """Result of :func:`predict`.

    Attributes
    ----------
    loops : list of PredictedLoop
    harmonics : tuple of int
        Error harmonics reported.
    predictions : list of SteadyStatePrediction
        One per loop (:mod:`cloc_cli.steady.prediction`), on the grid.
    validations : list of Validation
        One per loop with ``validate=True`` (else empty).
    reference_rows : list of dict
        Rows of ``references.csv`` with ``references=True`` (else empty).
    sample_rates : tuple of float
        Rates (Hz) of the sampled loops of the validation and the references (their columns).
    """

    command = "predict"
    main_table = "summary.csv"
    loops: list = field(default_factory=list)
    harmonics: tuple = (1, 3, 5)
    predictions: list = field(default_factory=list)
    validations: list = field(default_factory=list)
    reference_rows: list = field(default_factory=list)
    sample_rates: tuple = (1e4, NEAR_CONTINUOUS_RATE_HZ)

    def summary_rows(self) -> list[dict]:
        from ..io.formats.kp import add_kp
        from ..io.formats.predict import summary_row

        vals = self.validations or [None] * len(self.loops)
        return add_kp([summary_row(lp.name, pr, lp.plant.name, v)
                       for lp, pr, v in zip(self.loops, self.predictions, vals, strict=True)],
                      [lp.kp for lp in self.loops])

    def kp_lines(self) -> list[str]:
        """One printed line per loop: the K_p it used and where it came from."""
        from ..io.formats.kp import kp_lines

        return kp_lines((lp.name, lp.kp) for lp in self.loops if lp.kp)

    def artifacts(self) -> ArtifactMap:
        from ..io.formats import predict as fmt
        from ..io.formats.kp import with_kp
        from ..plotting.predict import plot_prediction, plot_validation

        art = ArtifactMap("cloc predict")
        for lp, pr in zip(self.loops, self.predictions, strict=True):
            art[f"{lp.file_name}.csv"] = csv(fmt.prediction_columns(self.harmonics),
                                             fmt.prediction_rows(pr))
            art[f"resets_{lp.file_name}.csv"] = csv(fmt.RESET_COLUMNS, fmt.reset_rows(pr))
        art["summary.csv"] = csv(with_kp(fmt.SUMMARY_COLUMNS), self.summary_rows())
        if self.validations:
            art["validation.csv"] = csv(fmt.validation_columns(self.sample_rates),
                                        fmt.validation_rows(self.validations))
        if self.reference_rows:
            art["references.csv"] = csv(fmt.reference_columns(self.sample_rates),
                                        self.reference_rows)
            art["ordering.csv"] = csv(fmt.ORDERING_COLUMNS,
                                      fmt.ordering_rows(self.reference_rows, self.sample_rates))
        for lp, pr in zip(self.loops, self.predictions, strict=True):
            art[f"{lp.file_name}.png"] = png(lambda pr=pr, n=lp.name: plot_prediction(pr, n))
        art["overview.png"] = png(self.plot)
        if self.validations:
            art["validation.png"] = png(lambda: plot_validation(self.validations))
        return art

    def plot(self, ax=None):
        """All loops: peak error per unit and resets per period (``ax``: two Axes)."""
        from ..plotting.predict import plot_overview

        return plot_overview([(lp.name, pr) for lp, pr in
                              zip(self.loops, self.predictions, strict=True)], ax)

    def _repr_fields(self) -> str:
        n = self.predictions[0].omega.size if self.predictions else 0
        return (f"{len(self.loops)} loops x {n} frequencies"
                + (", validated" if self.validations else "")
                + (f", {len(self.reference_rows)} reference rows" if self.reference_rows else ""))


#: files of ``cloc predict`` that do not depend on a spec's name
FIXED_FILES = ("summary.csv", "validation.csv", "references.csv", "ordering.csv",
               "overview.png", "validation.png")


def _loop_files(file_name: str) -> tuple[str, ...]:
    """The files of one loop (see :meth:`PredictResult.artifacts`)."""
    return f"{file_name}.csv", f"resets_{file_name}.csv", f"{file_name}.png"


def _check_names(loops) -> None:
    """Refuse, before any work, loops whose files would collide (a spec named ``summary``, or
    two named ``x`` and ``resets_x``): one line naming the spec file and its ``name:``."""
    seen: dict[str, PredictedLoop | None] = {name.casefold(): None for name in FIXED_FILES}
    for lp in loops:
        for name in _loop_files(lp.file_name):
            other = seen.get(name.casefold(), False)
            if other is not False:
                whose = "a fixed output of cloc predict" if other is None else \
                    f"an output of the spec named {other.name!r}"
                raise SpecError(f"expected a name whose files ({lp.file_name}.csv, "
                                f"resets_{lp.file_name}.csv, {lp.file_name}.png) do not "
                                f"collide with other outputs; found {lp.name!r}, whose "
                                f"{name} is {whose}: rename one of them",
                                file=getattr(lp.controller, "source", None), key_path="name")
            seen[name.casefold()] = lp


def _load_loops(controllers, plant, resolve_kp: bool = False) -> list[PredictedLoop]:
    """Controllers as spec paths or :class:`~cloc_cli.model.controller.Controller` objects;
    ``plant`` (a path or Plant) overrides each one's own (``resolve_kp``: ``kp: auto``
    re-solved on it)."""
    from ..io.formats.kp import kp_cells
    from ..io.loops import load_loops

    if controllers is None:
        root = Path(__file__).resolve().parents[2] / "configs" / "controllers"
        controllers = [root / f"{n}.yaml" for n in _PAPER]
    if isinstance(controllers, str | Path) or not isinstance(controllers, Sequence):
        controllers = [controllers]
    loaded = load_loops(controllers, plant, need_plant=True, resolve_kp=resolve_kp,
                        argument="controllers")
    out = []
    for name, c, p in loaded:
        system, choice = c.compile_with_kp(p)
        out.append(PredictedLoop(name, c, system, p, kp_cells(choice, p)))
    return out


def _harmonics(harmonics) -> tuple[int, ...]:
    if isinstance(harmonics, str):
        try:
            harmonics = [int(t) for t in harmonics.split(",") if t.strip()]
        except ValueError:
            raise ParameterError("harmonics", f"expected comma-separated positive integers; "
                                 f"found {harmonics!r}") from None
    values = tuple(int(h) for h in np.atleast_1d(harmonics))
    if not values or any(v < 1 or v > 10_001 for v in values):
        raise ParameterError("harmonics", f"expected positive integers up to 10001; found "
                             f"{list(values)}")
    return tuple(dict.fromkeys(values))


def _omega(freq, fmin_hz, fmax_hz, points) -> np.ndarray:
    from ..analysis.bode import default_grid
    from ..model.df import check_frequencies

    if points > MAX_FREQUENCIES:
        raise ParameterError("points", f"expected at most {MAX_FREQUENCIES} points; found "
                             f"{points}")
    if freq is not None and np.size(freq) > MAX_FREQUENCIES:
        raise ParameterError("freq", f"expected at most {MAX_FREQUENCIES} frequencies; found "
                             f"{np.size(freq)}")
    grid = default_grid(fmin_hz, fmax_hz, points)
    if freq is None or np.size(freq) == 0:
        return grid
    try:
        return 2 * np.pi * check_frequencies(freq)
    except SpecError as err:
        raise ParameterError("freq", err.detail if hasattr(err, "detail") else str(err)) \
            from None


def _validation_omega(validate_freq) -> np.ndarray:
    from ..model.df import check_frequencies

    if validate_freq is not None and np.size(validate_freq) > MAX_VALIDATION_FREQUENCIES:
        raise ParameterError("validate_freq", f"expected at most {MAX_VALIDATION_FREQUENCIES} "
                             f"validation frequencies; found {np.size(validate_freq)}")
    freqs = VALIDATION_FREQS_HZ if validate_freq is None or np.size(validate_freq) == 0 \
        else validate_freq
    try:
        return 2 * np.pi * check_frequencies(freqs)
    except SpecError as err:
        raise ParameterError("validate_freq", err.detail if hasattr(err, "detail")
                             else str(err)) from None


def _no_progress(name: str, total: int) -> Callable[[], None]:
    return lambda: None


def predict(controllers=None, plant=None, *, freq=None, fmin_hz: float = 1.0,
            fmax_hz: float = 2000.0, points: int = 50, harmonics="1,3,5",
            method: str = "auto", input: str = "reference", max_harmonic: int = 99,
            validate: bool = False, validate_freq=None, references: bool = False,
            experiment=DEFAULT_EXPERIMENT, sample_rate_hz: float | None = None,
            workers: int = 1,
            progress: Callable[[str, int], Callable[[], None]] | None = None,
            resolve_kp: bool = False) -> PredictResult:
    """Closed-loop steady state per unit sinusoidal input of reset loops (``cloc predict``).

    Parameters
    ----------
    controllers : sequence of path or Controller, optional
        Controller specs or objects (default: the five paper controllers).
    plant : path or Plant, optional
        Overrides each controller's own plant (``--plant``).
    resolve_kp : bool
        Re-solve ``kp: auto`` on ``plant`` (``--resolve-kp``); by default each controller
        keeps the K_p solved on its spec's own plant (``kp``, ``kp_unit``, ``kp_source`` in
        summary.csv).
    freq : sequence of float, optional
        Input frequencies (Hz); replace the grid (``--freq``).
    fmin_hz, fmax_hz, points
        Log grid (Hz) when ``freq`` is not given.
    harmonics : str or sequence of int
        Error harmonics reported (``"1,3,5"``).
    method : {"auto", "exact", "hosisf"}
    input : {"reference", "disturbance"}
        Where the sinusoid enters.
    max_harmonic : int
        Highest odd harmonic of the HOSISF reconstruction (1..10001).
    validate : bool
        Also compare both paths with the exact simulation to steady state and with the sampled
        loop of ``cloc simulate`` (at ``sample_rate_hz`` and 1 MHz) at ``validate_freq``
        (``validation.csv``).
    validate_freq : sequence of float, optional
        Validation frequencies (Hz; default :data:`VALIDATION_FREQS_HZ`).
    references : bool
        Also estimate the error on the experiment's scans repeated (``references.csv``,
        ``ordering.csv``).
    experiment : path
        Experiment spec of ``references`` (and of the default ``sample_rate_hz``).
    sample_rate_hz : float, optional
        The stage's sample rate (Hz) of the sampled loops of ``validate`` and ``references``,
        run beside a 1 MHz loop nearest the continuous one; their columns are named by the
        rate (``simulate_8khz``, ``simulate_1mhz``). Default: the experiment's
        ``sample_rate_hz`` (10 kHz for the paper's).
    workers : int
        Local processes (frequencies are independent; results do not depend on the count).
    progress : callable, optional
        ``progress(stage, total)`` returns a function called once per finished item.

    Returns
    -------
    PredictResult
    """
    from ..arguments import check_workers
    from ..steady.hosisf import INPUTS
    from ..steady.prediction import METHODS, predict_steady_state
    from ..steady.validation import validate_steady_state

    if method not in METHODS:
        raise ParameterError("method", f"expected one of {', '.join(METHODS)}; found "
                             f"{method!r}")
    if input not in INPUTS:
        raise ParameterError("input", f"expected one of {', '.join(INPUTS)}; found {input!r}")
    if not 1 <= max_harmonic <= 10_001:
        raise ParameterError("max_harmonic", f"expected 1 <= max harmonic <= 10001; found "
                             f"{max_harmonic}")
    workers = check_workers(workers)
    orders = _harmonics(harmonics)
    omega = _omega(freq, fmin_hz, fmax_hz, points)
    v_omega = _validation_omega(validate_freq) if validate else None
    progress = progress or _no_progress
    loops = _load_loops(controllers, plant, resolve_kp)
    _check_names(loops)
    _check_hosisf_work(loops, omega, v_omega, orders, max_harmonic)
    _check_frf_range(loops, omega, "freq" if freq is not None and np.size(freq) else
                     "fmin_hz/fmax_hz")
    if validate and any(not lp.plant.is_model for lp in loops):
        raise ParameterError("validate", "expected model plants for the validation (the exact "
                             "simulation); found a measured FRF")
    exp = scans = None
    rates = (1e4, NEAR_CONTINUOUS_RATE_HZ)
    if validate or references:
        from ..arguments import check_sample_rate
        from ..io.specs import load_experiment

        if references or sample_rate_hz is None:
            exp = load_experiment(experiment)
        if sample_rate_hz is not None:
            fs = check_sample_rate(sample_rate_hz, maximum=NEAR_CONTINUOUS_RATE_HZ)
        elif 1 / exp.sample_time > NEAR_CONTINUOUS_RATE_HZ:
            raise SpecError(f"expected a sample rate of at most {NEAR_CONTINUOUS_RATE_HZ:g} Hz "
                            f"for the sampled loops of cloc predict (or give --sample-rate); "
                            f"found {1 / exp.sample_time:g}", file=str(experiment),
                            key_path="sample_rate_hz")
        else:
            fs = float(f"{1 / exp.sample_time:.12g}")  # the rate as written
        rates = tuple(dict.fromkeys((fs, NEAR_CONTINUOUS_RATE_HZ)))
    if references:
        scans = [k for k in ("1", "2", "3") if k in exp.references]
        if not scans or any(not lp.plant.is_model for lp in loops):
            raise SpecError("expected scan references 1, 2, 3 and model plants for "
                            "--references", file=str(experiment), key_path="references")
    if method != "hosisf":  # bounded work per orbit, refused before any
        from ..model.closedloop import close_loop
        from ..steady.flow import check_orbit_work

        for lp in loops:
            if lp.plant.is_model:
                loop = close_loop(lp.plant, lp.system)
                check_orbit_work(loop, omega, name="freq", scale=1 / (2 * np.pi), unit="Hz")
                if validate:
                    check_orbit_work(loop, v_omega, name="validate_freq",
                                     scale=1 / (2 * np.pi), unit="Hz")
    total = sum(omega.size for lp in loops if lp.plant.is_model) if method != "hosisf" else 0
    step = progress("exact orbits", max(total, 1))
    preds = [predict_steady_state(lp.system, lp.plant, omega, orders, method, input,
                                  max_harmonic, progress=step, workers=workers)
             for lp in loops]
    vals = []
    if validate:
        vstep = progress("validation", v_omega.size * len(loops))
        v_orders = tuple(dict.fromkeys((1,) + orders))
        for lp in loops:
            vpred = predict_steady_state(lp.system, lp.plant, v_omega, v_orders, "auto", input,
                                         max_harmonic, workers=workers)
            vals.append(validate_steady_state(lp.name, lp.system, lp.plant, v_omega, vpred,
                                              sample_rates=rates, input=input,
                                              workers=workers, progress=vstep,
                                              harmonics=v_orders))
    ref_rows = _reference_rows(loops, exp, scans, rates, workers, progress) if references \
        else []
    result = PredictResult(loops=loops, harmonics=orders, predictions=preds, validations=vals,
                           reference_rows=ref_rows, sample_rates=rates)
    result.warnings.extend(_warnings(loops, preds, method))
    return result


def _check_frf_range(loops, omega, name: str) -> None:
    """Input frequencies outside a measured FRF plant's range: one line naming the option that
    gave them (``--freq``, or ``--fmin/--fmax``), before any work (the HOSISF's own check names
    its library argument ``omega``, an option cloc predict does not have)."""
    for lp in loops:
        if lp.plant.is_model:
            continue
        P = lp.plant.frequency_response(omega, outside="nan")
        if not np.all(np.isfinite(P)):
            lo, hi = lp.plant.omega_range
            raise ParameterError(name, f"expected input frequencies inside the measured FRF "
                                 f"range of plant {lp.plant.name!r}, {lo / 2 / np.pi:.6g}.."
                                 f"{hi / 2 / np.pi:.6g} Hz; found "
                                 f"{omega[~np.isfinite(P)][0] / 2 / np.pi:.6g} Hz")


def _check_hosisf_work(loops, omega, v_omega, orders, max_harmonic: int) -> None:
    """Refuse, before any work, a run whose HOSISF part (every loop, on the grid and the
    validation frequencies) is estimated above the HOSISF's time bound or bode's memory bound
    (:func:`cloc_cli.steady.hosisf.check_work`, :data:`cloc_cli.api.bode.MAX_RUN_BYTES`)."""
    from ..steady.hosisf import check_work
    from .bode import MAX_RUN_BYTES

    top = max(int(max_harmonic), max(orders) | 1)  # as predict_steady_state reconstructs
    n_freq = omega.size + (0 if v_omega is None else v_omega.size)
    check_work([lp.system.n_states for lp in loops], n_freq, top, max_bytes=MAX_RUN_BYTES,
               name="max_harmonic" if top == max_harmonic else "harmonics",
               advice="lower --max-harmonic (and --harmonics) or use fewer --points, --freq"
               + (" or --validate-freq" if v_omega is not None else ""))


def _warnings(loops, preds, method) -> list[str]:
    out = []
    for lp, pr in zip(loops, preds, strict=True):
        missing = int((pr.method == "").sum())
        if missing:
            out.append(f"{lp.name}: {missing} of {pr.omega.size} frequencies have no answer "
                       "(the exact orbit did not converge and the DF/HOSISF does not exist "
                       "there)")
        lost = int(np.sum((pr.method == "hosisf") & np.isin(pr.exact_status,
                                                             ("unstable", "no-convergence"))))
        if lost:
            out.append(f"{lp.name}: at {lost} of {pr.omega.size} frequencies the exact path "
                       "found no attracting steady state (the loop may diverge there; see "
                       "exact_status); the HOSISF rows there describe no steady state")
        if method == "auto" and not lp.plant.is_model:
            out.append(f"{lp.name}: plant {lp.plant.name!r} is a measured FRF: HOSISF only "
                       "(its two-resets assumption is not checked)")
    return out


def _reference_rows(loops, exp, scans, rates, workers: int, progress) -> list[dict]:
    """Estimates and sampled runs on the repeated scans, with cloc table2's RMS beside."""
    from ..io.formats.predict import reference_row
    from ..parallel import map_chunks
    from ..simulation.table2 import PAPER_TABLE2, TABLE2_COLUMNS, table2
    from ..steady.references import reference_task, scan_reference_cycle

    t2 = table2([(lp.file_name, lp.name, lp.system, lp.plant) for lp in loops], exp)
    refs = {key: scan_reference_cycle(key, exp.references[key]) for key in scans}
    tasks = []
    for key in scans:
        use_ff = exp.run_spec(key).feedforward and exp.feedforward.type != "none"
        for i, lp in enumerate(loops):
            tasks.append((key, i, lp.name, lp.system, lp.plant,
                          tuple(exp.feedforward.poles_hz) if use_ff else None))
    results = {}
    step = progress("references", len(tasks))
    for j, pred, sampled in map_chunks(reference_task, (tuple(tasks), refs, rates),
                                       range(len(tasks)), workers):
        results[j] = (pred, sampled)
        step()
    rows = []
    for j, (key, i, name, *_rest) in enumerate(tasks):
        pred, sampled = results[j]
        col = TABLE2_COLUMNS.index(f"ref{key}_rms_nm")
        paper = PAPER_TABLE2.get(name)
        rows.append(reference_row(pred, sampled, float(t2.simulated[i, col]),
                                  paper[col] if paper else None))
    return rows
