"""Steady-state harmonics of a reset system by exact time-domain simulation.

An independent path to the DF/HOSIDF: drive the element with ``sin(w t)``, integrate exactly
between the known zero crossings ``t_k = k pi / w`` (matrix exponential of the system augmented
with the sine generator), apply ``A_R`` at each crossing, iterate the half-period map until the
response is periodic, then take the Fourier coefficients of one period by composite Simpson
quadrature on each smooth half-period (the output jumps only at the crossings, which are segment
ends). Used to verify :func:`cloc_cli.df.describing_function`.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from .errors import AnalysisError
from .system import ResetSystem


def simulated_harmonics(system: ResetSystem, omega: float, harmonics=(1, 3, 5),
                        samples_per_half_period: int = 4096, tol: float = 1e-13,
                        max_half_periods: int = 200_000) -> np.ndarray:
    """Fourier coefficients of the periodic steady-state output for input ``sin(omega t)``.

    Parameters
    ----------
    system : ResetSystem
    omega : float
        Input angular frequency (rad/s).
    harmonics : sequence of int, shape (H,)
    samples_per_half_period : int
        Even number of Simpson intervals per half period.
    tol : float
        Convergence tolerance on the post-reset state (relative to its size).

    Returns
    -------
    ndarray of complex, shape (H,)
        ``G_n`` such that harmonic ``n`` of the output is ``|G_n| sin(n w t + arg G_n)``.
    """
    n = system.n_states
    M = samples_per_half_period
    if M % 2:
        raise ValueError("samples_per_half_period must be even (Simpson's rule)")
    # augmented state z = [x; sin(wt); cos(wt)]
    aug = np.zeros((n + 2, n + 2))
    aug[:n, :n] = system.A
    aug[:n, n] = system.B
    aug[n, n + 1] = omega
    aug[n + 1, n] = -omega
    half = np.pi / omega
    step = scipy.linalg.expm(aug * (half / M))
    half_map = np.linalg.matrix_power(step, M)
    a_r = system.a_r
    x = np.zeros(n)
    sign = 1.0  # sin(wt) at t_k = k pi / w: cos(w t_k) = (-1)^k
    converged = False
    for k in range(max_half_periods):
        z = half_map @ np.concatenate([x, [0.0, sign]])
        x_new = a_r * z[:n]
        sign = -sign
        if k % 2 == 1:  # compare over full periods (the cycle may be half-wave symmetric)
            scale = max(1.0, np.max(np.abs(x_new)))
            if np.max(np.abs(x_new - x_full)) <= tol * scale:
                converged = True
                x = x_new
                break
            x_full = x_new
        elif k == 0:
            x_full = np.full(n, np.inf)
        x = x_new
        if not np.all(np.isfinite(x)):
            break
    if not converged:
        raise AnalysisError(f"no periodic steady state reached at omega = {omega} rad/s")
    # now t = t_k with sign = cos(w t_k); integrate one full period from here
    h = np.asarray(harmonics, dtype=int)
    coeff = np.zeros(h.size, dtype=complex)
    t_start = (k + 1) * half
    weights = np.ones(M + 1)
    weights[1:-1:2] = 4
    weights[2:-1:2] = 2
    weights *= (half / M) / 3
    for seg in range(2):
        z = np.concatenate([x, [0.0, sign]])
        traj = np.empty((M + 1, n + 2))
        traj[0] = z
        for i in range(M):
            z = step @ z
            traj[i + 1] = z
        y = traj[:, :n] @ system.C + system.D * traj[:, n]
        t = t_start + seg * half + np.arange(M + 1) * (half / M)
        coeff += (np.exp(-1j * np.multiply.outer(h, omega * t)) * y) @ weights
        x = a_r * traj[-1, :n]
        sign = -sign
    period = 2 * half
    c_n = 2.0 / period * coeff  # y ~ Re(c_n) cos + ... : y = sum |G| sin(n w t + phi)
    # y_n(t) = Re(c_n e^{j n w t}) = |G_n| sin(n w t + arg G_n)  =>  G_n = j c_n
    return 1j * c_n
