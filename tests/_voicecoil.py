"""The voice-coil flexure stage that is not the Spyder (configs/examples/voicecoil/).

A rigid 1 kg mass on flexures (first mode 25 Hz), a collocated parasitic mode (antiresonance
800 Hz, resonance 900 Hz), motor constant 10 N/A, output in nm, command in A; sampled at 8 kHz with
a +-3 A limit and an 80 Hz crossover. Tests of every command use it so that nothing is checked on
the Spyder model alone. Values: configs/examples/voicecoil/plant.yaml (derivation in its header).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1] / "configs" / "examples" / "voicecoil"
PLANT = ROOT / "plant.yaml"
EXPERIMENT = ROOT / "experiment.yaml"
PID = ROOT / "pid.yaml"
CGLP_PID = ROOT / "cglp_pid.yaml"
CLOC_PI = ROOT / "cloc_pi.yaml"
CONTROLLERS = (PID, CGLP_PID, CLOC_PI)

SAMPLE_RATE_HZ = 8000.0
COMMAND_LIMIT_A = 3.0
CROSSOVER_HZ = 80.0
#: Loop delay of the FRF: one sample of computation and the ZOH's half sample.
FRF_DELAY_SAMPLES = 1.5

MASS_KG, MOTOR_N_PER_A = 1.0, 10.0
F1_HZ, Z1 = 25.0, 0.02
FZ_HZ, ZZ = 800.0, 0.02
FP_HZ, ZP = 900.0, 0.02


def coefficients() -> tuple[np.ndarray, np.ndarray]:
    """(num, den) of the model in s (rad/s), nm per A, from the physical values above."""
    w1, wz, wp = (2 * np.pi * f for f in (F1_HZ, FZ_HZ, FP_HZ))
    k = MASS_KG * w1**2
    c = 2 * Z1 * np.sqrt(k * MASS_KG)
    num = MOTOR_N_PER_A * 1e9 * np.array([1 / wz**2, 2 * ZZ / wz, 1.0])
    den = np.polymul([MASS_KG, c, k], [1 / wp**2, 2 * ZP / wp, 1.0])
    return num, den


def frequency_response(freq_hz, delay_samples: float = FRF_DELAY_SAMPLES) -> np.ndarray:
    """Complex response (nm/A) at ``freq_hz`` with ``delay_samples`` of 8 kHz delay."""
    num, den = coefficients()
    s = 2j * np.pi * np.asarray(freq_hz, dtype=float)
    delay = np.exp(-s * delay_samples / SAMPLE_RATE_HZ)
    return np.polyval(num, s) / np.polyval(den, s) * delay


def write_frf(folder: Path, delay_samples: float = FRF_DELAY_SAMPLES, points: int = 800,
              fmin_hz: float = 1.0, fmax_hz: float = 4000.0) -> Path:
    """Write a plant spec with a measured-FRF CSV of the stage (re/im, nm/A) into ``folder``.

    Returns the plant spec's path (``voicecoil_frf.yaml``, next to ``voicecoil_frf.csv``).
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    freq = np.logspace(np.log10(fmin_hz), np.log10(fmax_hz), points)
    h = frequency_response(freq, delay_samples)
    lines = ["freq_hz,re,im"] + [f"{float(f)!r},{float(z.real)!r},{float(z.imag)!r}"
                                 for f, z in zip(freq, h,
                                                                                strict=True)]
    (folder / "voicecoil_frf.csv").write_text("\n".join(lines) + "\n")
    spec = folder / "voicecoil_frf.yaml"
    spec.write_text("name: voicecoil-frf\n"
                    "description: voice-coil stage FRF with 1.5 samples of 8 kHz delay\n"
                    "plant:\n  type: frf\n  file: voicecoil_frf.csv\n"
                    "  output_unit: nm\n  input_unit: A\n  unstable_poles: 0\n")
    return spec
