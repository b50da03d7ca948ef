"""``cloc stability`` as one library call: :func:`check_stability` returns a
:class:`StabilityResult` (one :class:`cloc_cli.stability.report.StabilityReport` per loop)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from ..arguments import check_sample_rate, check_seed, check_time_limit
from ..errors import ParameterError, SpecError
from ..io.formats import stability as fmt
from ._result import ArtifactMap, Result, csv, png

CONFIGS = Path(__file__).resolve().parents[2] / "configs"
#: the five paper controllers (default specs)
PAPER_SPECS = tuple(CONFIGS / "controllers" / f"{n}.yaml"
                    for n in ("pid", "cglp_pid", "cglp_pi", "cloc_pi_1", "cloc_pi_2"))
#: the testbed (surrogate stage, 0.2 samples of delay, +-10 V): default of the sampled loop
DEFAULT_EXPERIMENT = CONFIGS / "experiments" / "spyder.yaml"


@dataclass(repr=False)
class StabilityResult(Result):
    """Result of :func:`check_stability`.

    Attributes
    ----------
    reports : list of StabilityReport or SkippedLoop
        One per loop, in the order of the specs (a :class:`SkippedLoop` for a loop that could
        not be analysed, with the reason).
    names : list of str
        File-safe names of the loops (``<name>.png``).
    seed : int
    sampled : bool
        The sampled loops were analysed.
    """

    command = "stability"
    main_table = "summary.csv"

    reports: list = field(default_factory=list)
    names: list = field(default_factory=list)
    seed: int = 0
    sampled: bool = False
    kp: list = field(default_factory=list)

    def artifacts(self) -> ArtifactMap:
        from ..io.formats.kp import add_kp, with_kp
        from ..plotting.stability import plot_stability

        m = ArtifactMap("cloc stability")
        m["summary.csv"] = csv(with_kp(fmt.COLUMNS), add_kp(
            [fmt.summary_row(r, self.seed) for r in self.reports], self.kp))
        m["timing.csv"] = csv(fmt.TIMING_COLUMNS, [fmt.timing_row(r) for r in self.reports])
        for r, name in zip(self.reports, self.names, strict=True):
            if isinstance(r, SkippedLoop):
                continue          # nothing to draw; the row and a warning say why
            m[f"{name}.png"] = png(lambda r=r: plot_stability(r))
        return m

    def plot(self, ax=None, name: str | None = None):
        """The figure of one loop (``name``: its report name or file name; default the first).
        ``ax``: the axes :func:`cloc_cli.plotting.stability.plot_stability` takes."""
        from ..plotting.stability import plot_stability

        if not self.reports:
            raise ParameterError("name", "expected at least one loop; found none")
        report = next((r for r in self.reports if not isinstance(r, SkippedLoop)), None)
        if report is None:
            raise ParameterError("name", "expected an analysed loop; found only skipped ones")
        if name is not None:
            match = [r for r, n in zip(self.reports, self.names, strict=True)
                     if name in (r.name, n)]
            if not match:
                raise ParameterError("name", f"expected one of {[r.name for r in self.reports]};"
                                     f" found {name!r}")
            report = match[0]
        return plot_stability(report, axes=ax)

    def kp_lines(self) -> list[str]:
        """One printed line per loop: the K_p it used and where it came from."""
        from ..io.formats.kp import kp_lines

        return kp_lines(zip([r.name for r in self.reports], self.kp, strict=False))

    def verdicts(self) -> dict:
        """Loop name -> verdict."""
        return {r.name: r.verdict for r in self.reports}

    def _repr_fields(self) -> str:
        return ", ".join(f"{r.name}: {r.verdict}" for r in self.reports)


def _same_plant(a, b) -> bool:
    """The same plant spec (by file, else by name), as ``cloc simulate`` compares them."""
    if a.source and b.source:
        return Path(a.source).resolve() == Path(b.source).resolve()
    return a.name == b.name


def _load(specs, plant, resolve_kp: bool = False):
    """(file-safe name, Controller, Plant) per spec (paths or Controller objects)."""
    from ..io.loops import load_loops

    return load_loops(specs, plant, need_plant=True, resolve_kp=resolve_kp)


def _sampled_setup(experiment, sample_rate_hz, discretisation):
    """(sample time, delay, discretisation, truth plant or None, model, saturation)."""
    from ..io.specs import load_experiment

    if experiment is None:
        experiment = DEFAULT_EXPERIMENT
    exp = load_experiment(experiment) if isinstance(experiment, (str, Path)) else experiment
    T, delay, method = exp.sample_time, exp.delay, exp.discretisation
    if sample_rate_hz is not None:
        T = 1.0 / check_sample_rate(sample_rate_hz, maximum=1e9)
    if discretisation is not None:
        if discretisation not in ("tustin", "zoh"):
            raise ParameterError("discretisation", f"expected tustin or zoh; found "
                                 f"{discretisation!r}")
        method = discretisation
    truth = exp.truth if exp.truth is not None and exp.truth is not exp.model else None
    return T, delay, method, truth, exp.model, exp.options.saturation


def _sampled_plant(p, truth, model, sat):
    """(plant the sampled loop runs on, sentence on it): the experiment's truth plant when it
    stands for this loop's plant (the experiment's model), else the loop's own plant."""
    use_truth = truth is not None and (model is None or _same_plant(p, model))
    sim_plant = truth if use_truth else p
    notes = [f"on {sim_plant.name}"] if use_truth else []
    if truth is not None and not use_truth:
        notes.append(f"on the loop's own plant {p.name}: the experiment's truth plant "
                     f"{truth.name} stands for {model.name}, not for it")
    if sat is not None:
        notes.append(f"command limits [{sat[0]:g}, {sat[1]:g}] not modelled: the certificate "
                     "holds while the command stays inside them")
    return sim_plant, "; ".join(notes)


def check_stability(specs: Sequence | None = None, *, plant=None, seed: int = 0,
                    samples: int = 128, horizon_s: float | None = None, sampled: bool = False,
                    experiment=None, sample_rate_hz: float | None = None,
                    discretisation: str | None = None, sampled_runs: int = 48,
                    sampled_check_runs: int | None = None,
                    sampled_horizon_s: float | None = None, time_limit_s: float | None = None,
                    progress: Callable[[int, int, str], None] | None = None,
                    resolve_kp: bool = False) -> StabilityResult:
    """Stability verdict per loop (``cloc stability``): eigenvalues, H_beta (LMI and frequency
    domain), reset-interval condition, continuous reset-map LMI, simulations and, with
    ``sampled``, the certificate of the sampled loop ``cloc simulate`` runs. The verdict rule:
    :data:`cloc_cli.stability.report.VERDICT_RULE`.

    Parameters
    ----------
    specs : sequence of path or Controller, optional
        Controller specs (the command's arguments); default the five paper controllers.
    plant : path or Plant, optional
        Plant overriding the specs' own (``--plant``).
    resolve_kp : bool
        Re-solve ``kp: auto`` on ``plant`` (``--resolve-kp``); by default each controller
        keeps the K_p solved on its spec's own plant (``kp``, ``kp_unit``, ``kp_source`` in
        summary.csv).
    seed : int
        Seed of the random initial states and disturbance pulses (``--seed``).
    samples : int
        Continuous-time simulations per loop, 2 to 100000 (``--samples``).
    horizon_s : float, optional
        Length of the continuous-time simulations (s, ``--horizon``); default 25 slowest time
        constants of the loop.
    sampled : bool
        Also certify the sampled loop (``--sampled``); implied by ``experiment``,
        ``sample_rate_hz``, ``discretisation``, ``sampled_runs``/``sampled_check_runs``/
        ``sampled_horizon_s`` given and ``time_limit_s``.
    experiment : path or Experiment, optional
        Experiment of the sampled loop (sample rate, discretisation, delay, truth plant);
        default ``configs/experiments/spyder.yaml`` (``--experiment``).
    sample_rate_hz : float, optional
        Overrides the experiment's sample rate (Hz, ``--sample-rate``).
    discretisation : {"tustin", "zoh"}, optional
        Overrides the experiment's controller discretisation (``--discretisation``).
    sampled_runs : int
        Simulations of the sampled loop, 3 to 100000 (``--sampled-runs``): they set the tail
        length and are the sampled evidence.
    sampled_check_runs : int, optional
        Runs (another seed) along which a certificate's ``V`` is checked at every checkpoint
        (``--check-runs``); default the ``sampled_runs`` simulations themselves.
    sampled_horizon_s : float, optional
        Length of the sampled simulations (s, ``--sampled-horizon``); default 40 times the
        longest reset interval seen (0.2 s to 10 s at 10 kHz).
    time_limit_s : float, optional
        Wall-time budget of all sampled certificates together (s, ``--time-limit``): each
        solve gets what is left; a solve estimated at more than 3 times that is not attempted
        (the report says so).
    progress : callable, optional
        ``progress(done, total, message)``: after each loop (``done`` loops finished) and
        before each LMI solve (with the problem size and the estimated time).

    Returns
    -------
    StabilityResult
        ``warnings`` holds a sentence per loop skipped or not attempted.
    """
    import time

    from ..errors import AnalysisError
    from ..io.formats.kp import kp_cells
    from ..model.closedloop import close_loop
    from ..stability.report import analyse_stability
    from ..stability.sampled import sampled_loop

    seed = check_seed(seed)
    if not isinstance(samples, int) or not 2 <= samples <= 100_000:
        raise ParameterError("samples", f"expected 2 <= samples <= 100000; found {samples}")
    if not isinstance(sampled_runs, int) or not 3 <= sampled_runs <= 100_000:
        raise ParameterError("sampled_runs", "expected an integer from 3 to 100000; found "
                             f"{sampled_runs!r}")
    if sampled_check_runs is not None and (not isinstance(sampled_check_runs, int)
                                           or not 3 <= sampled_check_runs <= 100_000):
        raise ParameterError("sampled_check_runs", "expected an integer from 3 to 100000; "
                             f"found {sampled_check_runs!r}")
    horizon_s = check_time_limit(horizon_s, "horizon_s")
    sampled_horizon_s = check_time_limit(sampled_horizon_s, "sampled_horizon_s")
    time_limit_s = check_time_limit(time_limit_s)
    want_sampled = bool(sampled or experiment is not None or sample_rate_hz is not None
                        or discretisation is not None or sampled_runs != 48
                        or sampled_check_runs is not None or sampled_horizon_s is not None
                        or time_limit_s is not None)
    setup = _sampled_setup(experiment, sample_rate_hz, discretisation) if want_sampled else None
    loaded = _load(list(specs) if specs else list(PAPER_SPECS), plant, resolve_kp)
    warnings: list[str] = []
    loops, kp = [], []
    for name, c, p in loaded:
        compiled, choice = c.compile_with_kp(p)
        kp.append(kp_cells(choice, p))
        try:
            cl = close_loop(p, compiled)
        except SpecError as exc:
            # a measured FRF: nothing here can be computed without a model; skip this loop
            reason = (f"not analysed: stability needs a plant model (a transfer function or "
                      f"state space) and {p.name} is not one ({exc})")
            warnings.append(f"{c.name}: {reason}")
            loops.append((name, c.name, None, reason, ""))
            continue
        sl, where = None, ""
        if setup is not None:
            T, delay, method, truth, model, sat = setup
            sim_plant, where = _sampled_plant(p, truth, model, sat)
            try:
                sl = sampled_loop(sim_plant, compiled, T, delay=delay, discretisation=method,
                                  u_limits=sat)
            except (SpecError, AnalysisError) as exc:
                warnings.append(f"{c.name}: sampled loop not analysed: {exc}")
        loops.append((name, c.name, cl, sl, where))
    reports = []
    start = time.perf_counter()
    total = len(loops)
    for i, (_, name, cl, sl, where) in enumerate(loops):
        if cl is None:
            reports.append(SkippedLoop(name, sl))
            continue
        left = None
        if time_limit_s is not None:
            left = time_limit_s - (time.perf_counter() - start)

        def say(msg, i=i, name=name):
            if progress is not None:
                progress(i, total, f"{name}: {msg}")

        n_samples = None
        if sl is not None and sampled_horizon_s is not None:
            n_samples = max(10, int(round(sampled_horizon_s / sl.sample_time)))
        r = analyse_stability(cl, name=name, seed=seed, samples=samples, horizon=horizon_s,
                              sampled=sl, sampled_where=where, sampled_runs=sampled_runs,
                              sampled_check_runs=sampled_check_runs,
                              sampled_samples=n_samples,
                              time_limit_s=None if left is None else max(left, 1e-3),
                              progress=say)
        reports.append(r)
        cert = r.sampled.certificate if r.sampled is not None else None
        if cert is not None and cert.note.startswith(("not attempted", "time limit")):
            warnings.append(f"{name}: sampled certificate {cert.note}")
        if progress is not None:
            progress(i + 1, total, name)
    return StabilityResult(reports=reports, names=[n for n, _, _ in loaded], seed=seed,
                           sampled=want_sampled, warnings=warnings, kp=kp)


@dataclass(frozen=True)
class SkippedLoop:
    """A loop :func:`check_stability` could not analyse (e.g. a measured-FRF plant)."""

    name: str
    reason: str
