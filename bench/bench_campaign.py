"""Benchmark of the chunk engine: 1 -> 2 worker scaling of `cloc campaign` and of the tuning
sweep, against the machine's bare scaling, in one run (issue 23 goal 5).

* **bare**: a pure-Python CPU loop in 40 chunks on the same engine
  (:func:`cloc_cli.parallel.map_chunks`): what 2 workers can give on this machine now (the 2
  cores are shared with other jobs; on a busy machine even this loop does not scale 2x).
* **campaign**: the five paper controllers on the testbed over 48 plant samples (240 Table II
  evaluations of four runs each, the designs on the model included, as a fresh command does).
* **sweep**: the CLOC-PI 1 grid at step 0.02 (101^3 combinations in 32 chunks) through
  :func:`cloc_cli.tuning.sweep.sweep`.

Each figure is the best of 3 runs alternating 1 and 2 workers (so slow phases of the machine hit
both alike). Targets: each 2-worker scaling >= 0.9 x the bare scaling, and results identical for
1 and 2 workers. A last line gives the scaling the CPU accounting predicts for an idle machine
(1-worker CPU over this process's CPU plus half the workers' in the 2-worker run): on a machine
shared with other jobs the wall-clock ratios are noisy, the CPU accounting is not.
"""

from __future__ import annotations

import os
import resource
import time
from pathlib import Path

import numpy as np

from bench._targets import target

ROOT = Path(__file__).resolve().parents[1]
#: Runs per worker count (alternating); the best is kept.
REPEATS = 3
#: Target: 2-worker scaling / bare scaling.
TARGET_FRACTION = 0.9


def _busy(n: int, chunk: int) -> int:
    """A pure-Python CPU loop (the machine's own 1 -> 2 worker scaling)."""
    s = 0
    for i in range(n):
        s += i * i
    return chunk


def _cpu() -> tuple[float, float]:
    """CPU seconds (user + system) of this process and of its finished children."""
    me, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(
        resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime, kids.ru_utime + kids.ru_stime


def _best_of(run) -> tuple[dict, dict]:
    """``run(workers) -> result``, alternated; best wall time (s) and last result per count.
    Also records the CPU time of this process and of the workers per run (``_CPU``)."""
    times: dict[int, list[float]] = {1: [], 2: []}
    cpu: dict[int, list[tuple[float, float]]] = {1: [], 2: []}
    results = {}
    for _ in range(REPEATS):
        for workers in (1, 2):
            c0 = _cpu()
            t0 = time.perf_counter()
            results[workers] = run(workers)
            times[workers].append(time.perf_counter() - t0)
            c1 = _cpu()
            cpu[workers].append((c1[0] - c0[0], c1[1] - c0[1]))
    _CPU[run] = {w: min(v, key=sum) for w, v in cpu.items()}
    return {w: min(t) for w, t in times.items()}, results


_CPU: dict = {}


def _cpu_scaling(run) -> float:
    """The 2-worker scaling the CPU accounting predicts on an otherwise idle machine: the
    1-worker CPU over (this process's CPU + the workers' CPU / 2) of the 2-worker run (the
    serial part and every overhead counted; contention from other jobs is not)."""
    one, two = _CPU[run][1], _CPU[run][2]
    return sum(one) / (two[0] + two[1] / 2)


def _bare() -> tuple[float, float]:
    from cloc_cli.parallel import map_chunks

    def run(w):
        return list(map_chunks(_busy, (1000000,), range(40), workers=w))

    best, _ = _best_of(run)
    return best[1] / best[2], _cpu_scaling(run)


def _campaign():
    from cloc_cli.io.specs import load_campaign
    from cloc_cli.simulation import campaign as cm

    camp = load_campaign(ROOT / "configs" / "campaigns" / "table2_robustness.yaml", samples=48)
    cm.warm_up()  # numba kernel compiled / loaded once, outside the timings

    def run(workers):
        cm.clear_caches()  # every run designs its controllers, as a fresh command does
        return cm.run_campaign(camp, workers=workers)

    best, res = _best_of(run)
    same = all(np.array_equal(getattr(res[1], f), getattr(res[2], f), equal_nan=True)
               for f in ("runs", "status", "design"))
    return camp, best, same, _cpu_scaling(run)


def _sweep():
    from cloc_cli.io.specs import load_tuning_spec
    from cloc_cli.tuning.model import build_model
    from cloc_cli.tuning.sweep import sweep

    problem = load_tuning_spec(ROOT / "configs" / "tuning" / "cloc_pi_1.yaml")
    model = build_model(problem, 21)
    sweep(model, 0.5, top=5, workers=1)  # kernels compiled outside the timings

    def run(w):
        return sweep(model, 0.02, top=5, workers=w)

    best, res = _best_of(run)
    same = (np.array_equal(res[1].gammas, res[2].gammas)
            and np.array_equal(res[1].objective, res[2].objective))
    return res[1].combinations, res[1].chunks, best, same, _cpu_scaling(run)


def main() -> list[str]:
    cores = os.cpu_count() or 1
    bare, bare_cpu = _bare()
    camp, tc, same_c, cpu_c = _campaign()
    combos, chunks, ts, same_s, cpu_s = _sweep()
    sc, ss = tc[1] / tc[2], ts[1] / ts[2]
    lines = [
        f"bare pure-CPU loop on the engine: 2 workers {bare:.2f}x of 1 ({cores} cores, "
        f"best of {REPEATS} alternating)",
        f"campaign: {camp.n_tasks} Table II evaluations ({len(camp.controllers)} controllers x "
        f"{len(camp.samples)} samples, designs included): 1 worker {tc[1]:.2f} s, 2 workers "
        f"{tc[2]:.2f} s, scaling {sc:.2f}x = {sc / bare:.2f} of bare (target >= "
        f"{TARGET_FRACTION}); identical: {same_c}",
        f"sweep: {combos:,} combinations in {chunks} chunks: 1 worker {ts[1]:.2f} s, 2 workers "
        f"{ts[2]:.2f} s, scaling {ss:.2f}x = {ss / bare:.2f} of bare (target >= "
        f"{TARGET_FRACTION}); identical: {same_s}",
        f"CPU accounting (the scaling an idle machine would give: serial part and overheads "
        f"counted, other jobs not): bare {bare_cpu:.2f}x, campaign {cpu_c:.2f}x = "
        f"{cpu_c / bare_cpu:.2f} of bare, sweep {cpu_s:.2f}x = {cpu_s / bare_cpu:.2f} of bare",
    ]
    target(lines, same_c, "campaign results differ between 1 and 2 workers")
    target(lines, same_s, "sweep results differ between 1 and 2 workers")
    target(lines, cores < 2 or sc >= TARGET_FRACTION * bare,
           f"campaign 2-worker scaling {sc:.2f}x < {TARGET_FRACTION} x bare {bare:.2f}x")
    target(lines, cores < 2 or ss >= TARGET_FRACTION * bare,
           f"sweep 2-worker scaling {ss:.2f}x < {TARGET_FRACTION} x bare {bare:.2f}x")
    return lines


if __name__ == "__main__":
    print("\n".join(main()))
