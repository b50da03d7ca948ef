"""Recorded closed-loop runs (the simulation kernel) and the single-precision error of a
realisation over them: :func:`record_runs`, :func:`precision_error`, :func:`conditioning`."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...errors import ParameterError, SpecError
from ...model.plant import Plant
from ...model.system import ResetSystem
from .controller import COORDINATES, DiscreteController, discrete_controller
from .replay import replay

TABLE2_REFERENCES = ("1", "2", "3", "steady")


@dataclass(frozen=True)
class RecordedRun:
    """What the controller saw and did in one simulated closed-loop run, shape (K,) each.

    Attributes
    ----------
    reference : str
        Reference key.
    e : ndarray
        Controller error ``r - y_measured`` (m), noise included: the controller's input.
    u_ff : ndarray
        Feedforward command.
    u : ndarray
        Command of the simulation kernel (``u_fb + u_ff``, saturated).
    reset : ndarray of bool
        Kernel's reset flags.
    diverged_at_s : float or None
        The run stops at the divergence sample (still a valid controller output).
    """

    reference: str
    e: np.ndarray
    u_ff: np.ndarray
    u: np.ndarray
    reset: np.ndarray
    diverged_at_s: float | None = None

    @property
    def samples(self) -> int:
        return self.e.size


def record_runs(system: ResetSystem, plant: Plant, experiment, references=TABLE2_REFERENCES,
                seed: int | None = None) -> list[RecordedRun]:
    """Simulate ``system`` in the loop of ``experiment`` on each reference (the kernel).

    Parameters
    ----------
    system : ResetSystem
        Compiled controller.
    plant : Plant
        Model plant.
    experiment : Experiment
        Sample time, discretisation, sensor, saturation (:func:`load_experiment`).
    references : sequence of str
        Reference keys; default those of Table II (1, 2, 3, steady).
    seed : int, optional
        Sensor-noise seed (default: the experiment's).
    """
    from ..experiment import build_reference
    from ..runs import feedforward_signal, run_controller

    missing = [k for k in references if k not in experiment.references]
    if missing:
        raise SpecError(f"expected references {list(references)}; found "
                        f"{sorted(experiment.references)}", file=experiment.source)
    runs = []
    for key in references:
        ref = build_reference(experiment, key)
        u_ff = feedforward_signal(plant, experiment, ref)
        res = run_controller("export", system, plant, experiment, ref, seed, u_ff=u_ff).result
        K = res.t.size
        # the kernel's e = r[k] - (y_q + noise[k]) = r[k] - y_measured[k], the same operation
        runs.append(RecordedRun(key, res.r - res.y_measured, u_ff[:K].copy(), res.u, res.reset,
                                res.diverged_at))
    return runs


@dataclass(frozen=True)
class RunError:
    """Difference of a replay from the kernel's command over one run.

    Attributes
    ----------
    reference : str; samples, resets : int
    max_abs : float
        ``max |u - u_kernel|`` (command units).
    rms : float
    max_command : float
        ``max |u_fb|`` of the kernel run (the scale of ``relative``).
    relative : float
        ``max_abs / max_command``.
    reset_mismatches : int
        Samples where the replay's reset decision differs from the kernel's.
    """

    reference: str
    samples: int
    resets: int
    max_abs: float
    rms: float
    max_command: float
    relative: float
    reset_mismatches: int


@dataclass(frozen=True)
class PrecisionError:
    """A realisation in some precision against the double-precision kernel, over runs.

    Attributes
    ----------
    coordinates, precision : str
    runs : tuple of RunError
    cancellation : float
        ``max_k (|d e| + sum_i |c_i x_i|) / max_k |u_fb|`` of the double replay, over all runs:
        how much larger the output's terms are than the output (1 = no cancellation; single
        precision loses about ``log2`` of it in bits).
    """

    coordinates: str
    precision: str
    runs: tuple[RunError, ...]
    cancellation: float

    @property
    def max_abs(self) -> float:
        """The bound: largest ``|u - u_kernel|`` over all runs (command units)."""
        return max((r.max_abs for r in self.runs), default=0.0)

    @property
    def relative(self) -> float:
        """Largest per-run ``max |du| / max |u_fb|``."""
        return max((r.relative for r in self.runs), default=0.0)

    @property
    def reset_mismatches(self) -> int:
        return sum(r.reset_mismatches for r in self.runs)


def precision_error(ctrl: DiscreteController, runs: list[RecordedRun],
                    precision: str = "single") -> PrecisionError:
    """Replay ``ctrl`` in ``precision`` on recorded runs; compare with the kernel's command.

    The replay is open loop: the controller sees the recorded errors, so the difference is the
    realisation's arithmetic alone (in the loop it would also feed back through the plant).
    """
    rows = []
    peak_terms, peak_u = 0.0, 0.0
    for run in runs:
        rep = replay(ctrl, run.e, run.u_ff, precision)
        ref = replay(ctrl, run.e, run.u_ff, "double")
        du = rep.u.astype(float) - run.u
        scale = float(np.max(np.abs(ref.u_fb))) if run.samples else 0.0
        max_abs = float(np.max(np.abs(du))) if run.samples else 0.0
        rows.append(RunError(run.reference, run.samples, int(run.reset.sum()), max_abs,
                             float(np.sqrt(np.mean(du**2))) if run.samples else 0.0, scale,
                             max_abs / scale if scale > 0 else 0.0,
                             int(np.sum(rep.reset != run.reset))))
        if run.samples:
            peak_terms = max(peak_terms, float(np.max(ref.terms)))
            peak_u = max(peak_u, float(np.max(np.abs(ref.u_fb))))
    cancellation = peak_terms / peak_u if peak_u > 0 else 1.0
    return PrecisionError(ctrl.coordinates, precision, tuple(rows), cancellation)


#: output-sum cancellation above which a single-precision realisation is called badly
#: conditioned (4 = two of float32's 24 bits lost in the output sum alone)
CANCELLATION_WARNING = 4.0
#: an alternative realisation is offered when its error bound is at least this much smaller
IMPROVEMENT_FACTOR = 1.5


@dataclass(frozen=True)
class ConditioningReport:
    """Single-precision errors of every coordinate choice, and the advice.

    Attributes
    ----------
    errors : dict of str to PrecisionError
        Per coordinates (``"simulation"``, ``"cascade"``).
    chosen : str
        The coordinates being exported.
    badly_conditioned : bool
        ``errors[chosen].cancellation > CANCELLATION_WARNING``.
    better : str or None
        Coordinates whose bound is at least ``IMPROVEMENT_FACTOR`` smaller, if any.
    """

    errors: dict
    chosen: str
    badly_conditioned: bool
    better: str | None


def conditioning(system: ResetSystem, sample_time: float, discretisation: str,
                 runs: list[RecordedRun], chosen: str = "simulation",
                 saturation: tuple[float, float] | None = None,
                 precision: str = "single", loop_options: dict | None = None
                 ) -> ConditioningReport:
    """Compare the coordinate choices in ``precision`` over recorded runs.

    Parameters
    ----------
    system, sample_time, discretisation, saturation
        As for :func:`discrete_controller`.
    runs : list of RecordedRun
        From :func:`record_runs` (normally the Table II references).
    chosen : {"simulation", "cascade"}
    loop_options : dict, optional
        ``anti_windup``, ``tracking_time``, ``blocks_reset`` of :func:`discrete_controller`
        (a coordinate choice that cannot carry them is left out).
    """
    errors = {}
    for co in COORDINATES:
        try:
            ctrl = discrete_controller(system, sample_time, discretisation, saturation,
                                       coordinates=co, **(loop_options or {}))
        except ParameterError:
            if co == chosen:
                raise
            continue  # e.g. cascade coordinates cannot carry the anti-windup
        errors[co] = precision_error(ctrl, runs, precision)
    mine = errors[chosen]
    others = [co for co in errors if co != chosen]
    better = min(others, key=lambda co: errors[co].max_abs) if others else None
    ok = better is not None and errors[better].max_abs * IMPROVEMENT_FACTOR <= mine.max_abs
    return ConditioningReport(errors, chosen, mine.cancellation > CANCELLATION_WARNING,
                              better if ok else None)
