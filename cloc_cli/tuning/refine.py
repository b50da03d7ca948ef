"""Bounded L-BFGS-B refinement of the best grid points."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np
import scipy.optimize

from .model import CONSTRAINT_PENALTY, SlopeModel, evaluate

# ----------------------------------------------------------------------------- refinement


@dataclass(frozen=True)
class TunePoint:
    """One candidate ``A_rho`` with its objective, the slopes its objective measures, and the
    named measures (:data:`cloc_cli.tuning.run.MEASURE_COLUMNS`, filled in by
    :func:`cloc_cli.tuning.run.tune_cloc`; None where undefined)."""

    gammas: np.ndarray
    objective: float
    gain_slope: float
    phase_slope: float
    source: str  # "grid" | "refined" | "family" | "reference"
    measures: dict = field(default_factory=dict, compare=False)

    def with_measures(self, measures: dict) -> TunePoint:
        return dataclasses.replace(self, measures=dict(measures))


def point(model: SlopeModel, gammas, source: str) -> TunePoint:
    res = evaluate(model, np.asarray(gammas, float)[None, :])
    return TunePoint(np.asarray(gammas, float).copy(), float(res.objective[0]),
                     float(res.gain_slope[0]), float(res.phase_slope[0]), source)


@dataclass(frozen=True)
class Refinement:
    """Refined points (one per seed, never worse than its seed) and the DF evaluations used."""

    points: list[TunePoint]
    evaluations: int


def refine(model: SlopeModel, seeds, max_iter: int = 200) -> Refinement:
    """Bounded L-BFGS-B from each seed in ``[-1, 1]^N`` on the objective ``J`` (plus
    ``CONSTRAINT_PENALTY`` x the squared loop-constraint shortfall when the model has one).

    Parameters
    ----------
    seeds : array_like, shape (K, N)

    Returns
    -------
    Refinement
        ``points[i]`` is the better of seed ``i`` and its local optimum (source ``refined``).
    """
    seeds = np.atleast_2d(np.asarray(seeds, float))
    n = seeds.shape[1]
    history: list[float] = []  # every objective evaluation, in order

    def fun(x):
        res = evaluate(model, x[None, :])
        v = float(res.raw[0]) + CONSTRAINT_PENALTY * float(res.violation[0]) ** 2
        history.append(v)
        return v if math.isfinite(v) else 1e6

    out = []
    extra = 0
    for seed in seeds:
        start = len(history)
        res = scipy.optimize.minimize(fun, seed, method="L-BFGS-B", bounds=[(-1.0, 1.0)] * n,
                                      options=dict(maxiter=max_iter, ftol=1e-14, gtol=1e-10))
        f0 = history[start]  # L-BFGS-B evaluates the seed first
        best = point(model, seed, "refined")
        extra += 1
        if res.fun < f0:
            moved = point(model, np.clip(res.x, -1.0, 1.0), "refined")
            extra += 1
            if moved.objective <= best.objective:  # never worse than its seed (score)
                best = moved
        out.append(best)
    # + the evaluations in point(): all DF evaluations are counted
    return Refinement(out, (len(history) + extra) * model.points)
