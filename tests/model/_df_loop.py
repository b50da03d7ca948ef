"""The DF/HOSIDF formulas evaluated one frequency at a time: the test and benchmark oracle.

This is how the MATLAB scripts of the field evaluate the formulas (one ``expm`` and inverse per
point, all states); independent of :func:`cloc_cli.model.df.describing_function`'s reduced,
batched path. Moved out of the package (issue 18 item 8): only tests and ``bench_df`` use it.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from cloc_cli.model.df import _check_harmonics, check_frequencies
from cloc_cli.model.system import ResetSystem


def describing_function_loop(system: ResetSystem, omega, harmonics=(1,)) -> np.ndarray:
    """Straightforward per-frequency evaluation (one ``expm`` and inverse per point).

    This is how the MATLAB scripts of the field evaluate the formulas; kept as an independent
    reference for tests and benchmarks. Returns ``values`` of shape (K, H); no validity check.
    """
    omega = check_frequencies(omega)
    harmonics = _check_harmonics(harmonics)
    n = system.n_states
    A, B, C, D = system.A, system.B, system.C, system.D
    A_R = np.diag(system.a_r)
    eye = np.eye(n)
    out = np.zeros((omega.size, harmonics.size), dtype=complex)
    for k, w in enumerate(omega):
        E = scipy.linalg.expm(np.pi / w * A)
        Lam_inv = np.linalg.inv(w**2 * eye + A @ A)
        Delta = eye + E
        Gamma_R = np.linalg.inv(eye + A_R @ E) @ A_R @ Delta @ Lam_inv
        Theta = -(2 * w**2 / np.pi) * Delta @ (Gamma_R - Lam_inv)
        for h, nh in enumerate(harmonics):
            if nh == 1:
                out[k, h] = C @ np.linalg.inv(1j * w * eye - A) @ (eye + 1j * Theta) @ B + D
            elif nh % 2 == 1:
                out[k, h] = C @ np.linalg.inv(1j * nh * w * eye - A) @ (1j * Theta) @ B
    return out
