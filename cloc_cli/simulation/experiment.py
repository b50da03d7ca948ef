"""Experiment specs (schemas, SI conversion), references sampled for a run, seeded sensor noise."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Annotated, Literal

import numpy as np
from pydantic import Field, model_validator

from ..errors import ParameterError, SpecError
from ..model.plant import Plant
from ..schema import Finite, PositiveFloat, StrictModel
from .loop import LoopOptions
from .trajectory import (
    Bounds,
    Trajectory,
    constant_reference,
    sampled_reference,
    scan_reference,
    sine_reference,
    solve_bounds,
    step_reference,
)

# --------------------------------------------------------------------------------------------
# specs: references and experiments


class ScanSpec(StrictModel):
    type: Literal["scan"]
    distance_um: PositiveFloat
    scan_time_ms: PositiveFloat
    shape: list[Annotated[float, Field(ge=0, allow_inf_nan=False)]] = Field(
        default=[1.0, 1.0, 2.0, 16.0], min_length=4, max_length=4)
    cycles: Annotated[int, Field(ge=1)] = 1
    lead_in_ms: Annotated[float, Field(ge=0, allow_inf_nan=False)] = 0.0
    dwell_ms: Annotated[float, Field(ge=0, allow_inf_nan=False)] = 0.0
    description: str = ""

    @model_validator(mode="after")
    def _shape(self):
        if self.shape[0] <= 0:
            raise ValueError(f"expected shape[0] (t_s) > 0; found {self.shape[0]}")
        return self


class StepSpec(StrictModel):
    type: Literal["step"]
    amplitude_um: Finite
    at_ms: Annotated[float, Field(ge=0, allow_inf_nan=False)] = 0.0
    description: str = ""


class ConstantSpec(StrictModel):
    type: Literal["constant"]
    value_um: Finite = 0.0
    description: str = ""


class SineSpec(StrictModel):
    type: Literal["sine"]
    amplitude_um: Finite
    frequency_hz: PositiveFloat
    offset_um: Finite = 0.0
    phase_deg: Finite = 0.0
    start_ms: Annotated[float, Field(ge=0, allow_inf_nan=False)] = 0.0
    cycles: Annotated[float, Field(gt=0, le=1e6, allow_inf_nan=False)] = Field(
        default=10.0, description="run length in periods after start_ms (runs.<key>.duration_s "
        "overrides it)")
    description: str = ""


class SamplesSpec(StrictModel):
    type: Literal["samples"]
    file: str = Field(description="CSV of samples, relative to the references file: columns "
                      "t_s and one of r_m, r_um, r_nm (linear between samples, held after)")
    description: str = ""


ReferenceSpec = Annotated[ScanSpec | StepSpec | ConstantSpec | SineSpec | SamplesSpec,
                          Field(discriminator="type")]


#: most samples one run may hold: 9 float64 series of 5e7 samples are about 3.4 GiB; a longer
#: run is a typo (a duration or a sample rate), refused with its estimate before allocating
MAX_RUN_SAMPLES = 5e7


class ReferencesFile(StrictModel):
    references: dict[str, ReferenceSpec] = Field(min_length=1)


class NoiseSpec(StrictModel):
    distribution: Literal["uniform", "gaussian"] = "uniform"
    amplitude_um: Annotated[float, Field(ge=0, allow_inf_nan=False)] = 2.0
    sample_rate_hz: PositiveFloat | None = Field(
        default=None, description="rate of new draws (held between); default: the loop's")


class SaturationSpec(StrictModel):
    min: Finite
    max: Finite
    anti_windup: Literal["none", "clamping", "back_calculation"] = Field(
        default="none", description="what the integrator does while the command is clipped")
    tracking_time_ms: PositiveFloat | None = Field(
        default=None, description="back-calculation tracking time constant T_t")
    blocks_reset: bool = Field(
        default=False, description="no reset at a sample that follows a clipped command")

    @model_validator(mode="after")
    def _order(self):
        if not self.min < self.max:
            raise ValueError(f"expected min < max; found min {self.min}, max {self.max}")
        if self.anti_windup == "back_calculation" and self.tracking_time_ms is None:
            raise ValueError("expected tracking_time_ms for back_calculation anti-windup; found "
                             "none")
        if self.anti_windup != "back_calculation" and self.tracking_time_ms is not None:
            raise ValueError(f"expected tracking_time_ms only with back_calculation; found it "
                             f"with {self.anti_windup}")
        return self


class PlantsSpec(StrictModel):
    truth: str | None = Field(default=None, description="plant simulated (file, relative to "
                              "the experiment); default: the model")
    model: str | None = Field(default=None, description="model for design (kp: auto) and "
                              "feedforward; default: each controller's own plant")


class FeedforwardSpec(StrictModel):
    type: Literal["none", "filtered_inverse", "exact_inverse"] = "filtered_inverse"
    poles_hz: list[PositiveFloat] = Field(default=[1500.0, 1500.0, 1500.0])


class DivergenceSpec(StrictModel):
    """When a run counts as diverged: each quantity against its own scale
    (:mod:`cloc_cli.simulation.divergence`), optionally capped by absolute bounds."""

    error_factor: PositiveFloat = Field(
        default=10.0, description="|r - y_q| bound as a multiple of the error scale (peak |r|, "
        "encoder resolution, noise amplitude)")
    command_factor: PositiveFloat = Field(
        default=1e4, description="feedback-command bound as a multiple of the command scale "
        "(actuator range, else feedforward peak or error scale x controller gain)")
    state_factor: PositiveFloat = Field(
        default=1e6, description="bound on the loop state in reachability coordinates (1 = "
        "what inputs within their scales can reach over the run)")
    max_error_um: PositiveFloat | None = Field(default=None, description="absolute cap (um)")
    max_command: PositiveFloat | None = Field(default=None, description="absolute cap on the "
                                              "feedback command (plant input units)")
    max_state: Finite | None = Field(default=None, description="refused (see the validator)")

    @model_validator(mode="after")
    def _no_raw_state_bound(self):
        if self.max_state is not None:
            raise ValueError(
                "expected state_factor (a bound on the loop state in reachability coordinates, "
                "the same for any units or realisation); found max_state, a bound on raw state "
                "components whose scale depends on the units (a nm plant reads 1e9 times a m "
                "one): remove it, or give state_factor")
        return self


class FloorVibrationSpec(StrictModel):
    criterion: Literal["VC-A", "VC-B", "VC-C", "VC-D", "VC-E"] = Field(
        description="generic vibration criterion curve of the floor (one-third-octave band RMS "
        "velocity, constant from 1 to 80 Hz)")
    band_hz: list[PositiveFloat] = Field(default=[1.0, 80.0], min_length=2, max_length=2)
    provenance: str = Field(min_length=1)

    @model_validator(mode="after")
    def _band(self):
        if not self.band_hz[0] < self.band_hz[1]:
            raise ValueError(f"expected band_hz [low, high] with low < high; found "
                             f"{self.band_hz}")
        return self


class CommandNoiseSpec(StrictModel):
    quantum: PositiveFloat = Field(description="DAC step (command units); white uniform noise "
                                   "in [-q/2, q/2] per sample")
    provenance: str = Field(min_length=1)


class DisturbanceSpec(StrictModel):
    """Disturbances at the plant input (:mod:`cloc_cli.simulation.disturbance`), each with its
    provenance; seeded by the run's seed."""

    floor_vibration: FloorVibrationSpec | None = None
    command_noise: CommandNoiseSpec | None = None


class RunSpec(StrictModel):
    duration_s: PositiveFloat | None = None
    feedforward: bool = True
    sensor_noise: bool = False
    disturbance: bool = Field(default=True, description="the experiment's disturbances act in "
                              "this run (when it has any)")


class ExperimentFile(StrictModel):
    name: str | None = None
    description: str = ""
    references: str = Field(description="references YAML, relative to this file")
    sample_rate_hz: PositiveFloat = 10000.0
    encoder_resolution_nm: Annotated[float, Field(ge=0, allow_inf_nan=False)] = 100.0
    sensor_noise: NoiseSpec = NoiseSpec()
    computation_delay_samples: Annotated[float, Field(ge=0, le=100, allow_inf_nan=False)] = 0
    controller_discretisation: Literal["tustin", "zoh"] = "tustin"
    saturation: SaturationSpec | None = None
    feedforward: FeedforwardSpec = FeedforwardSpec()
    seed: Annotated[int, Field(ge=0)] = 0
    divergence: DivergenceSpec = field(default_factory=DivergenceSpec)
    runs: dict[str, RunSpec] = Field(default_factory=dict)
    plant: PlantsSpec = PlantsSpec()
    disturbance: DisturbanceSpec | None = None


@dataclass(frozen=True)
class Experiment:
    """A validated experiment spec (see configs/experiments/spyder.yaml).

    Attributes
    ----------
    name : str
    sample_time : float (s)
    options : LoopOptions
        Quantisation, saturation, anti-windup; the absolute divergence caps (inf without). The
        bounds of a run are set from ``divergence`` and the run's scales
        (:func:`run_options`).
    noise_distribution : "uniform" | "gaussian"
    noise_amplitude : float
        Half-width (uniform) or standard deviation (gaussian) of the sensor noise (m).
    delay : float
        Command delay in samples (FPGA computation and conversion; the ZOH hold is the
        simulation itself).
    feedforward : FeedforwardSpec
    seed : int
    references : dict of str to reference spec
    runs : dict of str to RunSpec
        Per-reference settings (missing entries take ``RunSpec()`` defaults).
    noise_hold : int
        Samples each noise draw is held (noise drawn at a lower rate than the loop).
    discretisation : "tustin" | "zoh"
        Controller discretisation (:func:`discretise_loop`).
    truth : Plant or None
        The plant simulated (None: the controllers' own plant, i.e. the model).
    model : Plant or None
        The model design (``kp: auto``) and feedforward use (None: the controllers' own plant).
    """

    name: str
    sample_time: float
    options: LoopOptions
    noise_distribution: str
    noise_amplitude: float
    delay: int
    feedforward: FeedforwardSpec
    seed: int
    references: dict
    runs: dict
    noise_hold: int = 1
    discretisation: str = "tustin"
    divergence: DivergenceSpec = field(default_factory=DivergenceSpec)
    source: str | None = field(default=None, compare=False)
    references_source: str | None = field(default=None, compare=False)
    reference_samples: dict = field(default_factory=dict, compare=False)
    disturbance: DisturbanceSpec | None = None
    truth: Plant | None = field(default=None, compare=False)
    model: Plant | None = field(default=None, compare=False)

    def run_spec(self, reference: str) -> RunSpec:
        return self.runs.get(reference, RunSpec())



def experiment_from_spec(spec: ExperimentFile, refs: dict, name: str, file: str | None = None,
                         references_file: str | None = None, truth: Plant | None = None,
                         model: Plant | None = None) -> Experiment:
    """Check a validated experiment spec against its references and convert it to SI.

    Parameters
    ----------
    spec : ExperimentFile
        The validated experiment section (Hz, um, nm as the spec names them).
    refs : dict of str to reference spec
        The validated references the experiment runs.
    name : str
        Name when the spec gives none (the file's stem).
    file, references_file : str, optional
        Where the spec and the references came from (for error messages).
    truth, model : Plant, optional
        The plants ``spec.plant`` names, loaded (the truth defaults to the model).
    """
    for key, run in spec.runs.items():
        if key not in refs:
            raise SpecError(f"expected a reference defined in {references_file} (one of "
                            f"{sorted(refs)}); found {key!r}", file=file,
                            key_path=f"runs.{key}")
        if not isinstance(refs[key], ScanSpec | SamplesSpec | SineSpec) and run.duration_s is None:
            raise SpecError(f"expected duration_s for a {refs[key].type} reference; found none",
                            file=file, key_path=f"runs.{key}.duration_s")
    for key, ref in refs.items():
        if not isinstance(ref, ScanSpec | SamplesSpec | SineSpec) and key not in spec.runs:
            raise SpecError(f"expected a runs.{key}.duration_s entry for the {ref.type} "
                            f"reference {key!r}; found none", file=file, key_path="runs")
    sat = spec.saturation
    div = spec.divergence
    hold = 1
    if spec.sensor_noise.sample_rate_hz is not None:
        ratio = spec.sample_rate_hz / spec.sensor_noise.sample_rate_hz
        hold = int(round(ratio))
        if hold < 1 or abs(ratio - hold) > 1e-9 * ratio:
            raise SpecError(f"expected sample_rate_hz to be an integer multiple of the noise "
                            f"rate; found ratio {ratio:.6g}", file=file,
                            key_path="sensor_noise.sample_rate_hz")
    for key, plant in (("plant.truth", truth), ("plant.model", model)):
        if plant is not None and plant.system is None:
            raise SpecError("expected a model plant (transfer function or two_mass); found a "
                            "measured FRF", file=file, key_path=key)
    delay = spec.computation_delay_samples
    delay = int(delay) if float(delay).is_integer() else float(delay)
    options = LoopOptions(
        quantum=spec.encoder_resolution_nm * 1e-9,
        saturation=None if sat is None else (sat.min, sat.max),
        max_error=math.inf if div.max_error_um is None else div.max_error_um * 1e-6,
        max_command=math.inf if div.max_command is None else div.max_command,
        max_state=math.inf,
        anti_windup="none" if sat is None else sat.anti_windup,
        tracking_time=None if sat is None or sat.tracking_time_ms is None
        else sat.tracking_time_ms * 1e-3,
        saturation_blocks_reset=False if sat is None else sat.blocks_reset)
    return Experiment(spec.name or name, 1.0 / spec.sample_rate_hz, options,
                      spec.sensor_noise.distribution, spec.sensor_noise.amplitude_um * 1e-6,
                      delay, spec.feedforward, spec.seed, dict(refs),
                      dict(spec.runs), noise_hold=hold,
                      discretisation=spec.controller_discretisation, divergence=div, source=file,
                      references_source=references_file, disturbance=spec.disturbance,
                      truth=truth if truth is not None else model, model=model)


@dataclass(frozen=True)
class ReferenceSignal:
    """A reference sampled for one run.

    Attributes
    ----------
    name : str
        Reference key (``"1"``, ``"step"``, ...).
    t : ndarray, shape (K,) (s)
    derivatives : ndarray, shape (5, K)
        ``r`` (m) and its first four derivatives at the samples.
    trajectory : Trajectory
    window_start : float
        Start (s) of the metrics window (first move / step time; 0 for a constant).
    bounds : Bounds or None
        Move bounds of a scan (from :func:`~cloc_cli.simulation.trajectory.solve_bounds`).
    feedforward, sensor_noise : bool
        Whether this run uses feedforward and sensor noise.
    disturbance : bool
        Whether the experiment's disturbances act in this run.
    """

    name: str
    t: np.ndarray
    derivatives: np.ndarray
    trajectory: Trajectory
    window_start: float
    bounds: Bounds | None
    feedforward: bool
    sensor_noise: bool
    disturbance: bool = True

    @property
    def r(self) -> np.ndarray:
        return self.derivatives[0]


def build_reference(experiment: Experiment, name: str,
                    duration: float | None = None) -> ReferenceSignal:
    """Sample reference ``name`` of ``experiment`` (``duration`` overrides the spec, s)."""
    if name not in experiment.references:
        raise ParameterError("reference", "expected a reference one of "
                             f"{sorted(experiment.references)}; found "
                             f"{name!r}")
    if duration is not None and not (math.isfinite(duration) and duration > 0):
        raise ParameterError("duration", f"expected a positive duration; found {duration!r}")
    ref = experiment.references[name]
    run = experiment.run_spec(name)
    given = duration is not None
    duration = duration if duration is not None else run.duration_s
    bounds = None
    if isinstance(ref, ScanSpec):
        distance = ref.distance_um * 1e-6
        bounds = solve_bounds(distance, ref.scan_time_ms * 1e-3, ref.shape)
        traj = scan_reference(distance, bounds, ref.cycles, ref.lead_in_ms * 1e-3,
                              ref.dwell_ms * 1e-3)
        window = ref.lead_in_ms * 1e-3
        duration = duration if duration is not None else traj.duration
    elif isinstance(ref, StepSpec):
        traj = step_reference(ref.amplitude_um * 1e-6, ref.at_ms * 1e-3, duration)
        window = ref.at_ms * 1e-3
    elif isinstance(ref, SineSpec):
        if duration is None:
            duration = ref.start_ms * 1e-3 + ref.cycles / ref.frequency_hz
        traj = sine_reference(ref.amplitude_um * 1e-6, ref.frequency_hz, duration,
                              ref.offset_um * 1e-6, math.radians(ref.phase_deg),
                              ref.start_ms * 1e-3)
        window = ref.start_ms * 1e-3
    elif isinstance(ref, SamplesSpec):
        if name not in experiment.reference_samples:
            raise ParameterError("reference", f"expected the samples of reference {name!r} "
                                 f"(file {ref.file}) loaded into the experiment "
                                 "(cloc_cli.api.simulate.load_experiment_arg does); found none")
        t_s, r_s = experiment.reference_samples[name]
        traj = sampled_reference(t_s, r_s)
        window = 0.0
        duration = duration if duration is not None else traj.duration
    else:
        traj = constant_reference(ref.value_um * 1e-6, duration)
        window = 0.0
    n = int(round(duration / experiment.sample_time))
    if n > MAX_RUN_SAMPLES:
        text = (f"expected at most {MAX_RUN_SAMPLES:.0e} samples in a run (the run's time "
                f"series would take about {n * 8 * 9 / 2**30:.3g} GiB); found {n:.3g} samples "
                f"({duration:.6g} s at {1 / experiment.sample_time:.6g} Hz) for reference "
                f"{name!r}")
        if given:
            raise ParameterError("duration", text)
        raise SpecError(text + ": lower sample_rate_hz or the run's duration",
                        file=experiment.source, key_path="sample_rate_hz")
    if n < 2:
        raise SpecError(f"expected a duration of at least 2 samples; found {duration!r} s",
                        key_path="duration_s")
    t = np.arange(n) * experiment.sample_time
    return ReferenceSignal(name, t, traj.evaluate(t), traj, min(window, t[-1]), bounds,
                           run.feedforward, run.sensor_noise, run.disturbance)


def run_options(experiment: Experiment, loop, ref: ReferenceSignal,
                u_ff: np.ndarray | None) -> LoopOptions:
    """The loop options of one run: the experiment's, with the scale-free divergence bounds of
    this loop and reference (:func:`cloc_cli.simulation.divergence.divergence_options`)."""
    from .divergence import divergence_options

    div = experiment.divergence
    opts = experiment.options
    return divergence_options(
        opts, loop, ref.r, u_ff, experiment.noise_amplitude if ref.sensor_noise else 0.0,
        error_factor=div.error_factor, command_factor=div.command_factor,
        state_factor=div.state_factor,
        max_error=None if math.isinf(opts.max_error) else opts.max_error,
        max_command=None if math.isinf(opts.max_command) else opts.max_command)


def sensor_noise(experiment: Experiment, n: int, seed: int) -> np.ndarray:
    """White sensor noise, shape (n,) (m): uniform in ``[-a, a]`` or Gaussian with std ``a``.

    One draw per ``experiment.noise_hold`` samples, held in between (the noise process of a
    slower sensor when the loop is oversampled; 1 = a new draw every sample). Drawn from
    ``numpy.random.default_rng(seed)``.
    """
    rng = np.random.default_rng(seed)
    a = experiment.noise_amplitude
    hold = experiment.noise_hold
    m = -(-n // hold)
    draws = rng.uniform(-a, a, m) if experiment.noise_distribution == "uniform" else \
        rng.normal(0.0, a, m)
    return np.repeat(draws, hold)[:n]
