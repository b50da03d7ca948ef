"""Benchmarks of the sampled-data loop (`cloc simulate`, `cloc table2`).

Ratios are measured in the same run: the numba kernel against the plain per-step numpy loop
(:func:`cloc_cli.simulation.loop.simulate_reference`) on the CLOC-PI 2 loop, the kernel with the
testbed's features (saturation at +-10 V, 0.2 samples of fractional delay) against the kernel
without them, the kernel's throughput against real time at 10 kHz, and `cloc table2` end to
end. The issue-23 target (20 M steps/s for CLOC-PI 2 with the features on) is absolute: it is
printed with the machine's load, since a loaded 2-core machine cannot show it.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from bench._targets import target

ROOT = Path(__file__).resolve().parents[1]


def _best_of(fn, repeat: int) -> float:
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> list[str]:
    from cloc_cli.io.specs import load_controller
    from cloc_cli.simulation.discrete import discretise_loop
    from cloc_cli.simulation.loop import LoopOptions, simulate, simulate_reference
    from cloc_cli.simulation.trajectory import scan_reference, solve_bounds

    ctrl = load_controller(ROOT / "configs" / "controllers" / "cloc_pi_2.yaml")
    system = ctrl.compile()
    # the CLOC-PI 2 loop at 10 kHz (Tustin controller) on ~1.8 M samples of reference 3 scans
    Ts = 1e-4
    loop = discretise_loop(ctrl.plant, system, Ts)
    traj = scan_reference(100e-6, solve_bounds(100e-6, 0.093), cycles=800, lead_in=0.01,
                          dwell=0.02)
    n_fast = int(traj.duration / Ts)
    r = traj.evaluate(np.arange(n_fast) * Ts, order=0)[0]
    noise = np.random.default_rng(0).uniform(-1e-8, 1e-8, n_fast)
    opts = LoopOptions(quantum=1e-7)
    simulate(loop, r[:1000], None, noise[:1000], opts)  # compile / load the cache
    res = simulate(loop, r, None, noise, opts)
    if res.diverged:
        raise RuntimeError("the benchmark loop diverged: the figures would be meaningless")
    t_fast = _best_of(lambda: simulate(loop, r, None, noise, opts), 3)
    # the testbed's features: saturation on (limits the feedback-only scan never reaches, so
    # the loop stays the converging one; the clipping branch runs every sample) and 0.2
    # samples of fractional delay (the testbed's computation delay)
    loop_tb = discretise_loop(ctrl.plant, system, Ts, 0.2)
    opts_tb = LoopOptions(quantum=1e-7, saturation=(-1e6, 1e6), max_error=1.0, max_state=1e300)
    res_tb = simulate(loop_tb, r, None, noise, opts_tb)
    if res_tb.diverged:
        raise RuntimeError("the benchmark loop with delay diverged")
    t_tb = _best_of(lambda: simulate(loop_tb, r, None, noise, opts_tb), 3)
    n_slow = 20000
    t_slow = _best_of(lambda: simulate_reference(loop, r[:n_slow], None, noise[:n_slow], opts,
                                                 ordered=False), 1)
    fast_rate = n_fast / t_fast
    tb_rate = n_fast / t_tb
    slow_rate = n_slow / t_slow
    load = os.getloadavg()[0]
    lines = [
        f"simulate: CLOC-PI 2 loop ({system.n_states} + {loop.c_p.size} states), numba kernel "
        f"{fast_rate / 1e6:.2f} M steps/s vs plain numpy step {slow_rate / 1e3:.1f} k steps/s: "
        f"ratio {fast_rate / slow_rate:.0f}x (target >= 100x)",
        f"simulate: kernel = {fast_rate / 1e4:.0f}x real time at 10 kHz "
        f"(target >= 1000x, i.e. 10 M steps/s)",
        f"simulate: with saturation and 0.2-sample fractional delay on {tb_rate / 1e6:.2f} M "
        f"steps/s = {tb_rate / fast_rate:.2f}x the kernel without them (target >= 0.9x; "
        f"issue 23: >= 20 M steps/s; load average {load:.1f} on {os.cpu_count()} cores)",
    ]
    with tempfile.TemporaryDirectory() as tmp:
        cloc = Path(sys.executable).with_name("cloc")
        cmd = [str(cloc)] if cloc.exists() else [sys.executable, "-m", "cloc_cli.cli"]
        t0 = time.perf_counter()
        proc = subprocess.run(cmd + ["table2", "--out", tmp], capture_output=True, text=True,
                              cwd=ROOT, check=False)
        wall = time.perf_counter() - t0
    status = "ok" if proc.returncode == 0 else f"FAILED (exit {proc.returncode})"
    lines.append(f"simulate: `cloc table2` end to end {wall:.1f} s wall, {status} "
                 f"(target <= 30 s)")
    target(lines, fast_rate / slow_rate >= 100,
           f"kernel vs numpy step {fast_rate / slow_rate:.0f}x < 100x")
    target(lines, fast_rate >= 1e7, f"kernel {fast_rate / 1e6:.2f} M steps/s < 10 M steps/s")
    target(lines, tb_rate >= 0.9 * fast_rate,
           f"testbed features cost {fast_rate / tb_rate:.2f}x (> 1/0.9)")
    target(lines, tb_rate >= 2e7, f"kernel with the testbed's features {tb_rate / 1e6:.2f} M "
           f"steps/s < 20 M steps/s (load average {load:.1f})")
    target(lines, proc.returncode == 0 and wall <= 30, f"cloc table2: {status}, {wall:.1f} s")
    return lines


if __name__ == "__main__":
    print("\n".join(main()))
