"""The one ranking rule (cloc_cli.simulation.ranking), against a brute-force tau-b."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from cloc_cli.simulation import ranking
from cloc_cli.simulation.table2 import kendall_tau as table2_tau


def _tau_b_brute(x, y) -> float:
    """Kendall tau-b by counting pairs (the textbook definition; +inf compares as usual)."""
    conc = disc = tx = ty = 0
    for i, j in itertools.combinations(range(len(x)), 2):
        dx, dy = np.sign(x[i] - x[j]) if x[i] != x[j] else 0, np.sign(y[i] - y[j])
        if dx == 0 and dy == 0:
            continue
        if dx == 0:
            tx += 1
        elif dy == 0:
            ty += 1
        elif dx == dy:
            conc += 1
        else:
            disc += 1
    return (conc - disc) / math.sqrt((conc + disc + tx) * (conc + disc + ty))


def test_diverged_counts_as_worst_not_dropped():
    # old cloc table2 dropped the diverged run (tau 1 over two entries); the rule ranks it worst
    values = np.array([1.0, 2.0, np.nan])
    paper = np.array([2.0, 3.0, 1.0])
    assert ranking.kendall_tau(values, paper) == pytest.approx(-1 / 3, abs=1e-12)
    assert table2_tau(values, paper) == ranking.kendall_tau(values, paper)
    assert ranking.kendall_tau(values, paper, include=[True, True, False]) == 1.0


def test_nan_reference_left_out_and_undefined_cases():
    assert ranking.kendall_tau([1.0, 2.0, 3.0], [1.0, np.nan, 2.0]) == 1.0
    assert math.isnan(ranking.kendall_tau([1.0, 2.0], [500.0, 500.0]))  # constant paper column
    assert math.isnan(ranking.kendall_tau([np.nan, np.inf], [1.0, 2.0]))  # all diverged: tied
    assert math.isnan(ranking.kendall_tau([1.0, 2.0], [1.0, np.nan]))  # one compared entry
    assert math.isnan(ranking.kendall_tau([], []))


def test_against_brute_force_with_ties_and_divergence():
    rng = np.random.default_rng(7)
    for _ in range(200):
        n = int(rng.integers(2, 8))
        x = rng.integers(0, 4, n).astype(float)
        x[rng.random(n) < 0.2] = np.nan
        y = rng.integers(0, 4, n).astype(float)
        got = ranking.kendall_tau(x, y)
        xv = np.where(np.isfinite(x), x, np.inf)
        if np.unique(xv).size < 2 or np.ptp(y) == 0:
            assert math.isnan(got)
        else:
            assert got == pytest.approx(_tau_b_brute(xv, y), abs=1e-11)


def test_ranks_and_first_shares():
    np.testing.assert_array_equal(ranking.ranks([3.0, np.nan, 1.0, 1.0, np.inf]),
                                  [3.0, 4.5, 1.5, 1.5, 4.5])
    np.testing.assert_array_equal(ranking.first_shares([2.0, 1.0, 1.0]), [0.0, 0.5, 0.5])
    np.testing.assert_array_equal(ranking.first_shares([np.nan, np.nan]), [0.5, 0.5])


def test_columns_and_shapes():
    v = np.array([[1.0, 1.0], [2.0, np.nan], [3.0, 0.5]])
    ref = np.array([[1.0, 1.0], [2.0, 2.0], [3.0, 3.0]])
    taus = ranking.kendall_taus(v, ref)
    assert taus[0] == 1.0
    assert taus[1] == pytest.approx(_tau_b_brute([1.0, np.inf, 0.5], [1.0, 2.0, 3.0]))
    with pytest.raises(ValueError):
        ranking.kendall_tau([1.0, 2.0], [1.0])
