"""One controller on one reference: feedforward, simulation, metrics."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import SpecError
from ..model.closedloop import close_loop
from ..model.plant import Plant
from ..model.system import ResetSystem
from .discrete import DiscreteLoop, discretise_loop
from .experiment import Experiment, ReferenceSignal, run_options, sensor_noise
from .feedforward import exact_feedforward, filtered_feedforward, plant_key
from .loop import SimulationResult, simulate


def feedforward_signal(plant: Plant, experiment: Experiment, ref: ReferenceSignal) -> np.ndarray:
    """Feedforward command at the samples, shape (K,) (zeros when off for this run)."""
    spec = experiment.feedforward
    if not ref.feedforward or spec.type == "none":
        return np.zeros(ref.t.size)
    if spec.type == "exact_inverse":
        if not np.all(np.isfinite(ref.derivatives)):
            raise SpecError(f"expected a reference with analytic derivatives for exact_inverse "
                            f"feedforward; found reference {ref.name!r} given by samples: use "
                            "feedforward type filtered_inverse", file=experiment.source,
                            key_path="feedforward.type")
        return exact_feedforward(plant, ref.derivatives)
    return filtered_feedforward(plant, spec.poles_hz, ref.r, experiment.sample_time)


def cached_feedforward(cache: dict, plant: Plant, experiment: Experiment, refs: dict,
                       key: str) -> np.ndarray:
    """:func:`feedforward_signal` of reference ``refs[key]``, kept in ``cache`` by (model,
    reference) (Table II's runs and a campaign's workers share it)."""
    ff_key = (plant_key(plant), key)
    if ff_key not in cache:
        cache[ff_key] = feedforward_signal(plant, experiment, refs[key])
    return cache[ff_key]


# --------------------------------------------------------------------------------------------
# runs and metrics


@dataclass(frozen=True)
class RunMetrics:
    """Metrics of one run over the window ``[window_start, end]``.

    Errors in nm (``rms_error_nm`` / ``max_error_nm`` are None when the run diverged). Command
    metrics in the plant's input units, over the window samples simulated (up to the divergence
    for a diverged run): ``peak_u`` is the largest demanded ``|u|`` (before the saturation),
    ``rms_u`` the RMS of the applied command, ``saturated_fraction`` the fraction of samples
    whose command was clipped, ``peak_slew_per_us`` the largest ``|u[k] - u[k-1]| / T`` of the
    applied command per microsecond. ``status`` is ``ok``, ``saturated`` (completed, but the
    command was clipped at least once) or ``diverged``. ``never_left_start``: the reference
    moves but the error equals it throughout the window (the encoder never saw the plant move).
    """

    name: str
    reference: str
    rms_error_nm: float | None
    max_error_nm: float | None
    resets: int
    window_start_s: float
    status: str
    diverged_at_s: float | None
    base_linear_stable: bool
    discrete_spectral_radius: float
    peak_u: float | None = None
    rms_u: float | None = None
    saturated_fraction: float | None = None
    peak_slew_per_us: float | None = None
    never_left_start: bool = False
    diverged_by: str | None = None
    divergence_value: float | None = None
    divergence_bound: float | None = None
    nonfinite_inputs: int = 0
    error_scale: float | None = None
    command_scale: float | None = None

    def divergence_text(self) -> str:
        """What exceeded which bound, in words (empty for a run that did not diverge)."""
        if self.status != "diverged":
            return ""
        by, v, b = self.diverged_by, self.divergence_value, self.divergence_bound
        if by == "error":
            scale = (f" ({b / self.error_scale:.3g} x the error scale {self.error_scale:.3g} m)"
                     if self.error_scale else "")
            return f"|r - y_q| = {v:.4g} m exceeded its bound {b:.4g} m{scale}"
        if by == "command":
            scale = (f" ({b / self.command_scale:.3g} x the command scale "
                     f"{self.command_scale:.4g})" if self.command_scale else "")
            return f"the feedback command |u_fb| = {v:.4g} exceeded its bound {b:.4g}{scale}"
        return (f"the loop state reached {v:.4g} in reachability coordinates (1 = what inputs "
                f"within their scales can reach over the run), beyond the bound {b:.4g}")

    def row(self) -> dict:
        return {"name": self.name, "reference": self.reference,
                "rms_error_nm": self.rms_error_nm, "max_error_nm": self.max_error_nm,
                "resets": self.resets, "window_start_s": self.window_start_s,
                "status": self.status, "diverged_at_s": self.diverged_at_s,
                "base_linear_stable": self.base_linear_stable,
                "discrete_base_spectral_radius": self.discrete_spectral_radius,
                "peak_u": self.peak_u, "rms_u": self.rms_u,
                "saturated_fraction": self.saturated_fraction,
                "peak_slew_per_us": self.peak_slew_per_us,
                "never_left_start": self.never_left_start, "diverged_by": self.diverged_by,
                "divergence_value": self.divergence_value,
                "divergence_bound": self.divergence_bound,
                "nonfinite_inputs": self.nonfinite_inputs}


METRIC_COLUMNS = ("name", "reference", "rms_error_nm", "max_error_nm", "resets",
                  "window_start_s", "status", "diverged_at_s", "base_linear_stable",
                  "discrete_base_spectral_radius", "peak_u", "rms_u", "saturated_fraction",
                  "peak_slew_per_us", "never_left_start", "diverged_by", "divergence_value",
                  "divergence_bound", "nonfinite_inputs")
#: the columns metrics.csv had before the command metrics (a run without saturation on the model
#: reproduces them byte for byte)
LEGACY_METRIC_COLUMNS = METRIC_COLUMNS[:10]
TIMESERIES_COLUMNS = ("t", "r", "y", "y_measured", "e", "u", "reset")
#: with saturation, the demanded command is written too
SATURATED_TIMESERIES_COLUMNS = TIMESERIES_COLUMNS + ("u_demand",)


@dataclass(frozen=True)
class RunResult:
    """One controller on one reference."""

    name: str
    label: str
    reference: ReferenceSignal
    result: SimulationResult
    metrics: RunMetrics


def run_controller(name: str, controller: ResetSystem, plant: Plant, experiment: Experiment,
                   ref: ReferenceSignal, seed: int | None = None, label: str | None = None,
                   u_ff: np.ndarray | None = None, model: Plant | None = None,
                   loop: DiscreteLoop | None = None,
                   disturbance_only: str | None = None) -> RunResult:
    """Simulate ``controller`` on ``plant`` for reference ``ref``.

    Parameters
    ----------
    name : str
        File-safe name (e.g. the spec's file stem).
    controller : ResetSystem
        Compiled controller (designed on ``model``).
    plant : Plant
        The plant simulated (the truth).
    experiment : Experiment
    ref : ReferenceSignal
        From :func:`build_reference`.
    seed : int, optional
        Noise seed (default: the experiment's).
    label : str, optional
        Display name (default ``name``).
    u_ff : ndarray, shape (K,), optional
        Precomputed :func:`feedforward_signal` (computed from ``model`` when omitted).
    model : Plant, optional
        The model the feedforward inverts (default: ``plant``, i.e. truth = model).
    loop : LoopAnalysis, optional
        Precomputed :func:`analyse_loop` of ``plant``, ``controller`` and ``experiment`` (the
        same for every reference of a controller).
    disturbance_only : str, optional
        Only this source of the experiment's disturbances (error budgets).
    """
    seed = experiment.seed if seed is None else int(seed)
    if loop is None:
        loop = analyse_loop(plant, controller, experiment)
    if u_ff is None:
        u_ff = feedforward_signal(model if model is not None else plant, experiment, ref)
    K = ref.t.size
    noise = sensor_noise(experiment, K, seed) if ref.sensor_noise else np.zeros(K)
    options = run_options(experiment, loop.discrete, ref, u_ff)
    dist = None
    if ref.disturbance and experiment.disturbance is not None:
        from .disturbance import disturbance_signal

        dist = disturbance_signal(experiment.disturbance, plant, K, experiment.sample_time,
                                  seed, only=disturbance_only)
    result = simulate(loop.discrete, ref.r, u_ff, noise, options, dist)
    # CSVs carry the display name (as every command's do); ``name`` is for file names only
    metrics = compute_metrics(label or name, ref, result, loop.base_linear_stable,
                              loop.spectral_radius, options)
    return RunResult(name, label or name, ref, result, metrics)


@dataclass(frozen=True)
class LoopAnalysis:
    """A controller and a plant at an experiment's sample rate: the discrete loop and whether
    its base linear loop is stable (continuous: ``base_linear_stable``; discrete:
    ``spectral_radius`` < 1)."""

    discrete: DiscreteLoop
    base_linear_stable: bool
    spectral_radius: float


def analyse_loop(plant: Plant, controller: ResetSystem, experiment: Experiment) -> LoopAnalysis:
    """Discretise ``plant`` and ``controller`` for ``experiment`` (once per controller)."""
    loop = discretise_loop(plant, controller, experiment.sample_time, experiment.delay,
                           experiment.discretisation)
    return LoopAnalysis(loop, close_loop(plant, controller).base_linear_stable,
                        loop.base_linear_spectral_radius())


def command_metrics(result: SimulationResult, mask: np.ndarray) -> dict:
    """``peak_u``, ``rms_u``, ``saturated_fraction``, ``peak_slew_per_us`` over ``mask``."""
    if not np.any(mask):
        return {"peak_u": None, "rms_u": None, "saturated_fraction": None,
                "peak_slew_per_us": None}
    u = result.u
    v = result.u_demand if result.u_demand is not None else u
    dt = float(result.t[1] - result.t[0]) if result.t.size > 1 else 1.0
    slew = np.abs(np.diff(u, prepend=0.0)) / dt  # the command starts from rest (0)
    return {"peak_u": float(np.max(np.abs(v[mask]))),
            "rms_u": float(np.sqrt(np.mean(u[mask] ** 2))),
            "saturated_fraction": float(np.mean(result.clipped[mask])),
            "peak_slew_per_us": float(np.max(slew[mask]) * 1e-6)}


def compute_metrics(name: str, ref: ReferenceSignal, result: SimulationResult,
                    base_linear_stable: bool, spectral_radius: float,
                    options=None) -> RunMetrics:
    """RMS and max |e| (nm), reset count and command metrics over ``t >= ref.window_start``;
    ``options`` (the run's :class:`LoopOptions`) gives the scales divergence was judged on."""
    mask = result.t >= ref.window_start - 1e-12
    cmd = command_metrics(result, mask)
    scales = dict(nonfinite_inputs=result.nonfinite_inputs,
                  error_scale=None if options is None else options.error_scale,
                  command_scale=None if options is None else options.command_scale)
    if result.diverged:
        return RunMetrics(name, ref.name, None, None, int(result.reset.sum()), ref.window_start,
                          "diverged", result.diverged_at, base_linear_stable, spectral_radius,
                          **cmd, diverged_by=result.diverged_by,
                          divergence_value=result.diverged_value,
                          divergence_bound=result.diverged_bound, **scales)
    e = result.e[mask]
    r = result.r[mask]
    never = bool(np.any(r != 0) and np.array_equal(e, r))
    status = "saturated" if bool(np.any(result.clipped)) else "ok"
    return RunMetrics(name, ref.name, float(np.sqrt(np.mean(e**2)) * 1e9),
                      float(np.max(np.abs(e)) * 1e9), int(result.reset[mask].sum()),
                      ref.window_start, status, None, base_linear_stable, spectral_radius,
                      **cmd, never_left_start=never, **scales)


@dataclass(frozen=True)
class ReferenceDemand:
    """What a reference asks of the actuator on a model plant (plant input units).

    Attributes
    ----------
    at_rest : float
        ``|u|`` that holds the largest ``|r|`` of the run at rest (``|r| / |G(0)|``; 0 for a
        plant with a free integrator).
    peak : float or None
        Peak ``|u|`` of the filtered model inverse along the reference (None when the model
        cannot be inverted).
    limit : float or None
        ``min(|u_min|, |u_max|)`` of the experiment's saturation on the side the demand needs
        (None without saturation).
    """

    at_rest: float
    peak: float | None
    limit: float | None

    @property
    def infeasible(self) -> bool:
        if self.limit is None:
            return False
        return self.at_rest > self.limit or (self.peak is not None and self.peak > self.limit)


def reference_demand(model: Plant, experiment: Experiment, ref: ReferenceSignal
                     ) -> ReferenceDemand:
    """The command the reference needs on ``model`` (the design model) against the
    experiment's actuator limits: at rest, and along the move (the filtered inverse with the
    experiment's feedforward poles, whether or not the run uses feedforward)."""
    s = model.system
    r_peak = float(np.max(np.abs(ref.r))) if ref.r.size else 0.0
    try:
        g0 = float(-(s.C @ np.linalg.solve(s.A, s.B)))
    except np.linalg.LinAlgError:
        g0 = float("inf")
    at_rest = r_peak / abs(g0) if g0 != 0 and np.isfinite(g0) else 0.0
    try:
        u = filtered_feedforward(model, experiment.feedforward.poles_hz, ref.r,
                                 experiment.sample_time)
        peak = float(np.max(np.abs(u))) if np.all(np.isfinite(u)) else None
    except Exception:  # noqa: BLE001 - a model that cannot be inverted gives no peak
        peak = None
    sat = experiment.options.saturation
    limit = None if sat is None else float(min(abs(sat[0]), abs(sat[1])))
    return ReferenceDemand(at_rest, peak, limit)
