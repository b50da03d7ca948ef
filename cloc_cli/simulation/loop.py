"""The sampled loop engine: :func:`simulate` (numba kernel) and its plain-numpy reference step."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import SpecError
from .discrete import DiscreteLoop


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
        Divergence bound on the weighted norm ``sqrt(sum_i (w_i x_i)^2)`` of the loop state
        ``[x_c; x_p]`` (``w = state_weights``; the Euclidean norm without weights).
    anti_windup : {"none", "clamping", "back_calculation"}
        What the integrator states do while the command is clipped (see
        :mod:`cloc_cli.simulation.kernel`, step 5).
    tracking_time : float or None
        Back-calculation tracking time constant ``T_t`` (s).
    saturation_blocks_reset : bool
        No reset at a sample that follows a clipped command.
    state_weights : tuple of float or None
        Per-state weights of the state norm, controller states first (``n_c + n_p``), e.g. the
        scale-free ones of :func:`cloc_cli.simulation.divergence.divergence_options`; None: 1.
    error_scale, command_scale : float or None
        The scales the error and command bounds were set from (reported in divergence
        messages; None when the bounds are absolute).
    """

    quantum: float = 0.0
    saturation: tuple[float, float] | None = None
    max_error: float = 1e-3
    max_command: float = 1e6
    max_state: float = 1e12
    anti_windup: str = "none"
    tracking_time: float | None = None
    saturation_blocks_reset: bool = False
    state_weights: tuple | None = None
    error_scale: float | None = None
    command_scale: float | None = None

    def __post_init__(self):
        if self.anti_windup not in ANTI_WINDUP:
            raise SpecError(f"expected an anti-windup in {ANTI_WINDUP}; found "
                            f"{self.anti_windup!r}", key_path="saturation.anti_windup")
        if self.anti_windup == "back_calculation" and not (
                self.tracking_time is not None and math.isfinite(self.tracking_time)
                and self.tracking_time > 0):
            raise SpecError("expected a positive tracking time for back-calculation; found "
                            f"{self.tracking_time!r}", key_path="saturation.tracking_time_ms")


#: anti-windup choices, in the kernel's numbering (AW_NONE, AW_CLAMPING, AW_BACK_CALCULATION)
ANTI_WINDUP = ("none", "clamping", "back_calculation")


def anti_windup_gains(loop: DiscreteLoop, options: LoopOptions
                      ) -> tuple[int, np.ndarray, np.ndarray]:
    """Kernel arguments ``(aw_mode, aw_index, aw_gain)`` for ``loop`` under ``options``.

    Clamping uses ``g_i`` (its sign), back-calculation ``T / (T_t g_i)``. Raises
    :class:`SpecError` when anti-windup is asked for but the controller has no integrator
    whose static gain to the command is defined.
    """
    mode = ANTI_WINDUP.index(options.anti_windup)
    if options.saturation is None or mode == 0:
        return 0, np.zeros(0, dtype=np.int64), np.zeros(0)
    gains = loop.integrator_gains
    ok = np.isfinite(gains) & (gains != 0)
    if not np.any(ok):
        raise SpecError(f"expected a controller with an integrator (a pi block) for "
                        f"{options.anti_windup} anti-windup; found none",
                        key_path="saturation.anti_windup")
    index = np.array(loop.integrators, dtype=np.int64)[ok]
    g = gains[ok]
    if mode == 2:
        g = loop.sample_time / (options.tracking_time * g)
    return mode, index, np.ascontiguousarray(g)


@dataclass(frozen=True)
class SimulationResult:
    """Samples of one run, shape (K,) each (K = samples simulated; shorter when diverged).

    Attributes
    ----------
    t : time (s); r : reference (m); y : true position (m); y_measured : encoder + noise (m);
    e : error ``r - q round(y/q)`` (m); u : command applied at ``t`` (plant input units,
    after the saturation); reset : bool, a reset happened at ``t``.
    diverged_index : int or None
        Sample at which a divergence bound was exceeded.
    u_demand : command before the saturation (equal to ``u`` without one).
    saturation : (u_min, u_max) or None
        The limits the run had.
    diverged_by : {"error", "command", "state"} or None
        Which divergence bound was exceeded.
    diverged_value, diverged_bound : float or None
        The value that exceeded it and the bound (m for the error; plant input units for the
        command; the weighted state norm, see :class:`LoopOptions`).
    nonfinite_inputs : int
        Samples whose controller input was not finite (the controller held; see
        :mod:`cloc_cli.simulation.kernel`).
    """

    t: np.ndarray
    r: np.ndarray
    y: np.ndarray
    y_measured: np.ndarray
    e: np.ndarray
    u: np.ndarray
    reset: np.ndarray
    diverged_index: int | None = None
    u_demand: np.ndarray | None = None
    saturation: tuple[float, float] | None = None
    diverged_by: str | None = None
    diverged_value: float | None = None
    diverged_bound: float | None = None
    nonfinite_inputs: int = 0

    @property
    def clipped(self) -> np.ndarray:
        """bool, shape (K,): the command was clipped at ``t``."""
        if self.u_demand is None:
            return np.zeros(self.u.size, dtype=bool)
        return self.u != self.u_demand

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
    for name, v in (("reference", r), ("feedforward", u_ff)):
        if not np.all(np.isfinite(v)):
            raise SpecError(f"expected a finite {name} signal; found NaN or inf")
    # a non-finite noise sample is a faulted measurement: the controller holds at that sample
    return r, u_ff, noise


def simulate(loop: DiscreteLoop, r, u_ff=None, noise=None,
             options: LoopOptions = LoopOptions(), disturbance=None) -> SimulationResult:
    """Run the sampled-data reset loop with the numba kernel.

    Parameters
    ----------
    loop : DiscreteLoop
    r : array_like, shape (K,)
        Reference at the samples (m).
    u_ff : array_like, shape (K,), optional
        Feedforward command added to the controller output.
    noise : array_like, shape (K,), optional
        Sensor noise added after quantisation (m); a NaN or infinite sample is a faulted
        measurement (the controller holds, see :mod:`cloc_cli.simulation.kernel`).
    options : LoopOptions
    disturbance : array_like, shape (K,), optional
        A disturbance at the plant input (command units; after the saturation, without the
        command's delay), e.g. :func:`cloc_cli.simulation.disturbance.disturbance_signal`.

    Returns
    -------
    SimulationResult
        Starts from rest (all states zero). On divergence, truncated after the offending sample.
    """
    from .kernel import kernel_extras, select_kernel

    r, u_ff, noise = _check_signals(r, u_ff, noise)
    K = r.size
    y, ym, e, u, v = (np.empty(K) for _ in range(5))
    reset = np.zeros(K, dtype=np.uint8)
    sat = options.saturation
    aw_mode, aw_index, aw_gain = anti_windup_gains(loop, options)
    gam_prev = loop.gam_p_prev if loop.gam_p_prev is not None else np.zeros(loop.c_p.size)
    weights = state_weights(loop, options)
    dist, gam_d = _disturbance(loop, disturbance, K)
    info = np.zeros(3)
    block = bool(options.saturation_blocks_reset)
    extras = kernel_extras(dist is not None, aw_mode, aw_index, block)
    run_loop = select_kernel(loop.c_c.size, loop.c_p.size, int(loop.delay), bool(loop.fractional),
                             extras)
    k_div = run_loop(loop.phi_p, loop.gam_p, gam_prev, loop.c_p, loop.phi_c, loop.gam_c,
                     loop.c_c, loop.d_c, loop.has_reset,
                     np.ascontiguousarray(loop.reset_matrix.T), loop.reset_e, r, u_ff, noise,
                     float(options.quantum), int(loop.delay), bool(loop.fractional),
                     sat is not None, sat[0] if sat else 0.0, sat[1] if sat else 0.0,
                     aw_mode, aw_index, aw_gain, block,
                     float(options.max_error), float(options.max_command),
                     float(options.max_state), weights, dist is not None,
                     gam_d, dist if dist is not None else np.zeros(1), y, ym, e, u, v, reset,
                     info)
    return _result(loop, r, y, ym, e, u, reset.astype(bool), int(k_div), v, sat, info, options)


def _disturbance(loop: DiscreteLoop, disturbance, K: int):
    """(signal or None, its input vector ``Gamma_d``) for the kernel."""
    gam_d = loop.gam_p + (loop.gam_p_prev if loop.fractional else 0.0)
    if disturbance is None:
        return None, np.ascontiguousarray(gam_d)
    d = np.ascontiguousarray(disturbance, dtype=float).reshape(-1)
    if d.size != K or not np.all(np.isfinite(d)):
        raise SpecError(f"expected a finite disturbance of {K} samples; found {d.size} "
                        "samples or a NaN/inf")
    return d, np.ascontiguousarray(gam_d)


def state_weights(loop: DiscreteLoop, options: LoopOptions) -> np.ndarray:
    """The kernel's state weights (controller states first), shape (n_c + n_p,)."""
    n = loop.c_c.size + loop.c_p.size
    if options.state_weights is None:
        return np.ones(n)
    w = np.ascontiguousarray(options.state_weights, dtype=float).reshape(-1)
    if w.size != n or not np.all(np.isfinite(w)) or np.any(w < 0):
        raise SpecError(f"expected {n} finite non-negative state weights (controller states "
                        f"first); found {w.size}")
    return w


#: which bound the kernel's ``info[0]`` names
_DIVERGED_BY = (None, "error", "command", "state")


def _result(loop, r, y, ym, e, u, reset, k_div: int, v=None, sat=None, info=None,
            options: LoopOptions | None = None) -> SimulationResult:
    K = r.size if k_div < 0 else k_div + 1
    t = np.arange(K, dtype=float)  # then float(k) * T in place (an int arange: 10x slower)
    t *= loop.sample_time
    by = value = bound = None
    faults = 0
    if info is not None:
        faults = int(info[2])
        if k_div >= 0:
            by = _DIVERGED_BY[int(info[0])]
            value = float(info[1])
            bound = {"error": options.max_error, "command": options.max_command,
                     "state": options.max_state}[by]
    return SimulationResult(t, r[:K].copy(), y[:K], ym[:K], e[:K], u[:K], reset[:K],
                            None if k_div < 0 else k_div, None if v is None else v[:K], sat,
                            by, value, bound, faults)


@dataclass
class StepState:
    """State carried between samples by :func:`reference_step`."""

    xp: np.ndarray
    xc: np.ndarray
    u_prev: float = 0.0  # kept for callers of the old one-sample-delay step
    e_prev: float = 0.0
    history: list = field(default_factory=list)  # applied commands, newest last
    clipped_prev: bool = False
    held: tuple = (0.0, 0.0, 0.0)  # (u_fb, v, u) of the last finite sample, held on faults
    nonfinite: int = 0
    diverged_by: str | None = None
    diverged_value: float | None = None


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
                   u_ff_k: float, noise_k: float, ordered: bool = True,
                   d_k: float | None = None) -> tuple[tuple, bool]:
    """One sample of the loop in plain numpy (the specification of the numba kernel).

    ``ordered`` sums the products in the kernel's order (bit-for-bit comparisons); ``False``
    uses plain matrix products (the straightforward numpy loop of the benchmark).

    Updates ``state`` in place and returns ``((y, y_measured, e, u, reset, u_demand),
    diverged)`` for this sample (see :mod:`cloc_cli.simulation.kernel` for the order of
    operations).
    """
    y = 0.0
    for i in range(state.xp.size):  # the kernel's order, so both round alike
        y += loop.c_p[i] * state.xp[i]
    q = options.quantum
    yq = q * float(np.floor(y / q + 0.5)) if q > 0 else y
    ym = yq + noise_k
    e_ctrl = r_k - ym
    fault = not math.isfinite(e_ctrl)
    if fault:  # the controller holds (kernel docstring, step 2)
        state.nonfinite += 1
        reset = False
        u_fb, v, u = state.held
        clipped = state.clipped_prev
    else:
        reset = loop.has_reset and (e_ctrl == 0.0 or e_ctrl * state.e_prev < 0.0)
        if reset and options.saturation_blocks_reset and state.clipped_prev:
            reset = False
        if reset:
            state.xc = _columns(loop.reset_matrix, state.xc, loop.reset_e * e_ctrl, ordered)
        if ordered:
            u_fb = loop.d_c * e_ctrl
            for i in range(state.xc.size):
                u_fb += loop.c_c[i] * state.xc[i]
        else:
            u_fb = float(loop.c_c @ state.xc) + loop.d_c * e_ctrl
        v = u_fb + u_ff_k
        u = v
        if options.saturation is not None:
            u = min(max(v, options.saturation[0]), options.saturation[1])
        clipped = u != v
    out = (y, ym, r_k - yq, u, reset, v)
    if not abs(r_k - yq) <= options.max_error:
        state.diverged_by, state.diverged_value = "error", abs(r_k - yq)
        return out, True
    if not abs(u_fb) <= options.max_command:
        state.diverged_by, state.diverged_value = "command", abs(u_fb)
        return out, True
    if fault:
        xc_new = state.xc.copy()
    else:
        xc_new = _columns(loop.phi_c, state.xc, loop.gam_c * e_ctrl, ordered)
        if clipped:
            mode, index, gain = anti_windup_gains(loop, options)
            for i, a in zip(index.tolist(), gain.tolist(), strict=True):
                if mode == 1 and (xc_new[i] - state.xc[i]) * a * (v - u) > 0.0:
                    xc_new[i] = state.xc[i]
                elif mode == 2:
                    xc_new[i] += a * (u - v)
    state.xc = xc_new
    state.history.append(u)
    del state.history[:-(loop.delay + 2)]
    d = loop.delay
    u_a = state.history[-1 - d] if len(state.history) > d else 0.0
    start = loop.gam_p * u_a
    if loop.fractional:
        u_b = state.history[-2 - d] if len(state.history) > d + 1 else 0.0
        start = start + loop.gam_p_prev * u_b
    if d_k is not None:
        start = start + (loop.gam_p + (loop.gam_p_prev if loop.fractional else 0.0)) * d_k
    state.u_prev = u
    state.xp = _columns(loop.phi_p, state.xp, start, ordered)
    if not fault:
        state.e_prev = e_ctrl
        state.clipped_prev = clipped
        state.held = (u_fb, v, u)
    w = state_weights(loop, options)
    wx = w * np.concatenate([state.xc, state.xp])
    norm_sq = 0.0
    for x in wx.tolist():  # the kernel's order
        norm_sq += x * x
    if not norm_sq <= options.max_state * options.max_state:  # inf, not an error
        state.diverged_by, state.diverged_value = "state", math.sqrt(norm_sq)
        return out, True
    return out, False


def simulate_reference(loop: DiscreteLoop, r, u_ff=None, noise=None,
                       options: LoopOptions = LoopOptions(), ordered: bool = True,
                       disturbance=None) -> SimulationResult:
    """:func:`simulate` as a Python loop over :func:`reference_step` (slow; tests, benchmarks)."""
    r, u_ff, noise = _check_signals(r, u_ff, noise)
    K = r.size
    dist, _ = _disturbance(loop, disturbance, K)
    cols = np.empty((K, 5))
    reset = np.zeros(K, dtype=bool)
    state = StepState(np.zeros(loop.c_p.size), np.zeros(loop.c_c.size))
    k_div = -1
    for k in range(K):
        (y, ym, e, u, res, v), bad = reference_step(loop, options, state, r[k], u_ff[k],
                                                    noise[k], ordered,
                                                    None if dist is None else dist[k])
        cols[k] = (y, ym, e, u, v)
        reset[k] = res
        if bad:
            k_div = k
            break
    code = (None, "error", "command", "state").index(state.diverged_by) if k_div >= 0 else 0
    info = np.array([code, state.diverged_value or 0.0, state.nonfinite], dtype=float)
    return _result(loop, r, cols[:, 0], cols[:, 1], cols[:, 2], cols[:, 3], reset, k_div,
                   cols[:, 4], options.saturation, info, options)
