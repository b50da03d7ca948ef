"""Feedforward: the plant model inverted and made strictly proper, or the exact inverse from
trajectory derivatives.
"""

from __future__ import annotations

import math
import threading

import control
import numpy as np
import scipy.signal

from ..errors import AnalysisError, SpecError
from ..model.plant import Plant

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
        need = rel_deg + 1
        # short: callers (export) append their own advice within the 500-character limit
        raise SpecError(
            f"expected at least {need} feedforward poles; found {len(poles)}: model "
            f"{plant.name!r} has {den.size - 1} poles and {num.size - 1} zeros (relative degree "
            f"{rel_deg}); give feedforward.poles_hz {need} entries (about 10x the crossover) or "
            "feedforward.type: none", key_path="feedforward.poles_hz")
    zeros = np.roots(num) if num.size > 1 else np.zeros(0)
    if np.any(zeros.real >= 0):
        raise SpecError(f"expected a minimum-phase plant model to invert; found zeros "
                        f"{zeros.tolist()}", key_path="feedforward")
    filt = np.array([1.0])
    for w in poles:
        filt = np.polymul(filt, [1.0 / w, 1.0])
    return control.tf(den, np.polymul(num, filt))


def filtered_feedforward(plant: Plant, poles_hz, r, sample_time: float) -> np.ndarray:
    """The feedforward command ``F(s) r`` at the samples (:func:`inverse_feedforward`).

    The continuous ``F`` is applied to the reference interpolated linearly between samples
    (first-order-hold equivalent: exact for the piecewise-linear interpolant, error
    ``O(T^2 r'')`` otherwise). The one home of this filter (``cloc simulate``, ``cloc table2``,
    campaigns, and the periodic-reference runs of ``cloc predict``).

    Parameters
    ----------
    plant : Plant
        Minimum-phase model plant (the one the feedforward inverts).
    poles_hz : sequence of float
        Added real poles (Hz), see :func:`inverse_feedforward`.
    r : array_like, shape (K,)
        Reference at the samples (m).
    sample_time : float
        Sample time (s).

    Returns
    -------
    ndarray, shape (K,)
        Command (plant input units).
    """
    num_d, den_d = _discrete_filter(plant, tuple(float(f) for f in poles_hz), float(sample_time))
    return scipy.signal.lfilter(num_d, den_d, np.asarray(r, dtype=float))


#: discretised feedforward filters by (plant matrices, poles, sample time): the references of
#: one run set share them (Table II's three filtered references, each worker of a campaign),
#: and the conversion through python-control and ``cont2discrete`` was 13 ms of each call
_FILTERS: dict = {}
_FILTERS_SIZE = 32
_FILTERS_LOCK = threading.Lock()  # dask workers run tasks in threads


def _discrete_filter(plant: Plant, poles_hz: tuple, sample_time: float):
    """``(num_d, den_d)`` of :func:`inverse_feedforward` discretised (first-order hold),
    read-only, computed once per plant, poles and sample time (the same numbers as computed
    each time)."""
    key = None if plant.system is None else (plant_key(plant), poles_hz, sample_time)
    with _FILTERS_LOCK:
        hit = _FILTERS.get(key) if key is not None else None
    if hit is not None:
        return hit
    F = inverse_feedforward(plant, poles_hz)
    num = np.atleast_1d(np.squeeze(F.num[0][0]))
    den = np.atleast_1d(np.squeeze(F.den[0][0]))
    num_d, den_d, _ = scipy.signal.cont2discrete((num, den), sample_time, "foh")
    out = (np.ravel(num_d).copy(), np.ravel(den_d).copy())
    for a in out:
        a.setflags(write=False)
    if key is not None:
        with _FILTERS_LOCK:
            if len(_FILTERS) >= _FILTERS_SIZE:
                _FILTERS.pop(next(iter(_FILTERS)))
            _FILTERS[key] = out
    return out


def plant_key(plant: Plant) -> bytes:
    """The model's matrices as bytes (empty for an FRF): what a feedforward of ``plant``
    depends on, the key of the caches of its filter and of its signals
    (:func:`cloc_cli.simulation.table2.table2`)."""
    s = plant.system
    return b"" if s is None else b"|".join(np.ascontiguousarray(v).tobytes()
                                           for v in (s.A, s.B, s.C, s.D))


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
