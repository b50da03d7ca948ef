"""Benchmarks of the sampled-data loop (`cloc simulate`, `cloc table2`).

Ratios are measured in the same run: the numba kernel against the plain per-step numpy loop
(:func:`cloc_cli.simulation.loop.simulate_reference`) on the CLOC-PI 2 loop, the kernel with the
testbed's features (saturation at +-10 V, 0.2 samples of fractional delay) against the kernel
without them, the kernel's throughput against real time at 10 kHz, and `cloc table2` end to
end. The issue-23 target (20 M steps/s for CLOC-PI 2 with the features on) is absolute: it is
checked on the steps per CPU-second of this single-threaded run (what the wall rate is on a quiet
machine) and printed with the wall rate and the machine's load.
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


def _best_wall_and_cpu(fn, repeat: int) -> tuple[float, float]:
    """Shortest wall time and shortest CPU time (``time.process_time``: this process, one thread
    here) of ``repeat`` calls (s): on a loaded machine the CPU time is the run's own cost."""
    wall = cpu = np.inf
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        cpu = min(cpu, time.process_time() - c0)
        wall = min(wall, time.perf_counter() - t0)
    return wall, cpu


_COLD_RUN = """
import sys, time
import numpy as np
from cloc_cli.io.specs import load_controller
from cloc_cli.simulation.discrete import discretise_loop
from cloc_cli.simulation.loop import LoopOptions, simulate
ctrl = load_controller(sys.argv[1])
loop = discretise_loop(ctrl.plant, ctrl.compile(), 1e-4)
n = int(sys.argv[2])
r = np.full(n, 1e-6)
simulate(loop, r[:1000], None, np.zeros(1000), LoopOptions(quantum=1e-7))  # generic kernel
t0 = time.process_time()
simulate(loop, r, None, np.zeros(n), LoopOptions(quantum=1e-7))
print(time.process_time() - t0)
"""


def _threshold_lines(loop, r, noise, opts) -> list[str]:
    """Where :data:`cloc_cli.simulation.kernel.MIN_SPECIALISED_SAMPLES` comes from: the
    generic kernel just below the threshold against the specialised variant at it (per
    sample, CPU), and the variant's compile cost on a cold numba cache (a fresh process with
    an empty ``NUMBA_CACHE_DIR``: a run at the threshold minus a run one sample shorter)."""
    from cloc_cli.simulation.kernel import MIN_SPECIALISED_SAMPLES as n

    below = _best_wall_and_cpu(lambda: simulate_at(loop, r, noise, opts, n - 1), 5)[1] / (n - 1)
    at = _best_wall_and_cpu(lambda: simulate_at(loop, r, noise, opts, n), 5)[1] / n
    cold = []
    for length in (n - 1, n):
        with tempfile.TemporaryDirectory() as cache:
            env = dict(os.environ, NUMBA_CACHE_DIR=cache)
            spec = str(ROOT / "configs" / "controllers" / "cloc_pi_2.yaml")
            out = subprocess.run([sys.executable, "-c", _COLD_RUN, spec, str(length)],
                                 capture_output=True, text=True, env=env, cwd=ROOT,
                                 check=True, timeout=600)
            cold.append(float(out.stdout.split()[-1]))
    compile_s = cold[1] - cold[0]
    saved = below - at
    even = compile_s / saved if saved > 0 else float("inf")
    return [f"simulate: kernel variant threshold {n} samples: generic {below * 1e9:.1f} ns/sample "
            f"(at {n - 1}) vs specialised {at * 1e9:.1f} ns/sample (at {n}), "
            f"{saved * 1e9:.1f} ns saved per sample; compiling the variant on a cold cache "
            f"{compile_s:.2f} s CPU = {even / 1e6:.0f} M samples of saving (then cached: "
            f"every later run of >= {n} samples saves from its first sample)"]


def simulate_at(loop, r, noise, opts, n: int):
    """One `simulate` of the first ``n`` samples (n - 1 and n straddle the variant
    threshold)."""
    from cloc_cli.simulation.loop import simulate

    return simulate(loop, r[:n], None, noise[:n], opts)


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
    t_fast, c_fast = _best_wall_and_cpu(lambda: simulate(loop, r, None, noise, opts), 5)
    # the testbed's features: saturation on (limits the feedback-only scan never reaches, so
    # the loop stays the converging one; the clipping branch runs every sample) and 0.2
    # samples of fractional delay (the testbed's computation delay)
    loop_tb = discretise_loop(ctrl.plant, system, Ts, 0.2)
    opts_tb = LoopOptions(quantum=1e-7, saturation=(-1e6, 1e6), max_error=1.0, max_state=1e300)
    simulate(loop_tb, r[:1000], None, noise[:1000], opts_tb)  # compile / load the cache
    res_tb = simulate(loop_tb, r, None, noise, opts_tb)
    if res_tb.diverged:
        raise RuntimeError("the benchmark loop with delay diverged")
    t_tb, c_tb = _best_wall_and_cpu(lambda: simulate(loop_tb, r, None, noise, opts_tb), 5)
    n_slow = 20000
    t_slow = _best_of(lambda: simulate_reference(loop, r[:n_slow], None, noise[:n_slow], opts,
                                                 ordered=False), 1)
    fast_rate = n_fast / t_fast
    tb_rate = n_fast / t_tb
    fast_cpu, tb_cpu = n_fast / c_fast, n_fast / c_tb
    slow_rate = n_slow / t_slow
    load = os.getloadavg()[0]
    lines = [
        f"simulate: CLOC-PI 2 loop ({system.n_states} + {loop.c_p.size} states), numba kernel "
        f"{fast_rate / 1e6:.2f} M steps/s vs plain numpy step {slow_rate / 1e3:.1f} k steps/s: "
        f"ratio {fast_rate / slow_rate:.0f}x (target >= 100x)",
        f"simulate: kernel = {fast_rate / 1e4:.0f}x real time at 10 kHz "
        f"(target >= 1000x, i.e. 10 M steps/s)",
        f"simulate: with saturation and 0.2-sample fractional delay on {tb_rate / 1e6:.2f} M "
        f"steps/s = {tb_rate / fast_rate:.2f}x the kernel without them (target >= 0.9x)",
        f"simulate: CLOC-PI 2, `simulate` end to end, per CPU-second (best of 5, one thread): "
        f"{fast_cpu / 1e6:.2f} M steps/s without, {tb_cpu / 1e6:.2f} M steps/s with saturation "
        f"and fractional delay ({tb_cpu / fast_cpu:.2f}x); wall {fast_rate / 1e6:.2f} / "
        f"{tb_rate / 1e6:.2f} M steps/s at load average {load:.1f} on {os.cpu_count()} cores; "
        f"issue 23 target >= 20 M steps/s with them: "
        f"{'met' if tb_cpu >= 2e7 else 'MISSED'} per CPU-second, "
        f"{'met' if tb_rate >= 2e7 else 'missed'} on the wall clock",
    ]
    lines.extend(_threshold_lines(loop, r, noise, opts))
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
    target(lines, tb_cpu >= 2e7, f"kernel with the testbed's features {tb_cpu / 1e6:.2f} M "
           f"steps per CPU-second < 20 M (wall {tb_rate / 1e6:.2f} M steps/s, load average "
           f"{load:.1f})")
    target(lines, proc.returncode == 0 and wall <= 30, f"cloc table2: {status}, {wall:.1f} s")
    return lines


if __name__ == "__main__":
    print("\n".join(main()))
