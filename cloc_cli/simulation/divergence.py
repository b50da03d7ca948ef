"""Scale-free divergence bounds of a run (issue 19 item 2).

A run is *diverged* when one of three quantities leaves its own scale by a stated factor
(the experiment spec's ``divergence`` section):

* the error ``|r - y_q|`` beyond ``error_factor`` times the **error scale**: the largest of the
  reference's peak ``|r|``, the encoder resolution and the sensor-noise amplitude of the run
  (m; with none of them the error is not bounded on its own);
* the feedback command ``|v - u_ff|`` beyond ``command_factor`` times the **command scale**: the
  actuator's range ``max(|u_min|, |u_max|)`` when the command saturates, else the larger of the
  feedforward's peak and the error scale times the controller's largest gain above a thousandth
  of the Nyquist frequency (plant input units);
* the loop state beyond ``state_factor`` in **reachability coordinates**: state ``i`` of the
  controller is divided by ``e_s sqrt(K W_c[i, i])`` and state ``i`` of the plant by
  ``u_s sqrt(K W_p[i, i])``, where ``W`` is the finite-horizon reachability Gramian
  ``sum_{k < K} Phi^k Gamma Gamma^T Phi^T^k`` of that block over the run's ``K`` samples and
  ``e_s``, ``u_s`` the scales above. By Cauchy-Schwarz no input within its scale can drive a
  coordinate beyond 1 within the run, whatever the units or the (diagonal) scaling of the
  realisation: a nm plant with an A command and a m plant with a mA command give the same
  verdict. A state no input reaches (``W[i, i] = 0``) has weight 0 (its growth shows in the
  error).

Absolute caps (``max_error_um``, ``max_command``) may be added in the spec; the bound used is
then the smaller one. A non-finite value always counts as divergence.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from .discrete import DiscreteLoop
from .loop import LoopOptions

#: points of the frequency grid of the controller's largest gain
_GAIN_POINTS = 400


def gramian_diagonal(phi: np.ndarray, gam: np.ndarray, samples: int) -> np.ndarray:
    """Diagonal of ``sum_{k < N} Phi^k G G^T (Phi^T)^k`` with ``N >= samples`` a power of two.

    Parameters
    ----------
    phi : (n, n)
    gam : (n,) or (n, m)
        Input columns.
    samples : int
        Horizon (samples); rounded up to a power of two (doubling:
        ``W_2N = W_N + Phi^N W_N Phi^N^T``), so the result bounds the Gramian of ``samples``.

    Returns
    -------
    ndarray, shape (n,)
        Non-negative; ``inf`` where the horizon overflows (an unstable block).
    """
    n = phi.shape[0]
    if n == 0:
        return np.zeros(0)
    g = np.asarray(gam, dtype=float).reshape(n, -1)
    W = g @ g.T
    P = phi.copy()
    N = 1
    with np.errstate(over="ignore", invalid="ignore"):
        while N < samples:
            W = W + P @ W @ P.T
            P = P @ P
            N *= 2
            if not np.all(np.isfinite(W)):
                break
    d = np.diag(W).copy()
    d[~np.isfinite(d)] = np.inf
    return np.maximum(d, 0.0)


def controller_peak_gain(loop: DiscreteLoop) -> float:
    """Largest ``|C(e^{j w T})|`` of the discrete base controller for ``w`` from a thousandth of
    the Nyquist frequency to Nyquist (log grid, 400 points; command per m)."""
    T = loop.sample_time
    w = np.geomspace(1e-3, 1.0, _GAIN_POINTS) * math.pi / T
    z = np.exp(1j * w * T)
    n = loop.c_c.size
    if n == 0:
        return abs(float(loop.d_c))
    eye = np.eye(n)
    gains = np.empty(w.size)
    for i, zi in enumerate(z):
        try:
            x = np.linalg.solve(zi * eye - loop.phi_c, loop.gam_c)
        except np.linalg.LinAlgError:
            gains[i] = np.inf
            continue
        gains[i] = abs(loop.c_c @ x + loop.d_c)
    finite = gains[np.isfinite(gains)]
    return float(finite.max()) if finite.size else float("inf")


def error_scale(r: np.ndarray, quantum: float, noise_amplitude: float) -> float:
    """The run's error scale (m): peak ``|r|``, encoder resolution, noise amplitude."""
    return float(max(np.max(np.abs(r)) if r.size else 0.0, quantum, noise_amplitude))


def command_scale(loop: DiscreteLoop, options: LoopOptions, u_ff: np.ndarray | None,
                  e_scale: float) -> float:
    """The run's command scale (plant input units), see the module docstring."""
    if options.saturation is not None:
        return float(max(abs(options.saturation[0]), abs(options.saturation[1])))
    peak_ff = float(np.max(np.abs(u_ff))) if u_ff is not None and u_ff.size else 0.0
    return max(peak_ff, e_scale * controller_peak_gain(loop))


def divergence_options(options: LoopOptions, loop: DiscreteLoop, r: np.ndarray,
                       u_ff: np.ndarray | None, noise_amplitude: float, *,
                       error_factor: float, command_factor: float, state_factor: float,
                       max_error: float | None = None,
                       max_command: float | None = None) -> LoopOptions:
    """``options`` with the scale-free bounds of this run (module docstring).

    Parameters
    ----------
    options : LoopOptions
        Quantisation, saturation and anti-windup of the experiment (its bounds are replaced).
    loop : DiscreteLoop
    r : ndarray, shape (K,)
        The run's reference (m).
    u_ff : ndarray, shape (K,) or None
        The run's feedforward.
    noise_amplitude : float
        Sensor-noise amplitude of the run (m; 0 without noise).
    error_factor, command_factor, state_factor : float
        The spec's factors.
    max_error, max_command : float, optional
        Absolute caps (m, plant input units).

    Returns
    -------
    LoopOptions
        With ``max_error``, ``max_command``, ``max_state`` (on the weighted norm),
        ``state_weights``, ``error_scale`` and ``command_scale`` set.
    """
    K = max(int(r.size), 1)
    e_s = error_scale(r, options.quantum, noise_amplitude)
    u_s = command_scale(loop, options, u_ff, e_s)
    bound_e = error_factor * e_s if e_s > 0 else math.inf
    bound_u = command_factor * u_s if u_s > 0 and math.isfinite(u_s) else math.inf
    if max_error is not None:
        bound_e = min(bound_e, max_error)
    if max_command is not None:
        bound_u = min(bound_u, max_command)
    gam_p = np.column_stack([loop.gam_p, loop.gam_p_prev]) if loop.fractional else loop.gam_p
    weights = []
    for phi, gam, scale in ((loop.phi_c, loop.gam_c, e_s), (loop.phi_p, gam_p, u_s)):
        d = gramian_diagonal(phi, gam, K)
        with np.errstate(divide="ignore", invalid="ignore"):
            size = scale * np.sqrt(K * d)
            w = np.where((size > 0) & np.isfinite(size), 1.0 / size, 0.0)
        weights.append(w)
    w = np.concatenate(weights)
    return replace(options, max_error=float(bound_e), max_command=float(bound_u),
                   max_state=float(state_factor), state_weights=tuple(w.tolist()),
                   error_scale=e_s, command_scale=u_s)
