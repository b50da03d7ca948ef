"""Closed-loop simulation at the sampling rate (Sections IV-V of the paper) and Table II.

The loop
--------
A compiled controller (:class:`~cloc_cli.system.ResetSystem`) runs in discrete time at the
sample time ``T`` of the experiment spec (10 kHz by default):

* **Controller discretisation: Tustin by default, ZOH as the alternative**
  (:func:`discretise_loop`, ``controller_discretisation`` in the experiment spec). Tustin's
  command reacts to ``e[k]`` in the same sample; its states are not the continuous ones, so the
  reset acts on the continuous-equivalent state. ZOH (exact for a held error) keeps the
  continuous states (diagonal ``A_R``) but a strictly proper controller's ``u[k]`` cannot see
  ``e[k]``: about one sample of loop delay (5.4 deg at 150 Hz), which the CLOC-PI loops do not
  survive at 10 kHz (docs/simulate.md).
* **Reset** (``A_R`` in the discrete coordinates) at sample ``k`` when the sampled error is
  exactly zero or has the opposite sign of the previous sample's error, before the output is
  computed; never for a controller without reset states.
* **Plant**: exact ZOH discretisation of the (strictly proper) plant model; the command is held
  over ``[kT, (k+1)T)``, or over the next interval with a one-sample computation delay.
* **Sensor**: encoder quantisation ``q round(y/q)`` (100 nm), then additive white noise (uniform in
  ``[-a, a]``, seeded) that only the controller sees. Reported errors are ``r - q round(y/q)``:
  the true position as the encoder reads it, without the injected noise.
* **Feedforward** ``u_ff = F(s) r`` with ``F = G^-1 / prod(1 + s/w_m)`` (the plant model inverted
  and made strictly proper, poles ``w_m`` in the spec), or the exact inverse from the analytic
  trajectory derivatives, or none.
* **Divergence**: a run stops when ``|r - y_q|``, the feedback command or the norm of the state
  exceeds the spec's bounds (or turns NaN); it is reported with the time, and never written.

The hot loop is :func:`cloc_cli.sim_kernel.run_loop`; :func:`reference_step` is the same step in
plain numpy (:func:`simulate_reference` loops it; tests compare the two).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Literal

import control
import numpy as np
import scipy.linalg
import scipy.signal
import scipy.stats
from pydantic import Field, model_validator

from .blocks import Finite, PositiveFloat
from .closedloop import close_loop
from .errors import AnalysisError, SpecError
from .plant import Plant
from .spec import StrictModel, load_yaml, validate
from .system import ResetSystem
from .trajectory import (
    Bounds,
    Trajectory,
    constant_reference,
    scan_reference,
    solve_bounds,
    step_reference,
)

# --------------------------------------------------------------------------------------------
# discrete-time loop


def zoh(A: np.ndarray, B: np.ndarray, sample_time: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation.

    Parameters
    ----------
    A : ndarray, shape (n, n)
    B : ndarray, shape (n,)
    sample_time : float (s)

    Returns
    -------
    Phi : ndarray, shape (n, n)
        ``expm(A T)``.
    Gamma : ndarray, shape (n,)
        ``int_0^T expm(A s) ds B``.
    """
    n = A.shape[0]
    if n == 0:
        return np.zeros((0, 0)), np.zeros(0)
    M = np.zeros((n + 1, n + 1))
    M[:n, :n] = A * sample_time
    M[:n, n] = B * sample_time
    E = scipy.linalg.expm(M)
    return E[:n, :n].copy(), E[:n, n].copy()


@dataclass(frozen=True)
class DiscreteLoop:
    """Plant (exact ZOH) and controller (Tustin or ZOH) at the sample rate.

    Attributes
    ----------
    sample_time : float (s)
    phi_p : (n_p, n_p); gam_p, c_p : (n_p,)
        Plant ``x_p+ = Phi_p x_p + Gamma_p u``, ``y = c_p x_p`` (m).
    phi_c : (n_c, n_c); gam_c, c_c : (n_c,); d_c : float
        Controller base linear system ``x_c+ = Phi_c x_c + Gamma_c e``, ``u = c_c x_c + d_c e``.
    delay : int
        Computation delay in samples (0 or 1).
    reset_matrix : (n_c, n_c); reset_e : (n_c,)
        The reset on the discrete states, ``x_c <- reset_matrix x_c + reset_e e``: the
        continuous reset ``A_R`` in the discretisation's coordinates (see
        :func:`discretise_loop`).
    has_reset : bool
        False for a controller without reset states: zero crossings then do nothing.
    """

    sample_time: float
    phi_p: np.ndarray
    gam_p: np.ndarray
    c_p: np.ndarray
    phi_c: np.ndarray
    gam_c: np.ndarray
    c_c: np.ndarray
    d_c: float
    delay: int
    reset_matrix: np.ndarray
    reset_e: np.ndarray
    has_reset: bool

    def base_linear_matrix(self) -> np.ndarray:
        """Closed-loop matrix of the base linear loop (no reset, no quantisation, no noise).

        State ``[x_p; x_c]`` (plus ``u_prev`` with a delay), shape (n, n).
        """
        n_p, n_c = self.c_p.size, self.c_c.size
        d = self.delay
        n = n_p + n_c + d
        M = np.zeros((n, n))
        # e = -c_p x_p (r = 0); u = c_c x_c - d_c c_p x_p
        u_row = np.concatenate([-self.d_c * self.c_p, self.c_c, np.zeros(d)])
        M[n_p:n_p + n_c, :n_p] = -np.outer(self.gam_c, self.c_p)
        M[n_p:n_p + n_c, n_p:n_p + n_c] = self.phi_c
        M[:n_p, :n_p] = self.phi_p
        if d == 0:
            M[:n_p] += np.outer(self.gam_p, u_row)
        else:
            M[:n_p, -1] = self.gam_p
            M[-1] = u_row
        return M

    def base_linear_spectral_radius(self) -> float:
        """Largest |eigenvalue| of :meth:`base_linear_matrix` (< 1: base linear loop stable)."""
        return float(np.max(np.abs(np.linalg.eigvals(self.base_linear_matrix()))))


DISCRETISATIONS = ("tustin", "zoh")


def tustin(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: float, sample_time: float):
    """Bilinear (Tustin) discretisation without pre-warping.

    With ``M = (I - A T/2)^-1``: ``Phi = M (I + A T/2)``, ``Gamma = M B T``, ``C_d = C M``,
    ``D_d = D + C M B T/2``. The continuous-equivalent state is
    ``x = M (x_d + (T/2) B e)`` (then ``u = C x + D e`` exactly).

    Returns
    -------
    Phi (n, n), Gamma (n,), C_d (n,), D_d float, M (n, n)
    """
    n = A.shape[0]
    if n == 0:
        return np.zeros((0, 0)), np.zeros(0), np.zeros(0), float(D), np.zeros((0, 0))
    eye = np.eye(n)
    M = np.linalg.inv(eye - A * (sample_time / 2))
    phi = M @ (eye + A * (sample_time / 2))
    gam = M @ B * sample_time
    c_d = C @ M
    d_d = float(D + C @ M @ B * (sample_time / 2))
    return phi, gam, c_d, d_d, M


def discretise_loop(plant: Plant, controller: ResetSystem, sample_time: float,
                    delay: int = 0, method: str = "tustin") -> DiscreteLoop:
    """Plant exactly under ZOH; controller by ``method`` (``"tustin"`` or ``"zoh"``).

    * ``"zoh"``: ``x_c[k+1] = expm(A T) x_c[k] + Gamma e[k]``, ``u[k] = C x_c[k] + D e[k]``: exact
      for a controller fed by the *held* error, and its states are the continuous ones, so the
      reset is ``diag(a_r)``. For a strictly proper controller ``u[k]`` does not see ``e[k]``: the
      loop carries about one sample of delay (hold of ``e`` and hold of ``u``), 5.4 deg at 150 Hz
      and 10 kHz.
    * ``"tustin"`` (default, the usual digital implementation of a designed ``C(s)``): the
      command reacts to ``e[k]`` in the same sample (feed-through ``D_d``), leaving only the DAC's
      half-sample hold. Its states are not the continuous ones; the reset is applied to the
      continuous-equivalent state ``x = M (x_d + (T/2) B e)`` (:func:`tustin`):
      ``x_d <- M^-1 A_R M x_d + (M^-1 A_R M - I)(T/2) B e``.

    Parameters
    ----------
    plant : Plant
        Model plant (SI output); FRF-only plants raise :class:`AnalysisError`.
    controller : ResetSystem
        Compiled controller (``Controller.compile()``), fed by the error ``e = r - y``.
    sample_time : float
        Sample time (s).
    delay : int
        Computation delay: 0 or 1 samples.
    method : {"tustin", "zoh"}
        Controller discretisation.
    """
    if plant.system is None:
        raise AnalysisError(f"plant {plant.name!r} is a measured FRF; simulation needs a model")
    if not (math.isfinite(sample_time) and sample_time > 0):
        raise SpecError(f"expected a positive sample time; found {sample_time!r}")
    if delay not in (0, 1):
        raise SpecError(f"expected a computation delay of 0 or 1 samples; found {delay!r}")
    if method not in DISCRETISATIONS:
        raise SpecError(f"expected a controller discretisation in {DISCRETISATIONS}; found "
                        f"{method!r}", key_path="controller_discretisation")
    p = plant.system
    if p.D != 0:
        raise SpecError(f"expected a strictly proper plant; found a feed-through D = {p.D}")
    phi_p, gam_p = zoh(p.A, p.B, sample_time)
    c = controller
    if method == "zoh":
        phi_c, gam_c = zoh(c.A, c.B, sample_time)
        return DiscreteLoop(float(sample_time), phi_p, gam_p, p.C.copy(), phi_c, gam_c,
                            c.C.copy(), float(c.D), int(delay), np.diag(c.a_r),
                            np.zeros(c.n_states), not c.is_linear)
    phi_c, gam_c, c_d, d_d, M = tustin(c.A, c.B, c.C, c.D, sample_time)
    if c.n_states:
        reset = np.linalg.solve(M, c.a_r[:, None] * M)
        reset_e = (reset - np.eye(c.n_states)) @ c.B * (sample_time / 2)
    else:
        reset, reset_e = np.zeros((0, 0)), np.zeros(0)
    return DiscreteLoop(float(sample_time), phi_p, gam_p, p.C.copy(), phi_c, gam_c, c_d, d_d,
                        int(delay), reset, reset_e, not c.is_linear)


@dataclass(frozen=True)
class LoopOptions:
    """Sensor, actuator and divergence settings of a run (SI).

    Attributes
    ----------
    quantum : float
        Encoder resolution (m); 0 disables quantisation.
    saturation : tuple of 2 floats or None
        ``(u_min, u_max)`` command limits, or no saturation.
    max_error : float
        Divergence bound on ``|r - y_q|`` (m).
    max_command : float
        Divergence bound on the feedback command.
    max_state : float
        Divergence bound on the Euclidean norm of the loop state ``[x_p; x_c]``.
    """

    quantum: float = 0.0
    saturation: tuple[float, float] | None = None
    max_error: float = 1e-3
    max_command: float = 1e6
    max_state: float = 1e12


@dataclass(frozen=True)
class SimulationResult:
    """Samples of one run, shape (K,) each (K = samples simulated; shorter when diverged).

    Attributes
    ----------
    t : time (s); r : reference (m); y : true position (m); y_measured : encoder + noise (m);
    e : error ``r - q round(y/q)`` (m); u : command computed at ``t`` (plant input units);
    reset : bool, a reset happened at ``t``.
    diverged_index : int or None
        Sample at which a divergence bound was exceeded.
    """

    t: np.ndarray
    r: np.ndarray
    y: np.ndarray
    y_measured: np.ndarray
    e: np.ndarray
    u: np.ndarray
    reset: np.ndarray
    diverged_index: int | None = None

    @property
    def diverged(self) -> bool:
        return self.diverged_index is not None

    @property
    def diverged_at(self) -> float | None:
        """Time (s) at which the run diverged, or None."""
        return None if self.diverged_index is None else float(self.t[self.diverged_index])


def _check_signals(r, u_ff, noise) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    r = np.ascontiguousarray(r, dtype=float).reshape(-1)
    K = r.size
    u_ff = np.zeros(K) if u_ff is None else np.ascontiguousarray(u_ff, dtype=float).reshape(-1)
    noise = np.zeros(K) if noise is None else np.ascontiguousarray(noise, dtype=float).reshape(-1)
    if u_ff.size != K or noise.size != K:
        raise SpecError(f"expected reference, feedforward and noise of equal length; found "
                        f"{K}, {u_ff.size}, {noise.size}")
    for name, v in (("reference", r), ("feedforward", u_ff), ("noise", noise)):
        if not np.all(np.isfinite(v)):
            raise SpecError(f"expected a finite {name} signal; found NaN or inf")
    return r, u_ff, noise


def simulate(loop: DiscreteLoop, r, u_ff=None, noise=None,
             options: LoopOptions = LoopOptions()) -> SimulationResult:
    """Run the sampled-data reset loop with the numba kernel.

    Parameters
    ----------
    loop : DiscreteLoop
    r : array_like, shape (K,)
        Reference at the samples (m).
    u_ff : array_like, shape (K,), optional
        Feedforward command added to the controller output.
    noise : array_like, shape (K,), optional
        Sensor noise added after quantisation (m).
    options : LoopOptions

    Returns
    -------
    SimulationResult
        Starts from rest (all states zero). On divergence, truncated after the offending sample.
    """
    from .sim_kernel import run_loop

    r, u_ff, noise = _check_signals(r, u_ff, noise)
    K = r.size
    y, ym, e, u = (np.empty(K) for _ in range(4))
    reset = np.zeros(K, dtype=np.uint8)
    sat = options.saturation
    k_div = run_loop(loop.phi_p, loop.gam_p, loop.c_p, loop.phi_c, loop.gam_c, loop.c_c,
                     loop.d_c, loop.has_reset, np.ascontiguousarray(loop.reset_matrix.T),
                     loop.reset_e, r, u_ff, noise, float(options.quantum), loop.delay,
                     sat is not None, sat[0] if sat else 0.0, sat[1] if sat else 0.0,
                     float(options.max_error), float(options.max_command),
                     float(options.max_state), y, ym, e, u, reset)
    return _result(loop, r, y, ym, e, u, reset.astype(bool), int(k_div))


def _result(loop, r, y, ym, e, u, reset, k_div: int) -> SimulationResult:
    K = r.size if k_div < 0 else k_div + 1
    t = np.arange(K) * loop.sample_time
    return SimulationResult(t, r[:K].copy(), y[:K], ym[:K], e[:K], u[:K], reset[:K],
                            None if k_div < 0 else k_div)


@dataclass
class StepState:
    """State carried between samples by :func:`reference_step`."""

    xp: np.ndarray
    xc: np.ndarray
    u_prev: float = 0.0
    e_prev: float = 0.0


def _columns(M: np.ndarray, x: np.ndarray, start: np.ndarray, ordered: bool) -> np.ndarray:
    """``start + M @ x``; with ``ordered`` summed column by column in the kernel's order, so the
    two paths round alike (a loop with an unstable base amplifies any difference in summation
    order); otherwise one BLAS product."""
    if not ordered:
        return start + M @ x
    acc = start.copy()
    for j in range(x.size):
        acc += M[:, j] * x[j]
    return acc


def reference_step(loop: DiscreteLoop, options: LoopOptions, state: StepState, r_k: float,
                   u_ff_k: float, noise_k: float, ordered: bool = True) -> tuple[tuple, bool]:
    """One sample of the loop in plain numpy (the specification of the numba kernel).

    ``ordered`` sums the products in the kernel's order (bit-for-bit comparisons); ``False``
    uses plain matrix products (the straightforward numpy loop of the benchmark).

    Updates ``state`` in place and returns ``((y, y_measured, e, u, reset), diverged)`` for
    this sample (see :mod:`cloc_cli.sim_kernel` for the order of operations).
    """
    y = 0.0
    for i in range(state.xp.size):  # the kernel's order, so both round alike
        y += loop.c_p[i] * state.xp[i]
    q = options.quantum
    yq = q * math.floor(y / q + 0.5) if q > 0 else y
    ym = yq + noise_k
    e_ctrl = r_k - ym
    reset = loop.has_reset and (e_ctrl == 0.0 or e_ctrl * state.e_prev < 0.0)
    if reset:
        state.xc = _columns(loop.reset_matrix, state.xc, loop.reset_e * e_ctrl, ordered)
    if ordered:
        u_fb = loop.d_c * e_ctrl
        for i in range(state.xc.size):
            u_fb += loop.c_c[i] * state.xc[i]
    else:
        u_fb = float(loop.c_c @ state.xc) + loop.d_c * e_ctrl
    u = u_fb + u_ff_k
    if options.saturation is not None:
        u = min(max(u, options.saturation[0]), options.saturation[1])
    out = (y, ym, r_k - yq, u, reset)
    if not (abs(r_k - yq) <= options.max_error and abs(u_fb) <= options.max_command):
        return out, True
    state.xc = _columns(loop.phi_c, state.xc, loop.gam_c * e_ctrl, ordered)
    u_applied = u if loop.delay == 0 else state.u_prev
    state.u_prev = u
    state.xp = _columns(loop.phi_p, state.xp, loop.gam_p * u_applied, ordered)
    state.e_prev = e_ctrl
    norm_sq = float(state.xc @ state.xc + state.xp @ state.xp)
    return out, not norm_sq <= options.max_state**2


def simulate_reference(loop: DiscreteLoop, r, u_ff=None, noise=None,
                       options: LoopOptions = LoopOptions(), ordered: bool = True
                       ) -> SimulationResult:
    """:func:`simulate` as a Python loop over :func:`reference_step` (slow; tests, benchmarks)."""
    r, u_ff, noise = _check_signals(r, u_ff, noise)
    K = r.size
    cols = np.empty((K, 4))
    reset = np.zeros(K, dtype=bool)
    state = StepState(np.zeros(loop.c_p.size), np.zeros(loop.c_c.size))
    k_div = -1
    for k in range(K):
        (y, ym, e, u, res), bad = reference_step(loop, options, state, r[k], u_ff[k], noise[k],
                                                 ordered)
        cols[k] = (y, ym, e, u)
        reset[k] = res
        if bad:
            k_div = k
            break
    return _result(loop, r, cols[:, 0], cols[:, 1], cols[:, 2], cols[:, 3], reset, k_div)


# --------------------------------------------------------------------------------------------
# feedforward


def inverse_feedforward(plant: Plant, poles_hz) -> control.TransferFunction:
    """``F(s) = G(s)^-1 / prod_m (1 + s / w_m)``: the plant model inverted, made proper by poles.

    Parameters
    ----------
    plant : Plant
        Minimum-phase model plant.
    poles_hz : sequence of float
        Added real poles (Hz); at least (relative degree of G) + 1 of them so that F is
        strictly proper.

    Returns
    -------
    control.TransferFunction
        From reference (m) to command.
    """
    num, den = _plant_tf(plant)
    poles = [2 * math.pi * float(f) for f in poles_hz]
    rel_deg = den.size - num.size
    if len(poles) <= rel_deg:
        raise SpecError(f"expected at least {rel_deg + 1} feedforward poles (plant relative "
                        f"degree {rel_deg} + 1, for a strictly proper feedforward); found "
                        f"{len(poles)}", key_path="feedforward.poles_hz")
    zeros = np.roots(num) if num.size > 1 else np.zeros(0)
    if np.any(zeros.real >= 0):
        raise SpecError(f"expected a minimum-phase plant model to invert; found zeros "
                        f"{zeros.tolist()}", key_path="feedforward")
    filt = np.array([1.0])
    for w in poles:
        filt = np.polymul(filt, [1.0 / w, 1.0])
    return control.tf(den, np.polymul(num, filt))


def _plant_tf(plant: Plant) -> tuple[np.ndarray, np.ndarray]:
    if plant.system is None:
        raise AnalysisError(f"plant {plant.name!r} is a measured FRF; feedforward needs a model")
    tf = control.ss2tf(plant.system.base_linear())
    num = np.atleast_1d(np.squeeze(tf.num[0][0])).astype(float)
    den = np.atleast_1d(np.squeeze(tf.den[0][0])).astype(float)
    num[np.abs(num) < 1e-12 * np.max(np.abs(num))] = 0.0
    return np.trim_zeros(num, "f"), np.trim_zeros(den, "f")


def exact_feedforward(plant: Plant, derivatives: np.ndarray) -> np.ndarray:
    """Exact inverse ``den(d/dt) r / num`` from analytic derivatives (constant-numerator plants).

    Parameters
    ----------
    plant : Plant
        Model with a constant numerator and a denominator of degree <= 4.
    derivatives : ndarray, shape (5, K)
        ``r, r', r'', r''', r''''`` at the samples.
    """
    num, den = _plant_tf(plant)
    if num.size != 1 or den.size > 5:
        raise SpecError(f"expected a plant with a constant numerator and denominator degree "
                        f"<= 4 for exact_inverse feedforward; found degrees {num.size - 1}, "
                        f"{den.size - 1}", key_path="feedforward.type")
    coeffs = den[::-1] / num[0]  # coefficient of r^(i)
    return np.einsum("i,ik->k", coeffs, derivatives[: coeffs.size])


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


ReferenceSpec = Annotated[ScanSpec | StepSpec | ConstantSpec, Field(discriminator="type")]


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

    @model_validator(mode="after")
    def _order(self):
        if not self.min < self.max:
            raise ValueError(f"expected min < max; found min {self.min}, max {self.max}")
        return self


class FeedforwardSpec(StrictModel):
    type: Literal["none", "filtered_inverse", "exact_inverse"] = "filtered_inverse"
    poles_hz: list[PositiveFloat] = Field(default=[1500.0, 1500.0, 1500.0])


class DivergenceSpec(StrictModel):
    max_error_um: PositiveFloat = 1000.0
    max_command: PositiveFloat = 1e6
    max_state: PositiveFloat = 1e12


class RunSpec(StrictModel):
    duration_s: PositiveFloat | None = None
    feedforward: bool = True
    sensor_noise: bool = False


class ExperimentFile(StrictModel):
    name: str | None = None
    description: str = ""
    references: str = Field(description="references YAML, relative to this file")
    sample_rate_hz: PositiveFloat = 10000.0
    encoder_resolution_nm: Annotated[float, Field(ge=0, allow_inf_nan=False)] = 100.0
    sensor_noise: NoiseSpec = NoiseSpec()
    computation_delay_samples: Literal[0, 1] = 0
    controller_discretisation: Literal["tustin", "zoh"] = "tustin"
    saturation: SaturationSpec | None = None
    feedforward: FeedforwardSpec = FeedforwardSpec()
    seed: Annotated[int, Field(ge=0)] = 0
    divergence: DivergenceSpec = DivergenceSpec()
    runs: dict[str, RunSpec] = Field(default_factory=dict)


@dataclass(frozen=True)
class Experiment:
    """A validated experiment spec (see configs/experiments/spyder.yaml).

    Attributes
    ----------
    name : str
    sample_time : float (s)
    options : LoopOptions
        Quantisation, saturation, divergence bounds (SI).
    noise_distribution : "uniform" | "gaussian"
    noise_amplitude : float
        Half-width (uniform) or standard deviation (gaussian) of the sensor noise (m).
    delay : int
    feedforward : FeedforwardSpec
    seed : int
    references : dict of str to reference spec
    runs : dict of str to RunSpec
        Per-reference settings (missing entries take ``RunSpec()`` defaults).
    noise_hold : int
        Samples each noise draw is held (noise drawn at a lower rate than the loop).
    discretisation : "tustin" | "zoh"
        Controller discretisation (:func:`discretise_loop`).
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
    source: str | None = field(default=None, compare=False)

    def run_spec(self, reference: str) -> RunSpec:
        return self.runs.get(reference, RunSpec())


def load_experiment(path: str | Path) -> Experiment:
    """Load an experiment spec and the references file it names."""
    path = Path(path)
    spec = validate(ExperimentFile, load_yaml(path), str(path))
    ref_path = path.parent / spec.references
    if not ref_path.exists():
        raise SpecError(f"expected an existing references file; found no {ref_path}",
                        file=str(path), key_path="references")
    refs = validate(ReferencesFile, load_yaml(ref_path), str(ref_path)).references
    for key, run in spec.runs.items():
        if key not in refs:
            raise SpecError(f"expected a reference defined in {ref_path} (one of "
                            f"{sorted(refs)}); found {key!r}", file=str(path),
                            key_path=f"runs.{key}")
        if not isinstance(refs[key], ScanSpec) and run.duration_s is None:
            raise SpecError("expected duration_s for a step or constant reference; found none",
                            file=str(path), key_path=f"runs.{key}.duration_s")
    for key, ref in refs.items():
        if not isinstance(ref, ScanSpec) and key not in spec.runs:
            raise SpecError(f"expected a runs.{key}.duration_s entry for the {ref.type} "
                            f"reference {key!r}; found none", file=str(path), key_path="runs")
    sat = spec.saturation
    div = spec.divergence
    hold = 1
    if spec.sensor_noise.sample_rate_hz is not None:
        ratio = spec.sample_rate_hz / spec.sensor_noise.sample_rate_hz
        hold = int(round(ratio))
        if hold < 1 or abs(ratio - hold) > 1e-9 * ratio:
            raise SpecError(f"expected sample_rate_hz to be an integer multiple of the noise "
                            f"rate; found ratio {ratio:.6g}", file=str(path),
                            key_path="sensor_noise.sample_rate_hz")
    options = LoopOptions(quantum=spec.encoder_resolution_nm * 1e-9,
                          saturation=None if sat is None else (sat.min, sat.max),
                          max_error=div.max_error_um * 1e-6, max_command=div.max_command,
                          max_state=div.max_state)
    return Experiment(spec.name or path.stem, 1.0 / spec.sample_rate_hz, options,
                      spec.sensor_noise.distribution, spec.sensor_noise.amplitude_um * 1e-6,
                      spec.computation_delay_samples, spec.feedforward, spec.seed, dict(refs),
                      dict(spec.runs), noise_hold=hold,
                      discretisation=spec.controller_discretisation, source=str(path))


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
        Move bounds of a scan (from :func:`~cloc_cli.trajectory.solve_bounds`).
    feedforward, sensor_noise : bool
        Whether this run uses feedforward and sensor noise.
    """

    name: str
    t: np.ndarray
    derivatives: np.ndarray
    trajectory: Trajectory
    window_start: float
    bounds: Bounds | None
    feedforward: bool
    sensor_noise: bool

    @property
    def r(self) -> np.ndarray:
        return self.derivatives[0]


def build_reference(experiment: Experiment, name: str,
                    duration: float | None = None) -> ReferenceSignal:
    """Sample reference ``name`` of ``experiment`` (``duration`` overrides the spec, s)."""
    if name not in experiment.references:
        raise SpecError(f"expected a reference one of {sorted(experiment.references)}; found "
                        f"{name!r}", key_path="--reference")
    if duration is not None and not (math.isfinite(duration) and duration > 0):
        raise SpecError(f"expected a positive duration; found {duration!r}", key_path="--duration")
    ref = experiment.references[name]
    run = experiment.run_spec(name)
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
    else:
        traj = constant_reference(ref.value_um * 1e-6, duration)
        window = 0.0
    n = int(round(duration / experiment.sample_time))
    if n < 2:
        raise SpecError(f"expected a duration of at least 2 samples; found {duration!r} s",
                        key_path="duration_s")
    t = np.arange(n) * experiment.sample_time
    return ReferenceSignal(name, t, traj.evaluate(t), traj, min(window, t[-1]), bounds,
                           run.feedforward, run.sensor_noise)


def feedforward_signal(plant: Plant, experiment: Experiment, ref: ReferenceSignal) -> np.ndarray:
    """Feedforward command at the samples, shape (K,) (zeros when off for this run)."""
    spec = experiment.feedforward
    if not ref.feedforward or spec.type == "none":
        return np.zeros(ref.t.size)
    if spec.type == "exact_inverse":
        return exact_feedforward(plant, ref.derivatives)
    F = inverse_feedforward(plant, spec.poles_hz)
    num = np.atleast_1d(np.squeeze(F.num[0][0]))
    den = np.atleast_1d(np.squeeze(F.den[0][0]))
    # the continuous F on the reference interpolated linearly between samples (first-order-hold
    # equivalent: exact for the piecewise-linear interpolant, error O(T^2 r'') otherwise)
    num_d, den_d, _ = scipy.signal.cont2discrete((num, den), experiment.sample_time, "foh")
    return scipy.signal.lfilter(np.ravel(num_d), np.ravel(den_d), ref.r)


def _plant_key(plant: Plant) -> bytes:
    s = plant.system
    return b"" if s is None else b"|".join(np.ascontiguousarray(v).tobytes()
                                           for v in (s.A, s.B, s.C))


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


# --------------------------------------------------------------------------------------------
# runs and metrics


@dataclass(frozen=True)
class RunMetrics:
    """Metrics of one run over the window ``[window_start, end]`` (nm).

    ``rms_error_nm`` / ``max_error_nm`` are None when the run diverged.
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

    def row(self) -> dict:
        return {"name": self.name, "reference": self.reference,
                "rms_error_nm": self.rms_error_nm, "max_error_nm": self.max_error_nm,
                "resets": self.resets, "window_start_s": self.window_start_s,
                "status": self.status, "diverged_at_s": self.diverged_at_s,
                "base_linear_stable": self.base_linear_stable,
                "discrete_base_spectral_radius": self.discrete_spectral_radius}


METRIC_COLUMNS = ("name", "reference", "rms_error_nm", "max_error_nm", "resets",
                  "window_start_s", "status", "diverged_at_s", "base_linear_stable",
                  "discrete_base_spectral_radius")
TIMESERIES_COLUMNS = ("t", "r", "y", "y_measured", "e", "u", "reset")


@dataclass(frozen=True)
class RunResult:
    """One controller on one reference."""

    name: str
    label: str
    reference: ReferenceSignal
    result: SimulationResult
    metrics: RunMetrics

    def rows(self):
        """Time-series rows in :data:`TIMESERIES_COLUMNS` order (SI units, reset 0/1)."""
        s = self.result
        return zip(s.t.tolist(), s.r.tolist(), s.y.tolist(), s.y_measured.tolist(),
                   s.e.tolist(), s.u.tolist(), s.reset.astype(int).tolist(), strict=True)


def run_controller(name: str, controller: ResetSystem, plant: Plant, experiment: Experiment,
                   ref: ReferenceSignal, seed: int | None = None, label: str | None = None,
                   u_ff: np.ndarray | None = None) -> RunResult:
    """Simulate ``controller`` on ``plant`` for reference ``ref``.

    Parameters
    ----------
    name : str
        File-safe name (e.g. the spec's file stem).
    controller : ResetSystem
        Compiled controller.
    plant : Plant
    experiment : Experiment
    ref : ReferenceSignal
        From :func:`build_reference`.
    seed : int, optional
        Noise seed (default: the experiment's).
    label : str, optional
        Display name (default ``name``).
    u_ff : ndarray, shape (K,), optional
        Precomputed :func:`feedforward_signal` (computed when omitted).
    """
    seed = experiment.seed if seed is None else int(seed)
    loop = discretise_loop(plant, controller, experiment.sample_time, experiment.delay,
                           experiment.discretisation)
    if u_ff is None:
        u_ff = feedforward_signal(plant, experiment, ref)
    K = ref.t.size
    noise = sensor_noise(experiment, K, seed) if ref.sensor_noise else np.zeros(K)
    result = simulate(loop, ref.r, u_ff, noise, experiment.options)
    base_stable = close_loop(plant, controller).base_linear_stable
    metrics = compute_metrics(name, ref, result, base_stable, loop.base_linear_spectral_radius())
    return RunResult(name, label or name, ref, result, metrics)


def compute_metrics(name: str, ref: ReferenceSignal, result: SimulationResult,
                    base_linear_stable: bool, spectral_radius: float) -> RunMetrics:
    """RMS and max |e| (nm) and reset count over ``t >= ref.window_start``."""
    if result.diverged:
        return RunMetrics(name, ref.name, None, None, int(result.reset.sum()), ref.window_start,
                          "diverged", result.diverged_at, base_linear_stable, spectral_radius)
    mask = result.t >= ref.window_start - 1e-12
    e = result.e[mask]
    return RunMetrics(name, ref.name, float(np.sqrt(np.mean(e**2)) * 1e9),
                      float(np.max(np.abs(e)) * 1e9), int(result.reset[mask].sum()),
                      ref.window_start, "ok", None, base_linear_stable, spectral_radius)


# --------------------------------------------------------------------------------------------
# Table II


TABLE2_COLUMNS = ("ref1_rms_nm", "ref1_max_nm", "ref2_rms_nm", "ref2_max_nm", "ref3_rms_nm",
                  "ref3_max_nm", "steady_max_nm")
#: (reference key, metric) behind each Table II column
TABLE2_SOURCES = {"ref1_rms_nm": ("1", "rms"), "ref1_max_nm": ("1", "max"),
                  "ref2_rms_nm": ("2", "rms"), "ref2_max_nm": ("2", "max"),
                  "ref3_rms_nm": ("3", "rms"), "ref3_max_nm": ("3", "max"),
                  "steady_max_nm": ("steady", "max")}
#: Table II of the paper (nm, measured on the Spyder stage), rows in the paper's order.
PAPER_TABLE2 = {
    "PID": (154.97, 500, 191.18, 700, 429.37, 1100, 1400),
    "CgLp-PID (GFORE)": (144.23, 500, 188.83, 600, 344.29, 1100, 800),
    "CgLp-PI (GSORE)": (133.53, 500, 170.42, 600, 297.05, 900, 1400),
    "CLOC-PI 1": (133.02, 500, 168.23, 600, 314.30, 1000, 1400),
    "CLOC-PI 2": (125.03, 500, 149.11, 500, 266.68, 1000, 1300),
}


@dataclass(frozen=True)
class Table2Result:
    """Simulated Table II beside the paper's.

    Attributes
    ----------
    controllers : tuple of str
        Display names, in row order.
    simulated : ndarray, shape (n, 7)
        Our values (nm) in :data:`TABLE2_COLUMNS` order; NaN where a run diverged.
    paper : ndarray, shape (n, 7)
        The paper's values (NaN for a controller not in the paper).
    kendall_tau : ndarray, shape (7,)
        Kendall tau-b between simulated and published values per column (NaN when undefined,
        e.g. all published values tied).
    runs : dict of str to list of RunResult
        All runs, keyed by reference.
    """

    controllers: tuple[str, ...]
    simulated: np.ndarray
    paper: np.ndarray
    kendall_tau: np.ndarray
    runs: dict

    def diverged(self) -> list[tuple[str, str, float]]:
        """(controller, reference, time) of every divergent run."""
        return [(r.label, key, r.result.diverged_at) for key, runs in self.runs.items()
                for r in runs if r.result.diverged]


def kendall_tau(a: np.ndarray, b: np.ndarray) -> float:
    """Kendall tau-b of two value vectors (NaN entries dropped; NaN if undefined)."""
    ok = np.isfinite(a) & np.isfinite(b)
    if ok.sum() < 2 or np.ptp(a[ok]) == 0 or np.ptp(b[ok]) == 0:
        return float("nan")
    # rounded: tau is a ratio of small integers; 12 digits keep -0.5 from printing as -0.49999...
    return round(float(scipy.stats.kendalltau(a[ok], b[ok]).statistic), 12)


def table2(controllers: list[tuple[str, str, ResetSystem, Plant]], experiment: Experiment,
           seed: int | None = None) -> Table2Result:
    """Run every controller on references 1, 2, 3 and steady state; build Table II.

    Parameters
    ----------
    controllers : list of (name, label, compiled controller, plant)
        ``label`` is matched against :data:`PAPER_TABLE2`.
    experiment : Experiment
        Must define references ``"1"``, ``"2"``, ``"3"`` and ``"steady"``.
    seed : int, optional
    """
    keys = ("1", "2", "3", "steady")
    missing = [k for k in keys if k not in experiment.references]
    if missing:
        raise SpecError(f"expected references {list(keys)} for Table II; found "
                        f"{sorted(experiment.references)}", file=experiment.source)
    refs = {k: build_reference(experiment, k) for k in keys}
    runs: dict[str, list[RunResult]] = {k: [] for k in keys}
    ff_cache: dict[tuple[bytes, str], np.ndarray] = {}
    for name, label, system, plant in controllers:
        for k in keys:
            ff_key = (_plant_key(plant), k)
            if ff_key not in ff_cache:
                ff_cache[ff_key] = feedforward_signal(plant, experiment, refs[k])
            runs[k].append(run_controller(name, system, plant, experiment, refs[k], seed, label,
                                          ff_cache[ff_key]))
    n = len(controllers)
    simulated = np.full((n, len(TABLE2_COLUMNS)), np.nan)
    for j, col in enumerate(TABLE2_COLUMNS):
        key, metric = TABLE2_SOURCES[col]
        for i, run in enumerate(runs[key]):
            m = run.metrics
            value = m.rms_error_nm if metric == "rms" else m.max_error_nm
            simulated[i, j] = np.nan if value is None else value
    labels = tuple(label for _, label, _, _ in controllers)
    paper = np.array([PAPER_TABLE2.get(lab, (np.nan,) * 7) for lab in labels], dtype=float)
    taus = np.array([kendall_tau(simulated[:, j], paper[:, j])
                     for j in range(len(TABLE2_COLUMNS))])
    return Table2Result(labels, simulated, paper, taus, runs)
