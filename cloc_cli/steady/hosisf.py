"""Closed-loop sinusoidal-input sensitivities of a reset loop: HOSISF and pseudo-sensitivity.

The approximation of the literature (Dastjerdi, Astolfi, Saikumar, Karbasizadeh, Valerio and
HosseinNia, IEEE TAC 2023; in Lur'e form van Eijk, Kostic and HosseinNia 2025), derived here for
the loop of :mod:`cloc_cli.closedloop` (negative unity feedback, controller ``C`` fed by the error
``e``, plant ``P``; ``C_n`` the controller's HOSIDF, ``C_bl`` its base linear FRF).

Assumption (H): in steady state the loop resets exactly twice per period, at the zero crossings
of the *first harmonic* ``e_1`` of the error. For reset instants fixed by ``e_1`` the controller is
a linear (time-varying) operator; (H) further takes the part of its output that differs from
the base linear response, ``C[e] - C_bl e``, to be the one the sinusoid ``e_1`` alone would
produce: harmonic 1 ``(C_1 - C_bl) E_1`` and harmonic ``n >= 3`` ``C_n |E_1| e^{j n arg E_1}``
(the HOSIDF of an input of phase ``arg E_1``). Closing the loop harmonic by harmonic, with a
sinusoidal input of unit amplitude at frequency ``w`` entering

* at the reference (``r = sin(w t)``, error ``e = r - y``):
  ``E_1 = 1 / (1 + L_1(w))``, ``L_1 = C_1(w) P(jw)``;
* at the plant input (``d = sin(w t)``, ``y = P (u + d)``, ``e = -y``):
  ``E_1 = -P(jw) / (1 + L_1(w))``;

and for odd ``n >= 3`` in both cases (the input has no harmonic ``n``)

``E_n = -P(jnw) C_n(w) |E_1| e^{j n arg E_1} / (1 + P(jnw) C_bl(jnw))``.

Harmonics follow REFERENCE.md's sine convention: ``e`` contains ``|E_n| sin(n w t + arg E_n)``.
The controller output is ``U_1 = C_1 E_1`` and ``U_n = -E_n / P(jnw)`` (``n >= 3``). The
*pseudo-sensitivity* is the peak of the reconstructed error ``sum_n |E_n| sin(n w t + arg E_n)``
over one period (van Eijk et al.'s definition), i.e. the predicted peak error per unit input.

Whether (H) is self-consistent is checked on the same reconstruction: the number of sign changes
of the reconstructed error per period (2 when (H) holds) is returned with the values, and the DF
validity of the controller (a unique attracting open-loop periodic response) is carried along.
Everything is vectorised over the frequency grid; plants may be models or measured FRFs (then
harmonics outside the measured range are left out and flagged).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError
from ..model.df import check_frequencies, describing_function
from ..model.plant import as_plant
from ..model.system import ResetSystem, from_linear

INPUTS = ("reference", "disturbance")
#: working memory of one block of frequencies (bytes): larger grids are computed block by block
BLOCK_BYTES = 256 * 2**20
#: per (frequency x harmonic): the DF's working arrays (about 96 B per controller state, as
#: measured for ``cloc bode``) and about 20 complex arrays here
_BYTES_PER_STATE, _BYTES_PER_CELL = 96, 320
_ROW_FIELDS = ("error", "command", "linear_sensitivity", "peak_error", "rms_error",
               "peak_command", "crossings_per_period", "reset_phase_deg", "df_valid",
               "harmonics_complete")


def _samples(max_harmonic: int) -> int:
    """Grid points per period of the reconstruction (a power of two, 16 per highest order)."""
    return int(2 ** np.ceil(np.log2(16 * (max_harmonic + 1))))


def bytes_per_frequency(n_states: int, max_harmonic: int) -> float:
    """Estimated working memory of one frequency of :func:`hosisf` (bytes)."""
    H = (int(max_harmonic) + 1) // 2
    return H * (_BYTES_PER_STATE * n_states + _BYTES_PER_CELL) + 48.0 * _samples(max_harmonic)


def frequencies_per_block(n_states: int, max_harmonic: int) -> int:
    """Frequencies computed together so that a block stays within :data:`BLOCK_BYTES`."""
    return max(1, int(BLOCK_BYTES // bytes_per_frequency(n_states, max_harmonic)))


#: Most estimated seconds of HOSISF work one call (or one ``cloc predict`` run, all loops
#: together) may take: larger runs are refused before anything is computed (issue 22 item 7).
MAX_SECONDS = 60.0
#: Time per (frequency x odd harmonic) cell on one core with one BLAS thread (s): 3 us plus
#: 0.5 us per controller state. Measured by ``python -m bench.hosisf_cost`` (the five paper
#: controllers, 3 to 8 states, 40 frequencies, harmonics up to 999 and 4999, CPU time, best
#: of 3) on the project's 2-core machine on 2026-12-18 at load average 9.2: 2.7 to 6.9 us per
#: cell, least-squares fit 1.95 us + 0.38 us per state; these constants lie above every
#: measured cell (by 1.0x to 1.7x), so the refusal errs towards the slow side.
_SECONDS_PER_CELL, _SECONDS_PER_CELL_STATE = 3e-6, 0.5e-6
#: Kept per (frequency x odd harmonic) cell of a result: ``error`` and ``command`` (complex).
_KEPT_BYTES_PER_CELL = 32


@dataclass(frozen=True)
class HosisfWork:
    """Estimated work of HOSISF runs on a grid, before any is computed.

    Attributes
    ----------
    loops : int
    frequencies : int
        Frequencies per loop.
    max_harmonic : int
    cells : int
        Frequency x odd-harmonic cells, all loops.
    bytes : float
        Peak memory (B): every loop's kept ``error`` and ``command`` arrays, plus one block's
        working arrays (:data:`BLOCK_BYTES` at most).
    seconds : float
        Time on one quiet core (s).
    """

    loops: int
    frequencies: int
    max_harmonic: int
    cells: int
    bytes: float
    seconds: float


def estimate_work(n_states, n_freq: int, max_harmonic: int) -> HosisfWork:
    """The work of :func:`hosisf` for controllers of ``n_states`` (an int or one per loop) on
    ``n_freq`` frequencies with harmonics up to ``max_harmonic``."""
    states = [int(n) for n in np.atleast_1d(n_states)]
    H = (int(max_harmonic) + 1) // 2
    K = int(n_freq)
    block = min(K, frequencies_per_block(max(states), int(max_harmonic))) * \
        bytes_per_frequency(max(states), int(max_harmonic))
    return HosisfWork(len(states), K, int(max_harmonic), K * H * len(states),
                      float(K * H * len(states) * _KEPT_BYTES_PER_CELL + block),
                      float(K * H * sum(_SECONDS_PER_CELL + _SECONDS_PER_CELL_STATE * n
                                        for n in states)))


def check_work(n_states, n_freq: int, max_harmonic: int, *, max_bytes: float | None = None,
               max_seconds: float = MAX_SECONDS, name: str = "max_harmonic",
               advice: str = "lower the max harmonic or use fewer frequencies") -> HosisfWork:
    """Refuse, before any work, HOSISF runs estimated (:func:`estimate_work`) above
    ``max_seconds`` or ``max_bytes``: one :class:`ParameterError` naming ``name`` with the
    estimate and ``advice`` (which option to reduce). Returns the estimate."""
    work = estimate_work(n_states, n_freq, max_harmonic)
    if work.seconds > max_seconds or (max_bytes is not None and work.bytes > max_bytes):
        bound = f"{max_seconds:g} s" + ("" if max_bytes is None else
                                        f" and {max_bytes / 2**30:g} GiB")
        raise ParameterError(name, f"expected HOSISF work of at most {bound} (estimated for "
                             f"one quiet core); found an estimated {work.seconds:.3g} s and "
                             f"{work.bytes / 2**30:.3g} GiB ({work.loops} loop(s) x "
                             f"{work.frequencies:,} frequencies x "
                             f"{(work.max_harmonic + 1) // 2:,} odd harmonics up to "
                             f"{work.max_harmonic}): {advice}")
    return work


@dataclass(frozen=True)
class Hosisf:
    """HOSISFs of a reset loop on a frequency grid (per unit input amplitude).

    Attributes
    ----------
    omega : ndarray, shape (K,)
        Input angular frequencies (rad/s).
    input : {"reference", "disturbance"}
        Where the sinusoid enters.
    harmonics : ndarray of int, shape (H,)
        Odd harmonic orders ``1, 3, ..., n_max``.
    error : ndarray of complex, shape (K, H)
        ``E_n``: the error contains ``|E_n| sin(n w t + arg E_n)``.
    command : ndarray of complex, shape (K, H)
        ``U_n``: harmonics of the controller output.
    linear_sensitivity : ndarray of complex, shape (K,)
        The base linear loop's error response at ``w`` (``1/(1 + P C_bl)``, or ``-P/(1 + P C_bl)``
        for the disturbance input).
    peak_error, rms_error, peak_command : ndarray, shape (K,)
        Peak (the pseudo-sensitivity) and RMS of the reconstructed error, peak of the command.
    crossings_per_period : ndarray of int, shape (K,)
        Sign changes of the reconstructed error per period; assumption (H) needs 2.
    reset_phase_deg : ndarray, shape (K,)
        ``w t`` (deg, in [0, 180)) of the first zero crossing of ``e_1`` (the assumed reset).
    df_valid : ndarray of bool, shape (K,)
        The controller's DF exists (unique attracting open-loop response).
    harmonics_complete : ndarray of bool, shape (K,)
        False where an FRF plant does not cover every harmonic (those were left out).
    """

    omega: np.ndarray
    input: str
    harmonics: np.ndarray
    error: np.ndarray
    command: np.ndarray
    linear_sensitivity: np.ndarray
    peak_error: np.ndarray
    rms_error: np.ndarray
    peak_command: np.ndarray
    crossings_per_period: np.ndarray
    reset_phase_deg: np.ndarray
    df_valid: np.ndarray
    harmonics_complete: np.ndarray

    @property
    def freq_hz(self) -> np.ndarray:
        return self.omega / (2 * np.pi)

    @property
    def assumption_holds(self) -> np.ndarray:
        """Where (H) is self-consistent: DF valid and two crossings per period, shape (K,)."""
        return self.df_valid & (self.crossings_per_period == 2)

    def harmonic(self, n: int) -> np.ndarray:
        """``E_n`` on the grid, shape (K,) (zeros for even ``n``)."""
        if n % 2 == 0:
            return np.zeros(self.omega.size, dtype=complex)
        idx = np.flatnonzero(self.harmonics == n)
        if idx.size == 0:
            raise KeyError(f"harmonic {n} was not computed (up to {self.harmonics.max()})")
        return self.error[:, idx[0]]


def _series_extrema(coef: np.ndarray, harmonics: np.ndarray, samples: int):
    """Peak of ``|sum_n Im(c_n e^{j n theta})|`` over a period and sign changes, per row.

    Parameters
    ----------
    coef : ndarray of complex, shape (K, H)
        ``c_n`` such that the signal is ``sum |c_n| sin(n theta + arg c_n) = Im(c_n e^{jn theta})``.
    harmonics : ndarray of int, shape (H,)
    samples : int
        Grid points per period (a power of two well above ``2 max(harmonics)``).

    Returns
    -------
    peak : ndarray, shape (K,)
        Refined by Newton steps on the derivative from the best grid point.
    crossings : ndarray of int, shape (K,)
    """
    K = coef.shape[0]
    spec = np.zeros((K, samples // 2 + 1), dtype=complex)
    # Im(c e^{jn theta}) = Re(-j c e^{jn theta}); irfft(X) = (2/N) sum Re(X_n e^{jn theta})
    spec[:, harmonics] = -1j * coef * (samples / 2)
    sig = np.fft.irfft(spec, n=samples, axis=1)
    k_best = np.argmax(np.abs(sig), axis=1)
    theta = 2 * np.pi * k_best / samples
    n = harmonics.astype(float)
    for _ in range(4):  # Newton on d/dtheta Im(c e^{jn theta}) = 0 near the grid maximum
        ph = np.exp(1j * np.multiply.outer(theta, n))
        d1 = np.sum((1j * n * coef * ph).imag, axis=1)
        d2 = np.sum((-(n**2) * coef * ph).imag, axis=1)
        step = np.where(d2 != 0, -d1 / np.where(d2 != 0, d2, 1.0), 0.0)
        theta = theta + np.clip(step, -np.pi / samples, np.pi / samples)
    ph = np.exp(1j * np.multiply.outer(theta, n))
    peak = np.maximum(np.abs(np.sum((coef * ph).imag, axis=1)), np.max(np.abs(sig), axis=1))
    s = np.sign(sig)
    crossings = np.sum(s != np.roll(s, -1, axis=1), axis=1)
    return peak, crossings


def hosisf(controller: ResetSystem, plant, omega, input: str = "reference",
           max_harmonic: int = 99, max_seconds: float | None = MAX_SECONDS) -> Hosisf:
    """HOSISFs and pseudo-sensitivity of the loop ``plant`` + ``controller`` (assumption (H)).

    Parameters
    ----------
    controller : ResetSystem
        Compiled controller, fed by the error; python-control systems are taken as linear.
    plant : Plant or python-control system
        Model or measured FRF (SI output).
    omega : array_like, shape (K,)
        Input angular frequencies (rad/s).
    input : {"reference", "disturbance"}
        Sinusoid at the reference or added to the plant input.
    max_harmonic : int
        Highest (odd) harmonic kept in the reconstruction (>= 1).
    max_seconds : float or None
        Refuse (:class:`ParameterError` naming ``max_harmonic``, with the estimate) a grid
        whose estimated work (:func:`estimate_work`) is above this; None: no bound. Memory is
        bounded by computing blocks of :data:`BLOCK_BYTES`.

    Returns
    -------
    Hosisf
        NaN where the controller's DF does not exist (``df_valid`` False).
    """
    if input not in INPUTS:
        raise ParameterError("input", f"expected one of {INPUTS}; found {input!r}")
    if not (isinstance(max_harmonic, int | np.integer) and 1 <= max_harmonic <= 10_001):
        raise ParameterError("max_harmonic", f"expected an integer in [1, 10001]; found "
                             f"{max_harmonic!r}")
    plant = as_plant(plant)
    if plant is None:
        raise ParameterError("plant", "expected a plant for the closed loop; found none")
    controller = from_linear(controller)
    omega = check_frequencies(omega)
    harmonics = np.arange(1, int(max_harmonic) + 1, 2)
    if max_seconds is not None:
        check_work(controller.n_states, omega.size, int(max_harmonic), max_seconds=max_seconds)
    block = frequencies_per_block(controller.n_states, int(max_harmonic))
    if omega.size > block:  # bounded memory: blocks of frequencies (rows are independent)
        parts = [hosisf(controller, plant, omega[a:a + block], input, max_harmonic, None)
                 for a in range(0, omega.size, block)]
        return Hosisf(omega, input, harmonics, *(np.concatenate([getattr(h, f) for h in parts])
                                                 for f in _ROW_FIELDS))
    nw = np.multiply.outer(omega, harmonics)  # (K, H)
    P = plant.frequency_response(nw, outside="nan") if not plant.is_model else \
        plant.frequency_response(nw)
    complete = np.all(np.isfinite(P), axis=1)
    if not np.all(np.isfinite(P[:, 0])):
        lo, hi = plant.omega_range
        raise ParameterError("omega", f"expected input frequencies inside the plant FRF's "
                             f"range {lo / 2 / np.pi:.6g}..{hi / 2 / np.pi:.6g} Hz; found "
                             f"{omega[~np.isfinite(P[:, 0])][0] / 2 / np.pi:.6g} Hz")
    df = describing_function(controller, omega, harmonics)
    C_n = df.values  # (K, H); NaN where the DF does not exist
    C_bl = controller.frequency_response(nw)  # (K, H)
    L1 = C_n[:, 0] * P[:, 0]
    E1 = (1.0 if input == "reference" else -P[:, 0]) / (1.0 + L1)
    S_lin = (1.0 if input == "reference" else -P[:, 0]) / (1.0 + P[:, 0] * C_bl[:, 0])
    with np.errstate(invalid="ignore"):
        rot = np.abs(E1)[:, None] * np.exp(1j * np.multiply.outer(np.angle(E1), harmonics))
        E = -P * C_n * rot / (1.0 + P * C_bl)
        E[:, 0] = E1
        U = -E / P
        U[:, 0] = C_n[:, 0] * E1
    E = np.where(np.isfinite(E), E, 0.0)  # harmonics outside an FRF's range: left out
    U = np.where(np.isfinite(U), U, 0.0)
    samples = _samples(harmonics[-1])
    peak_e, crossings = _series_extrema(E, harmonics, samples)
    peak_u, _ = _series_extrema(U, harmonics, samples)
    rms_e = np.sqrt(np.sum(np.abs(E) ** 2, axis=1) / 2)
    phase1 = np.degrees(np.mod(-np.angle(E1), np.pi))
    valid = df.valid
    nan = np.where(valid, 1.0, np.nan)
    E = np.where(valid[:, None], E, np.nan)
    U = np.where(valid[:, None], U, np.nan)
    return Hosisf(omega, input, harmonics, E, U, S_lin, peak_e * nan, rms_e * nan,
                  peak_u * nan, np.where(valid, crossings, 0).astype(int), phase1 * nan, valid,
                  complete)
