"""Measure the HOSISF's cost per (frequency x odd harmonic) cell: the constants of
:func:`cloc_cli.steady.hosisf.estimate_work` (``_SECONDS_PER_CELL``,
``_SECONDS_PER_CELL_STATE``) come from this script.

``python -m bench.hosisf_cost`` (not part of ``make bench``: it measures, it checks nothing)
times :func:`cloc_cli.steady.hosisf.hosisf` (CPU seconds of this process, best of 3, one BLAS
thread) for the five paper controllers (3 to 8 states) on 40 frequencies with harmonics up to
999 and 4999, fits ``seconds / cells = a + b n_states`` by least squares, and prints the fit,
each case against it, the current constants and the load average (a loaded machine is slower:
record the fit of a quiet one).
"""

from __future__ import annotations

import importlib
import os
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
CONTROLLERS = ("pid", "cglp_pid", "cglp_pi", "cloc_pi_1", "cloc_pi_2")
N_FREQ = 40
MAX_HARMONICS = (999, 4999)


def main() -> list[str]:
    from cloc_cli.io.specs import load_controller, load_plant
    hs = importlib.import_module("cloc_cli.steady.hosisf")

    plant = load_plant(ROOT / "configs" / "plant" / "spyder.yaml")
    omega = 2 * np.pi * np.geomspace(1.0, 2000.0, N_FREQ)
    rows = []
    for name in CONTROLLERS:
        system = load_controller(ROOT / "configs" / "controllers" / f"{name}.yaml",
                                 plant=plant).compile(plant)
        hs.hosisf(system, plant, omega[:2], max_harmonic=11)  # the DF kernel compiled
        for top in MAX_HARMONICS:
            best = np.inf
            for _ in range(3):
                t0 = time.process_time()
                hs.hosisf(system, plant, omega, max_harmonic=top, max_seconds=None)
                best = min(best, time.process_time() - t0)
            cells = N_FREQ * ((top + 1) // 2)
            rows.append((name, system.n_states, top, cells, best))
    n = np.array([r[1] for r in rows], dtype=float)
    per_cell = np.array([r[4] / r[3] for r in rows])
    (a, b), *_ = np.linalg.lstsq(np.column_stack([np.ones_like(n), n]), per_cell, rcond=None)
    lines = [f"hosisf cost: {r[0]} ({r[1]} states), harmonics to {r[2]}: {r[4]:.3f} s CPU, "
             f"{r[4] / r[3] * 1e6:.2f} us per cell (fit {(a + b * r[1]) * 1e6:.2f})"
             for r in rows]
    lines.append(f"hosisf cost: fit {a * 1e6:.2f} us + {b * 1e6:.2f} us per controller state "
                 f"per cell (constants in use: {hs._SECONDS_PER_CELL * 1e6:.2f} us + "
                 f"{hs._SECONDS_PER_CELL_STATE * 1e6:.2f} us); load average "
                 f"{os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    return lines


if __name__ == "__main__":
    for line in main():
        print(line)
