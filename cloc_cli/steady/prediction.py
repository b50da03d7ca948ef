"""Closed-loop steady state of a reset loop over a frequency grid: exact where it can be, HOSISF
where it cannot (:func:`predict_steady_state`, the computation of ``cloc predict``).

The HOSISF (:mod:`.hosisf`, vectorised, any plant) is evaluated on the whole grid and, for
model plants, the exact periodic orbit (:mod:`.orbit`) at every frequency, started from the
HOSISF's reset instants. ``method="auto"`` answers each frequency with the exact orbit where it
converged to an attracting steady state and with the HOSISF elsewhere, and says which.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import ParameterError
from ..model.closedloop import close_loop
from ..model.df import check_frequencies
from ..model.plant import as_plant
from ..model.system import ResetSystem, from_linear
from ..parallel import map_chunks
from .flow import check_orbit_work
from .hosisf import INPUTS, Hosisf, hosisf
from .orbit import PeriodicOrbit, periodic_orbit

METHODS = ("auto", "exact", "hosisf")


@dataclass(frozen=True)
class SteadyStatePrediction:
    """Per-unit closed-loop steady state on a frequency grid.

    Attributes
    ----------
    omega : ndarray, shape (K,)
        Input angular frequencies (rad/s).
    input : {"reference", "disturbance"}
    harmonics : ndarray of int, shape (H,)
        Harmonic orders reported (``error`` columns).
    method : ndarray of str, shape (K,)
        Which path answered each row: ``"exact"`` or ``"hosisf"`` (``""``: neither).
    error : ndarray of complex, shape (K, H)
        Error harmonics per unit input (sine convention, REFERENCE.md).
    peak_error, rms_error, peak_command : ndarray, shape (K,)
        Per unit input amplitude.
    resets_per_period : ndarray, shape (K,)
        From the exact orbit (resets over the orbit / ``k``); 2 on HOSISF rows (its assumption).
    period_multiple : ndarray of int, shape (K,)
        ``k`` of a period-``k`` response (1 on HOSISF rows).
    linear_sensitivity : ndarray of complex, shape (K,)
        The base linear loop's response (reset ignored).
    hosisf : Hosisf
        The full HOSISF result (all odd harmonics of its reconstruction).
    orbits : tuple of PeriodicOrbit or None, shape (K,)
        Exact orbits (None where not computed).
    """

    omega: np.ndarray
    input: str
    harmonics: np.ndarray
    method: np.ndarray
    error: np.ndarray
    peak_error: np.ndarray
    rms_error: np.ndarray
    peak_command: np.ndarray
    resets_per_period: np.ndarray
    period_multiple: np.ndarray
    linear_sensitivity: np.ndarray
    hosisf: Hosisf
    orbits: tuple = field(default=())

    @property
    def freq_hz(self) -> np.ndarray:
        return self.omega / (2 * np.pi)

    def harmonic(self, n: int) -> np.ndarray:
        idx = np.flatnonzero(self.harmonics == n)
        if idx.size == 0:
            raise KeyError(f"harmonic {n} was not computed (have {self.harmonics.tolist()})")
        return self.error[:, idx[0]]

    @property
    def exact_status(self) -> np.ndarray:
        """Per row: the exact path's status (``"converged"``, ``"unstable"``,
        ``"no-convergence"``) or ``""`` where it was not run."""
        return np.array([o.status if o is not None else "" for o in self.orbits] if
                        self.orbits else [""] * self.omega.size)

    @property
    def max_multiplier(self) -> np.ndarray:
        """Largest modulus of the orbit's multipliers (NaN where no exact orbit)."""
        return np.array([o.max_multiplier if o is not None and o.status != "no-convergence"
                         else np.nan for o in self.orbits] if self.orbits else
                        np.full(self.omega.size, np.nan))

    @property
    def multiplier_accuracy(self) -> np.ndarray:
        """How far :attr:`max_multiplier` moves over one Newton step at the orbit (absolute; NaN
        where no exact orbit or the step failed)."""
        return np.array([o.multiplier_accuracy if o is not None and o.status != "no-convergence"
                         else np.nan for o in self.orbits] if self.orbits else
                        np.full(self.omega.size, np.nan))

    def hosisf_relative_errors(self):
        """HOSISF against the exact orbit: ``(|S1|, peak)`` relative errors, shape (K,) each
        (NaN where no attracting exact orbit)."""
        s1, pk = np.full(self.omega.size, np.nan), np.full(self.omega.size, np.nan)
        for i, o in enumerate(self.orbits):
            if o is not None and o.converged:
                s1[i] = abs(abs(self.hosisf.error[i, 0]) / abs(o.harmonic(1)) - 1)
                pk[i] = abs(self.hosisf.peak_error[i] / o.peak_error - 1)
        return s1, pk


def _check_harmonics(harmonics) -> np.ndarray:
    h = np.atleast_1d(np.asarray(harmonics)).reshape(-1)
    if h.size == 0 or not np.all(np.equal(np.mod(h, 1), 0)) or np.any(h < 1) or \
            np.any(h > 10_001):
        raise ParameterError("harmonics", f"expected positive integers up to 10001; found "
                             f"{h.tolist()}")
    return h.astype(int)


def _orbit_chunk(loop, omega, guesses, harmonics, input, points_per_period, i):
    return i, periodic_orbit(loop, omega[i], harmonics, input, guess_times=guesses[i],
                             points_per_period=points_per_period)


def predict_steady_state(controller: ResetSystem, plant, omega, harmonics=(1, 3, 5),
                         method: str = "auto", input: str = "reference",
                         max_harmonic: int = 99, points_per_period: int = 1024,
                         progress=None, workers: int = 1) -> SteadyStatePrediction:
    """Closed-loop steady state of ``plant`` + ``controller`` for ``sin(omega t)`` inputs.

    Parameters
    ----------
    controller : ResetSystem
        Compiled controller (python-control systems are taken as linear).
    plant : Plant or python-control system
        A model (exact path available) or a measured FRF (HOSISF only).
    omega : array_like, shape (K,)
        Input angular frequencies (rad/s).
    harmonics : sequence of int
        Harmonic orders to report.
    method : {"auto", "exact", "hosisf"}
        ``auto``: exact wherever it converges to an attracting orbit, HOSISF elsewhere.
    input : {"reference", "disturbance"}
    max_harmonic : int
        Highest odd harmonic of the HOSISF reconstruction (its peak and RMS).
    points_per_period : int
        Zero-scan and peak grid of the exact path.
    progress : callable, optional
        Called with no argument after each frequency of the exact path.
    workers : int
        Local processes for the exact path (frequencies are independent; results do not depend
        on the count).

    Returns
    -------
    SteadyStatePrediction
    """
    if method not in METHODS:
        raise ParameterError("method", f"expected one of {METHODS}; found {method!r}")
    if input not in INPUTS:
        raise ParameterError("input", f"expected one of {INPUTS}; found {input!r}")
    plant = as_plant(plant)
    controller = from_linear(controller)
    omega = check_frequencies(omega)
    harmonics = _check_harmonics(harmonics)
    max_harmonic = max(int(max_harmonic), int(harmonics.max()) | 1)
    K, H = omega.size, harmonics.size
    hs = hosisf(controller, plant, omega, input, max_harmonic)
    odd = np.isin(harmonics, hs.harmonics)
    err_h = np.zeros((K, H), dtype=complex)
    err_h[:, odd] = hs.error[:, np.searchsorted(hs.harmonics, harmonics[odd])]
    err_h[~hs.df_valid] = np.nan
    want_exact = method in ("auto", "exact")
    if want_exact and (plant is None or not plant.is_model):
        if method == "exact":
            raise ParameterError("method", "expected a model plant for the exact path; found a "
                                 "measured FRF (use method 'hosisf' or 'auto')")
        want_exact = False
    orbits: list[PeriodicOrbit | None] = [None] * K
    if want_exact:
        loop = close_loop(plant, controller)
        check_orbit_work(loop, omega, points_per_period)
        guesses = [np.array([t0, t0 + np.pi / w]) if ok else None for t0, w, ok in
                   zip(np.radians(np.nan_to_num(hs.reset_phase_deg)) / omega, omega,
                       hs.df_valid, strict=True)]
        context = (loop, omega, tuple(guesses), harmonics, input, points_per_period)
        for i, orbit in map_chunks(_orbit_chunk, context, range(K), workers):
            orbits[i] = orbit
            if progress is not None:
                progress()
    use_exact = np.array([o is not None and o.converged for o in orbits])
    if method == "hosisf":
        use_exact[:] = False
    use_hosisf = ~use_exact & hs.df_valid & (method != "exact")
    method_col = np.where(use_exact, "exact", np.where(use_hosisf, "hosisf", ""))
    nan = np.full(K, np.nan)
    error = np.where(use_hosisf[:, None], err_h, np.nan + 0j)
    peak, rms, peak_u = (np.where(use_hosisf, v, nan) for v in
                         (hs.peak_error, hs.rms_error, hs.peak_command))
    resets = np.where(use_hosisf, 2.0, nan)
    k = np.ones(K, dtype=int)
    for i in np.flatnonzero(use_exact):
        o = orbits[i]
        error[i] = o.error_harmonics
        peak[i], rms[i], peak_u[i] = o.peak_error, o.rms_error, o.peak_command
        resets[i], k[i] = o.resets_per_period, o.period_multiple
    return SteadyStatePrediction(omega, input, harmonics, method_col, error, peak, rms, peak_u,
                                 resets, k, hs.linear_sensitivity, hs, tuple(orbits))

