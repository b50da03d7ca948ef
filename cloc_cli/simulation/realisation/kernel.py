"""Numba kernel: a discrete controller alone, driven by a recorded error sequence.

The controller part of :func:`cloc_cli.simulation.kernel.run_loop`, with the same operations in
the same order (so in float64 it reproduces the loop's command bit for bit), compiled for float64
or float32 arrays: in float32 every operation rounds to float32, as the generated
single-precision C does. :func:`cloc_cli.simulation.realisation.replay.replay_reference` is the
plain Python specification.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def run_controller(phi, gam, c, d, reset_m, reset_e, saturate, u_min, u_max, has_reset,
                   aw_mode, aw_index, aw_gain, block_reset, e, u_ff, u_out, u_fb_out,
                   terms_out, reset_out, fault_out):  # pragma: no cover - compiled
    """Run ``K = e.size`` samples from rest; write the outputs in place; return the faults.

    Parameters
    ----------
    phi : (n, n); gam, c : (n,); d : scalar
        ``x+ = phi x + gam e``, ``u_fb = c x + d e``.
    reset_m : (n, n); reset_e : (n,)
        Reset ``x <- reset_m x + reset_e e``.
    saturate : bool; u_min, u_max : scalar
    has_reset : bool
    aw_mode : int
        0 none, 1 clamping, 2 back-calculation (:mod:`cloc_cli.simulation.kernel`).
    aw_index : (m,) int64; aw_gain : (m,)
        Integrator states and their anti-windup gains.
    block_reset : bool
        No reset at a sample after a clipped command.
    e, u_ff : (K,)
        Controller error and feedforward, in the arithmetic's dtype; a non-finite ``e`` holds
        the state, ``e_prev``, the clipped flag and the command, and counts a fault.
    u_out : (K,)
        Command ``u_fb + u_ff``, saturated.
    u_fb_out : (K,)
        Feedback command ``d e + sum_i c[i] x[i]``.
    terms_out : (K,)
        ``|d e| + sum_i |c[i] x[i]|``: with ``u_fb_out``, how much the output sum cancels.
    reset_out, fault_out : (K,) uint8

    Returns
    -------
    int
        Samples held for a non-finite ``e``.
    """
    n = c.size
    x = np.zeros(n, dtype=c.dtype)
    x_new = np.zeros(n, dtype=c.dtype)
    # arrays, so that the products below stay in the dtype: e_prev, last u, u_fb, terms
    last = np.zeros(4, dtype=c.dtype)
    clipped_prev = False
    faults = 0
    for k in range(e.size):
        ek = e[k]
        if not (ek - ek == 0.0):  # NaN or inf
            faults += 1
            u_out[k] = last[1]
            u_fb_out[k] = last[2]
            terms_out[k] = last[3]
            reset_out[k] = 0
            fault_out[k] = 1
            continue
        reset = has_reset and (ek == 0.0 or ek * last[0] < 0.0)
        if reset and block_reset and clipped_prev:
            reset = False
        if reset:
            for i in range(n):
                x_new[i] = reset_e[i] * ek
            for j in range(n):
                xj = x[j]
                for i in range(n):
                    x_new[i] += reset_m[i, j] * xj
            for i in range(n):
                x[i] = x_new[i]
        u_fb = d * ek
        terms = abs(u_fb)
        for i in range(n):
            u_fb += c[i] * x[i]
            terms += abs(c[i] * x[i])
        v = u_fb + u_ff[k]
        u = v
        if saturate:
            u = min(max(v, u_min), u_max)
        clipped = u != v
        u_out[k] = u
        u_fb_out[k] = u_fb
        terms_out[k] = terms
        reset_out[k] = 1 if reset else 0
        fault_out[k] = 0
        for i in range(n):
            x_new[i] = gam[i] * ek
        for j in range(n):
            xj = x[j]
            for i in range(n):
                x_new[i] += phi[i, j] * xj
        if clipped and aw_mode != 0:
            for m in range(aw_index.size):
                i = aw_index[m]
                if aw_mode == 1:
                    if (x_new[i] - x[i]) * aw_gain[m] * (v - u) > 0.0:
                        x_new[i] = x[i]
                else:
                    x_new[i] += aw_gain[m] * (u - v)
        for i in range(n):
            x[i] = x_new[i]
        last[0] = ek
        last[1] = u
        last[2] = u_fb
        last[3] = terms
        clipped_prev = clipped
    return faults
