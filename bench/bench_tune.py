"""Benchmarks of ``cloc tune`` (issues 3 and 13), all measured in the same run on the CLOC-1
problem (Table I filter, order -0.5 + 0.9475j over two decades, N = 3) with the default
objective (least-squares slopes at M = 21 frequencies over 1/3 decade around the 150 Hz
crossover).

(a) the full ``delta = 0.01`` grid (201^3 = 8.1 M combinations) on 2 workers: wall time vs the
    60 s target, and combinations x frequencies per second;
(b) batched evaluation (numba kernel over a chunk) vs a naive loop of one core
    ``describing_function`` call per combination: throughput ratio, target >= 100x;
(c) 2 workers vs 1 (best of 3 alternating runs each): speed-up, target >= 1.7x;
(d) coarse-to-fine (``delta = 0.1`` grid + L-BFGS-B refinement from its 5 best points) vs the
    full ``delta = 0.01`` optimum: objective within 1 % with >= 100x fewer DF evaluations
    (the default objective is exact, so refinement reaches ~0 where the grid stops at its step);
(e) kernel throughput of the default objective vs the band-wide RMS objective of issue 3 (same
    M = 21, same combinations, best of 3 alternating runs): ratio >= 0.8.
"""

from __future__ import annotations

import dataclasses
import os
import time
from pathlib import Path

import numpy as np

from bench._targets import target
from cloc_cli.io.specs import load_tuning_spec
from cloc_cli.model.df import describing_function
from cloc_cli.tuning.model import build_model, evaluate
from cloc_cli.tuning.objective import Objective
from cloc_cli.tuning.problem import ClocProblem
from cloc_cli.tuning.refine import refine
from cloc_cli.tuning.sweep import CHUNK_SIZE, sweep

ROOT = Path(__file__).resolve().parents[1]


def cloc1() -> ClocProblem:
    """The CLOC-1 tuning problem of the paper (Table I filter), from the shipped spec."""
    return load_tuning_spec(ROOT / "configs" / "tuning" / "cloc_pi_1.yaml")


_BATCH: dict = {}


def _burn(_: int) -> int:
    evaluate(_BATCH["model"], _BATCH["gammas"])
    return 0


def bare_parallel_speedup(model, tasks: int = 16) -> float:
    """Speed-up of 2 bare processes over 1 on identical kernel calls: what the machine can
    give right now (other jobs share these 2 cores)."""
    import concurrent.futures as cf
    import multiprocessing as mp

    _BATCH.update(model=model, gammas=np.random.default_rng(1).uniform(-1, 1, (60000, 3)))
    times = []
    for workers in (1, 2):
        with cf.ProcessPoolExecutor(workers, mp_context=mp.get_context("fork")) as ex:
            list(ex.map(_burn, range(workers)))  # warm up
            t0 = time.perf_counter()
            list(ex.map(_burn, range(tasks)))
            times.append(time.perf_counter() - t0)
    return times[0] / times[1]


def main() -> list[str]:
    prob = cloc1()
    model = build_model(prob, 21)
    M = model.points
    evaluate(model, np.zeros((1, 3)))  # compile the kernel outside the timings
    lines = []

    # (b) batched vs naive one-DF-call-per-combination
    rng = np.random.default_rng(0)
    naive_g = rng.uniform(-1, 1, size=(100, 3))
    t0 = time.perf_counter()
    for g in naive_g:
        describing_function(prob.system(g), model.omega)
    naive_rate = naive_g.shape[0] / (time.perf_counter() - t0)
    batch_g = rng.uniform(-1, 1, size=(CHUNK_SIZE * 4, 3))
    t0 = time.perf_counter()
    evaluate(model, batch_g)
    batch_rate = batch_g.shape[0] / (time.perf_counter() - t0)
    ratio_b = batch_rate / naive_rate
    lines.append(f"(b) batched {batch_rate:,.0f} comb/s vs naive DF loop {naive_rate:,.0f} "
                 f"comb/s: {ratio_b:,.0f}x (target >= 100x)")

    # (a) the full delta = 0.01 grid on 2 workers
    t0 = time.perf_counter()
    full2 = sweep(model, 0.01, top=5, workers=2)
    t2 = time.perf_counter() - t0
    rate = full2.evaluations / t2
    lines.append(f"(a) delta = 0.01, N = 3: {full2.combinations:,} combinations x {M} freq in "
                 f"{t2:.1f} s on 2 workers ({rate:,.0f} comb x freq / s); target <= 60 s: "
                 f"{60 / t2:.1f}x margin")
    target(lines, t2 <= 60, f"(a) full delta = 0.01 grid took {t2:.1f} s > 60 s")

    # (c) 2 workers vs 1 on a 134^3 grid (2.4 M combinations), alternating runs, best of 3
    # each (other jobs share this machine: the minimum is the least disturbed run)
    # the machine's bare 2-vs-1 speed-up is measured between the rounds, best of 3 as well
    times = {1: [], 2: []}
    bares = []
    for _ in range(3):
        for workers in (1, 2):
            t0 = time.perf_counter()
            res = sweep(model, 0.015, top=5, workers=workers)
            times[workers].append(time.perf_counter() - t0)
            if workers == 1:
                ref_obj = res.objective
            else:
                assert np.array_equal(ref_obj, res.objective)
        bares.append(bare_parallel_speedup(model))
    t1c, t2c = min(times[1]), min(times[2])
    bare = max(bares)
    of_bare = t1c / t2c / bare
    lines.append(f"(c) 2 workers {t2c:.2f} s vs 1 worker {t1c:.2f} s (best of 3, "
                 f"{res.combinations:,} comb): {t1c / t2c:.2f}x (target >= 1.7x); bare 2-vs-1 "
                 f"process speed-up of the machine right now: {bare:.2f}x (best of 3: "
                 f"{', '.join(f'{b:.2f}' for b in bares)}); sweep scaling = {of_bare:.2f} of "
                 f"bare (issue 23 target >= 0.9; load average {os.getloadavg()[0]:.1f})")
    target(lines, of_bare >= 0.9, f"(c) sweep 2-worker scaling {of_bare:.2f} of bare < 0.9")
    # a loaded machine cannot give 1.7x; then the target is what two bare processes got
    target(lines, t1c / t2c >= min(1.7, 0.95 * bare),
           f"(c) 2 workers {t1c / t2c:.2f}x < min(1.7, 0.95 x bare {bare:.2f}x)")

    # (d) coarse-to-fine vs full grid optimum
    coarse = sweep(model, 0.1, top=5, workers=1)
    ref = refine(model, coarse.gammas)
    best = min(p.objective for p in ref.points)
    evals = coarse.evaluations + ref.evaluations
    rel = (best - full2.objective[0]) / full2.objective[0]
    lines.append(f"(d) coarse-to-fine J = {best:.6g} vs full-grid J = {full2.objective[0]:.6g} "
                 f"({100 * rel:+.3f} %, target within 1 %) with {evals:,} vs "
                 f"{full2.evaluations:,} DF evaluations: {full2.evaluations / evals:,.0f}x fewer "
                 "(target >= 100x)")
    # (e) default objective vs the band-wide RMS objective (the objective of issue 3)
    band = dataclasses.replace(prob, objective=Objective("band", "rms", prob.centre_hz,
                                                         prob.band_hz, points=M))
    band_model = build_model(band, M)
    evaluate(band_model, np.zeros((1, 3)))
    rates = {"default": [], "band": []}
    for _ in range(3):
        for key, mdl in (("default", model), ("band", band_model)):
            t0 = time.perf_counter()
            evaluate(mdl, batch_g)
            rates[key].append(batch_g.shape[0] / (time.perf_counter() - t0))
    ratio_e = max(rates["default"]) / max(rates["band"])
    lines.append(f"(e) default objective {max(rates['default']):,.0f} comb/s vs band RMS "
                 f"{max(rates['band']):,.0f} comb/s: {ratio_e:.2f}x (target >= 0.8x)")
    target(lines, ratio_e >= 0.8, f"(e) default objective throughput {ratio_e:.2f}x < 0.8x")
    target(lines, ratio_b >= 100, f"(b) batched evaluation {ratio_b:.0f}x < 100x")
    target(lines, rel <= 0.01 and full2.evaluations / evals >= 100,
           f"(d) coarse-to-fine {100 * rel:+.3f} % / {full2.evaluations / evals:.0f}x fewer")
    return lines


if __name__ == "__main__":
    for line in main():
        print(line)
