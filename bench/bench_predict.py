"""Benchmark of ``cloc predict``'s exact path (issues #12 and 23 goal 2).

The exact periodic orbit (:func:`cloc_cli.steady.prediction.predict_steady_state`,
``method="exact"``: HOSISF, then multiple shooting per frequency, its Newton loop, zero scan,
orbit numbers and monodromy product in numba kernels, the forward run to a first guess on the
flow's modal coordinates, a symmetric orbit's numbers from its first half) against simulating
the loop to its steady state (:func:`cloc_cli.steady.simulated.simulate_steady_state` on the
one exact simulator, a numba kernel since the steady-state refactor: exact flow from rest until the
strobed state repeats to 1e-10), on the same frequencies, three paper loops (one with a stable
base loop, two with unstable base loops that reset hundreds of times per period at low
frequency). Both must agree on ``|e1|`` to 1e-6 (the validation target) for the ratio to
count. The baseline is :func:`simulate_steady_state` as ``cloc predict --validate`` runs it
(its defaults: 400 steps per period at least and 64 per period of the fastest mode, the strobed
state repeating to 1e-10 at two consecutive periods, then harmonics, RMS and peaks by quadrature
over the last period), the exact path ``predict_steady_state(method="exact")`` with the HOSISF
included; both compute the same numbers (harmonics, RMS, peaks), both are timed in CPU seconds
of this process after one untimed call each, the best of two runs each. Targets: the issue's
50x per loop (the earlier 10x was set against the plain-Python simulator, 3-7x slower than the
kernel), and the voice-coil stage's 3 loops x 4 frequencies (12 orbits, the library call
``cloc predict`` makes) in under a minute.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np

from bench._targets import target

ROOT = Path(__file__).resolve().parents[1]
LOOPS = ("cglp_pid", "cglp_pi", "cloc_pi_2")
FREQS_HZ = (1.0, 5.0, 20.0, 50.0, 150.0, 500.0, 1000.0)
VC_FREQS_HZ = (1.0, 10.0, 80.0, 400.0)
#: runs of each path per loop, the best (CPU) counted: the same for both
REPEATS = 2


def main() -> list[str]:
    from cloc_cli.io.specs import load_controller, load_plant
    from cloc_cli.model.closedloop import close_loop
    from cloc_cli.steady.prediction import predict_steady_state
    from cloc_cli.steady.simulated import simulate_steady_state

    plant = load_plant(ROOT / "configs" / "plant" / "spyder.yaml")
    omega = 2 * np.pi * np.array(FREQS_HZ)
    lines = []
    t_exact_all = t_sim_all = 0.0
    worst = 0.0
    for name in LOOPS:
        system = load_controller(ROOT / "configs" / "controllers" / f"{name}.yaml",
                                 plant=plant).compile(plant)
        loop = close_loop(plant, system)
        # both paths once untimed: the numba kernels (compiled or loaded from the cache) and
        # the first-call costs are charged to neither
        predict_steady_state(system, plant, omega[:1], (1,), method="exact")
        simulate_steady_state(loop, omega[-1], (1,))
        # CPU time of this process (both paths run in it, one frequency after the other):
        # the other work on a shared machine moves wall times by factors of 2-3; each path
        # the best of REPEATS runs (the same for both)
        t_exact = t_sim = np.inf
        for _ in range(REPEATS):
            t0 = time.process_time()
            pred = predict_steady_state(system, plant, omega, (1,), method="exact")
            t_exact = min(t_exact, time.process_time() - t0)
            t0 = time.process_time()
            sims = [simulate_steady_state(loop, w, (1,)) for w in omega]
            t_sim = min(t_sim, time.process_time() - t0)
        rel = np.abs(np.abs(pred.harmonic(1)) / np.array([abs(s.harmonic(1)) for s in sims])
                     - 1)
        worst = max(worst, float(np.nanmax(rel)))
        resets = "/".join(f"{r:g}" for r in pred.resets_per_period)
        ratio = t_sim / t_exact
        lines.append(f"predict: {name}: exact {t_exact:.3f} s vs simulate to steady state "
                     f"{t_sim:.3f} s CPU: {ratio:.1f}x (target >= 50x: "
                     f"{'met' if ratio >= 50 else 'missed'}); resets per period {resets}; "
                     f"max |e1| difference {np.nanmax(rel):.1e}")
        target(lines, ratio >= 50, f"{name}: exact path only {ratio:.1f}x faster than "
                                   "simulating to steady state (< 50x)")
        t_exact_all += t_exact
        t_sim_all += t_sim
    ratio = t_sim_all / t_exact_all
    lines.append(f"predict: all {len(LOOPS)} loops x {len(FREQS_HZ)} frequencies: exact "
                 f"{t_exact_all:.2f} s vs {t_sim_all:.2f} s CPU: {ratio:.1f}x (target >= 50x "
                 f"per loop, agreement <= 1e-6); load average {os.getloadavg()[0]:.1f} on "
                 f"{os.cpu_count()} cores")
    target(lines, worst <= 1e-6, f"exact path and simulation differ by {worst:.1e} > 1e-6")
    lines += _voicecoil()
    return lines


def _voicecoil() -> list[str]:
    """The voice-coil stage's 12 orbits through the library function of ``cloc predict``."""
    from cloc_cli.api.predict import predict

    folder = ROOT / "configs" / "examples" / "voicecoil"
    specs = [folder / f"{n}.yaml" for n in ("pid", "cglp_pid", "cloc_pi")]
    t0, c0 = time.perf_counter(), time.process_time()
    res = predict(specs, freq=VC_FREQS_HZ, workers=1)
    elapsed, cpu = time.perf_counter() - t0, time.process_time() - c0
    exact = sum(int((p.method == "exact").sum()) for p in res.predictions)
    # one process (workers=1): its CPU time is the wall time of a quiet machine (the wall
    # time of a loaded one is printed too)
    lines = [f"predict: voice-coil stage, 3 loops x {len(VC_FREQS_HZ)} frequencies: "
             f"{cpu:.1f} s CPU, {elapsed:.1f} s wall ({exact} exact orbits; target < 60 s: "
             f"{'met' if cpu < 60 else 'missed'})"]
    target(lines, cpu < 60, f"voice-coil stage's 12 orbits took {cpu:.1f} s CPU (>= 60 s)")
    return lines
