"""DF + HOSIDF (harmonics 1..11) of the CLOC-PI 1 controller on 10,000 frequencies.

Vectorised path (:func:`cloc_cli.model.df.describing_function`, its numba kernel at this size)
against the straightforward per-frequency loop (one ``expm`` and inverse per point, as the
MATLAB scripts of the field do, :func:`tests.model._df_loop.describing_function_loop`),
measured in the same run. Target: >= 500x (issue 23 goal 4), results equal to 1e-9 relative
(to |G_1| at each frequency).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from bench._targets import target
from cloc_cli.io.specs import load_controller
from cloc_cli.model.df import describing_function
from tests.model._df_loop import describing_function_loop

SPEC = Path(__file__).resolve().parents[1] / "configs" / "controllers" / "cloc_pi_1.yaml"
N_FREQ = 10_000
HARMONICS = np.arange(1, 12)
TARGET_SPEEDUP = 500.0


def _best_of(fn, repeats):
    best = np.inf
    out = None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def main() -> list[str]:
    system = load_controller(SPEC).compile()
    omega = 2 * np.pi * np.logspace(0, 4, N_FREQ)
    describing_function(system, omega[:10], HARMONICS)  # warm caches
    t_vec, fast = _best_of(lambda: describing_function(system, omega, HARMONICS), 5)
    t_loop, slow = _best_of(lambda: describing_function_loop(system, omega, HARMONICS), 1)
    rel = float(np.max(np.abs(fast.values - slow) / np.abs(slow[:, :1])))
    speedup = t_loop / t_vec
    lines = [
        f"CLOC-PI 1 ({system.n_states} states), {N_FREQ} frequencies x {HARMONICS.size} harmonics",
        f"per-frequency loop (expm + inverse per point): {t_loop:.3f} s",
        f"vectorised (reduced Schur path, numba kernel): {t_vec:.4f} s",
        f"speed-up: {speedup:.1f}x (target >= {TARGET_SPEEDUP:.0f}x)",
        f"max |G_vec - G_loop| / |G_1|: {rel:.2e} (target <= 1e-9)",
    ]
    target(lines, rel <= 1e-9, f"DF results differ by {rel:.2e} (> 1e-9)")
    target(lines, speedup >= TARGET_SPEEDUP, f"DF speed-up {speedup:.1f}x < {TARGET_SPEEDUP}x")
    return lines
