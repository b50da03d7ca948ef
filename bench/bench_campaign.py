"""Benchmark of `cloc campaign`: Table II evaluations per second on 1 and 2 local workers.

One run measures both on the same campaign (the five paper controllers on the testbed over 24
plant samples: 120 Table II evaluations of four runs each, designs on the model included, as in
a real campaign) and checks that both give identical results. The 1 -> 2 worker scaling is
compared with the scaling of a pure-CPU loop on the same engine in the same run (the 2 cores
are shared with other jobs: on a busy machine even that loop does not scale), so the target is
a ratio of ratios: the campaign keeps >= 70 % of the scaling the machine offers.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np

from bench._targets import target

ROOT = Path(__file__).resolve().parents[1]


def _busy(n: int, chunk: int) -> int:
    """A pure-Python CPU loop (the machine's own 1 -> 2 worker scaling)."""
    s = 0
    for i in range(n):
        s += i * i
    return chunk


def _baseline_scaling() -> float:
    from cloc_cli.parallel import map_chunks

    t = {}
    for w in (1, 2):
        t0 = time.perf_counter()
        list(map_chunks(_busy, (200000,), range(40), workers=w))
        t[w] = time.perf_counter() - t0
    return t[1] / t[2]


def main() -> list[str]:
    from cloc_cli.io.specs import load_campaign
    from cloc_cli.simulation import campaign as cm

    spec = ROOT / "configs" / "campaigns" / "table2_robustness.yaml"
    camp = load_campaign(spec, samples=24)
    cm.warm_up()  # numba kernel compiled / loaded once, outside the timings
    times, results = {}, {}
    for workers in (1, 2):
        cm.clear_caches()  # every run designs its controllers, as a fresh command does
        t0 = time.perf_counter()
        results[workers] = cm.run_campaign(camp, workers=workers)
        times[workers] = time.perf_counter() - t0
    same = all(np.array_equal(getattr(results[1], f), getattr(results[2], f), equal_nan=True)
               for f in ("runs", "status", "design"))
    rate = {w: camp.n_tasks / t for w, t in times.items()}
    scaling = rate[2] / rate[1]
    baseline = _baseline_scaling()
    cores = os.cpu_count() or 1
    lines = [
        f"campaign: {camp.n_tasks} Table II evaluations ({len(camp.controllers)} controllers x "
        f"{len(camp.samples)} plant samples, designs included): 1 worker {rate[1]:.1f}/s, "
        f"2 workers {rate[2]:.1f}/s, scaling {scaling:.2f}x; a pure-CPU loop on the same "
        f"engine scales {baseline:.2f}x on this machine now ({cores} cores); campaign / "
        f"baseline {scaling / baseline:.2f} (target >= 0.7); results identical: {same}",
    ]
    target(lines, same, "campaign results differ between 1 and 2 workers")
    target(lines, cores < 2 or scaling >= 0.7 * baseline,
           f"campaign 1 -> 2 worker scaling {scaling:.2f}x < 0.7 x the machine's "
           f"{baseline:.2f}x")
    return lines


if __name__ == "__main__":
    print("\n".join(main()))
