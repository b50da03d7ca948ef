"""Disturbances acting on the simulated stage (issue 20 item 3): seeded signals added at the
plant input, each with a stated provenance; none is fitted to Table II.

* **Floor vibration through the frame** (:func:`floor_force`): the floor moves the frame the
  stage's flexures are clamped to; the force on the actuated mass is ``k1 x_f + c1 v_f`` (the
  flexure stiffness and damping of the two-mass surrogate, command units per m). The floor
  velocity is Gaussian with the spectrum of a generic vibration criterion curve (Ungar, Sturz
  and Amick, "Vibration control design of high technology facilities", Sound and Vibration
  24(7), 1990; Amick, Gendreau, Busch and Gordon, "Evolving criteria for research facilities:
  vibration", Proc. SPIE 5933, 2005): a constant RMS velocity ``v_b`` in every one-third-octave
  band from 1 to 80 Hz (VC-A 50, VC-B 25, VC-C 12.5, VC-D 6.25, VC-E 3.12 um/s; the curves of
  VC-A and VC-B are read as constant velocity over the whole band here), i.e. the one-sided
  velocity PSD ``S_v(f) = v_b^2 / (b f)`` with ``b = 2^(1/6) - 2^(-1/6)``. The frame is taken
  as rigid on the floor (no isolation: the conservative reading).
* **Command (DAC) quantisation noise** (:func:`command_noise`): the FPGA's analog output is a
  16-bit converter over +-10 V (NI 9263 datasheet: 16 bits, +-10 V), step
  ``q = 20 V / 2^16 = 305 uV``; the standard model is white noise uniform in ``[-q/2, q/2]``
  each sample, added to the command before the drive.

Both are drawn from ``numpy.random.default_rng([seed, source])`` (``source`` = 1 floor, 2 DAC),
so each source has its own stream and a run is reproducible bit for bit.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import SpecError

#: one-third-octave band RMS velocity of the generic vibration criteria (m/s), 1-80 Hz
VC_CURVES = {"VC-A": 50e-6, "VC-B": 25e-6, "VC-C": 12.5e-6, "VC-D": 6.25e-6, "VC-E": 3.12e-6}
#: relative bandwidth of a one-third-octave band
THIRD_OCTAVE = 2 ** (1 / 6) - 2 ** (-1 / 6)
#: stream of each source in ``default_rng([seed, source])``
SOURCES = {"floor_vibration": 1, "command_noise": 2}


def floor_velocity(n: int, sample_time: float, criterion: str, seed: int,
                   band_hz: tuple[float, float] = (1.0, 80.0)) -> tuple[np.ndarray, np.ndarray]:
    """Floor velocity and displacement (m/s, m), shape (n,) each, with the criterion's spectrum.

    Synthesised in the frequency domain on ``n`` samples (complex Gaussian coefficients of the
    one-sided PSD ``S_v(f) = v_b^2 / (b f)`` inside ``band_hz``, zero outside; the displacement
    is the velocity divided by ``j 2 pi f``), so the result is periodic over the record, with
    zero mean.
    """
    if criterion not in VC_CURVES:
        raise SpecError(f"expected a vibration criterion in {sorted(VC_CURVES)}; found "
                        f"{criterion!r}", key_path="disturbance.floor_vibration.criterion")
    lo, hi = band_hz
    rng = np.random.default_rng([int(seed), SOURCES["floor_vibration"]])
    f = np.fft.rfftfreq(n, sample_time)
    df = 1.0 / (n * sample_time)
    inside = (f >= lo) & (f <= hi) & (f > 0)
    psd = np.zeros(f.size)
    psd[inside] = VC_CURVES[criterion] ** 2 / (THIRD_OCTAVE * f[inside])
    # one-sided PSD -> rfft coefficients: a bin X of irfft carries the variance 2 |X|^2 / n^2,
    # so E|X|^2 = psd df n^2 / 2 and each of its real and imaginary parts has std n sqrt(psd df)/2
    sigma = np.sqrt(psd * df) * n / 2
    coef = sigma * (rng.standard_normal(f.size) + 1j * rng.standard_normal(f.size))
    v = np.fft.irfft(coef, n)
    with np.errstate(divide="ignore", invalid="ignore"):
        xc = np.where(inside, coef / (2j * math.pi * np.where(f > 0, f, 1.0)), 0.0)
    x = np.fft.irfft(xc, n)
    return v, x


def band_rms(v: np.ndarray, sample_time: float, centre_hz: float) -> float:
    """RMS of ``v`` in the one-third-octave band around ``centre_hz`` (for checks)."""
    n = v.size
    f = np.fft.rfftfreq(n, sample_time)
    c = np.fft.rfft(v) / n
    band = (f >= centre_hz * 2 ** (-1 / 6)) & (f < centre_hz * 2 ** (1 / 6))
    return float(np.sqrt(2 * np.sum(np.abs(c[band]) ** 2)))


def floor_force(plant, n: int, sample_time: float, criterion: str, seed: int,
                band_hz=(1.0, 80.0)) -> np.ndarray:
    """Force of the floor on the actuated mass through the flexures, in command units at the
    plant input (``(k1 x_f + c1 v_f) / gain``), shape (n,)."""
    params = getattr(plant, "parameters", None)
    if params is None:
        raise SpecError(f"expected a two_mass truth plant for floor vibration (its flexure "
                        f"stiffness and damping carry the floor's motion); found "
                        f"{getattr(plant, 'name', plant)!r}",
                        key_path="disturbance.floor_vibration")
    v, x = floor_velocity(n, sample_time, criterion, seed, tuple(band_hz))
    return (params.k1 * x + params.c1 * v) / params.gain


def command_noise(n: int, quantum: float, seed: int) -> np.ndarray:
    """DAC quantisation noise, uniform in ``[-q/2, q/2]``, shape (n,) (command units)."""
    rng = np.random.default_rng([int(seed), SOURCES["command_noise"]])
    return rng.uniform(-quantum / 2, quantum / 2, n)


def disturbance_signal(spec, plant, n: int, sample_time: float, seed: int,
                       only: str | None = None) -> np.ndarray | None:
    """The sum of the spec's disturbances at the plant input, shape (n,), or None without any.

    Parameters
    ----------
    spec : DisturbanceSpec or None
    plant : Plant
        The simulated (truth) plant.
    n : int; sample_time : float (s); seed : int
    only : {"floor_vibration", "command_noise"}, optional
        Just that source (error budgets).
    """
    if spec is None:
        return None
    total = None
    parts = []
    if spec.floor_vibration is not None and only in (None, "floor_vibration"):
        fv = spec.floor_vibration
        parts.append(floor_force(plant, n, sample_time, fv.criterion, seed, fv.band_hz))
    if spec.command_noise is not None and only in (None, "command_noise"):
        parts.append(command_noise(n, spec.command_noise.quantum, seed))
    for p in parts:
        total = p if total is None else total + p
    return total
