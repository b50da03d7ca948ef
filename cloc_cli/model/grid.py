"""Frequency grids (numpy only: importable before the computation modules, so a bad option is
refused before scipy is imported)."""

from __future__ import annotations

import numpy as np

from ..errors import ParameterError

#: Highest frequency a command evaluates (Hz): far above any motion stage, far below where the
#: describing function's ``omega**2`` terms overflow in double precision (about 1e150 Hz).
MAX_FREQ_HZ = 1.0e12


def log_grid(fmin_hz: float = 1.0, fmax_hz: float = 1.0e4, points: int = 600) -> np.ndarray:
    """Log grid in rad/s between ``fmin_hz`` and ``fmax_hz`` (Hz), ``points`` points, shape
    (points,); :class:`ParameterError` naming ``fmin_hz/fmax_hz`` or ``points``."""
    if not (np.isfinite(fmin_hz) and np.isfinite(fmax_hz) and 0 < fmin_hz < fmax_hz):
        raise ParameterError("fmin_hz/fmax_hz",
                             f"expected 0 < fmin < fmax; found fmin={fmin_hz}, fmax={fmax_hz}")
    if fmax_hz > MAX_FREQ_HZ:
        raise ParameterError("fmin_hz/fmax_hz",
                             f"expected fmax at most {MAX_FREQ_HZ:g} Hz; found fmax={fmax_hz}")
    if points < 2:
        raise ParameterError("points", f"expected at least 2 points; found {points}")
    return 2 * np.pi * np.logspace(np.log10(fmin_hz), np.log10(fmax_hz), int(points))
