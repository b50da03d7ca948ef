"""One controller on one reference: feedforward, simulation, metrics."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model.closedloop import close_loop
from ..model.plant import Plant
from ..model.system import ResetSystem
from .discrete import DiscreteLoop, discretise_loop
from .experiment import Experiment, ReferenceSignal, sensor_noise
from .feedforward import exact_feedforward, filtered_feedforward
from .loop import SimulationResult, simulate


def feedforward_signal(plant: Plant, experiment: Experiment, ref: ReferenceSignal) -> np.ndarray:
    """Feedforward command at the samples, shape (K,) (zeros when off for this run)."""
    spec = experiment.feedforward
    if not ref.feedforward or spec.type == "none":
        return np.zeros(ref.t.size)
    if spec.type == "exact_inverse":
        return exact_feedforward(plant, ref.derivatives)
    return filtered_feedforward(plant, spec.poles_hz, ref.r, experiment.sample_time)


def _plant_key(plant: Plant) -> bytes:
    s = plant.system
    return b"" if s is None else b"|".join(np.ascontiguousarray(v).tobytes()
                                           for v in (s.A, s.B, s.C))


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
                "never_left_start": self.never_left_start}


METRIC_COLUMNS = ("name", "reference", "rms_error_nm", "max_error_nm", "resets",
                  "window_start_s", "status", "diverged_at_s", "base_linear_stable",
                  "discrete_base_spectral_radius", "peak_u", "rms_u", "saturated_fraction",
                  "peak_slew_per_us", "never_left_start")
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
                   loop: DiscreteLoop | None = None) -> RunResult:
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
    """
    seed = experiment.seed if seed is None else int(seed)
    if loop is None:
        loop = analyse_loop(plant, controller, experiment)
    if u_ff is None:
        u_ff = feedforward_signal(model if model is not None else plant, experiment, ref)
    K = ref.t.size
    noise = sensor_noise(experiment, K, seed) if ref.sensor_noise else np.zeros(K)
    result = simulate(loop.discrete, ref.r, u_ff, noise, experiment.options)
    # CSVs carry the display name (as every command's do); ``name`` is for file names only
    metrics = compute_metrics(label or name, ref, result, loop.base_linear_stable,
                              loop.spectral_radius)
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
                    base_linear_stable: bool, spectral_radius: float) -> RunMetrics:
    """RMS and max |e| (nm), reset count and command metrics over ``t >= ref.window_start``."""
    mask = result.t >= ref.window_start - 1e-12
    cmd = command_metrics(result, mask)
    if result.diverged:
        return RunMetrics(name, ref.name, None, None, int(result.reset.sum()), ref.window_start,
                          "diverged", result.diverged_at, base_linear_stable, spectral_radius,
                          **cmd)
    e = result.e[mask]
    r = result.r[mask]
    never = bool(np.any(r != 0) and np.array_equal(e, r))
    status = "saturated" if bool(np.any(result.clipped)) else "ok"
    return RunMetrics(name, ref.name, float(np.sqrt(np.mean(e**2)) * 1e9),
                      float(np.max(np.abs(e)) * 1e9), int(result.reset[mask].sum()),
                      ref.window_start, status, None, base_linear_stable, spectral_radius,
                      **cmd, never_left_start=never)
