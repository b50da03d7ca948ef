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
1 and 2 workers.
"""

from __future__ import annotations

import os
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


def _best_of(run) -> tuple[dict, dict]:
    """``run(workers) -> result``, alternated; best wall time (s) and last result per count."""
    times: dict[int, list[float]] = {1: [], 2: []}
    results = {}
    for _ in range(REPEATS):
        for workers in (1, 2):
            t0 = time.perf_counter()
            results[workers] = run(workers)
            times[workers].append(time.perf_counter() - t0)
    return {w: min(t) for w, t in times.items()}, results


def _bare() -> float:
    from cloc_cli.parallel import map_chunks

    best, _ = _best_of(lambda w: list(map_chunks(_busy, (1000000,), range(40), workers=w)))
    return best[1] / best[2]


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
    return camp, best, same


def _sweep():
    from cloc_cli.io.specs import load_tuning_spec
    from cloc_cli.tuning.model import build_model
    from cloc_cli.tuning.sweep import sweep

    problem = load_tuning_spec(ROOT / "configs" / "tuning" / "cloc_pi_1.yaml")
    model = build_model(problem, 21)
    sweep(model, 0.5, top=5, workers=1)  # kernels compiled outside the timings
    best, res = _best_of(lambda w: sweep(model, 0.02, top=5, workers=w))
    same = (np.array_equal(res[1].gammas, res[2].gammas)
            and np.array_equal(res[1].objective, res[2].objective))
    return res[1].combinations, res[1].chunks, best, same


def main() -> list[str]:
    cores = os.cpu_count() or 1
    bare = _bare()
    camp, tc, same_c = _campaign()
    combos, chunks, ts, same_s = _sweep()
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
