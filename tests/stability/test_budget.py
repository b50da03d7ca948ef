"""The cost rule of the sampled certificate without a time limit (issue 21: bounded, predictable
cost; a loop whose LMI is too large is refused before solving, with the reason in its verdict).

Reference loop: the Clegg integrator of test_sampled.py (certified in about a second); the rule's
threshold is lowered below its estimate so that the rule acts on it.
"""

from __future__ import annotations

import time

import numpy as np
import pytest

from cloc_cli.model.plant import plant_from_tf
from cloc_cli.model.system import ResetSystem
from cloc_cli.stability import sampled as ss
from cloc_cli.stability import sampled_verdict as sv

PLANT = plant_from_tf([1.0, 1.0], [1.0, 0.2, 0.0])
LOOP = ss.sampled_loop(PLANT, ResetSystem([[0.0]], [1.0], [1.0], 0.0, [0.3], ("clegg",)), 0.01)


def test_untimed_loop_above_the_estimate_rule_is_refused_quickly(monkeypatch):
    monkeypatch.setattr(ss, "UNTIMED_MAX_ESTIMATE_S", 1e-6)
    said = []
    start = time.perf_counter()
    res = sv.analyse_sampled(LOOP, seed=0, n_runs=12, progress=said.append)
    assert time.perf_counter() - start < 30           # no solve: simulations only
    cert = res.certificate
    assert not cert.certified and cert.n_solves == 0 and cert.solve_seconds == 0 and not said
    assert res.verdict == sv.VERDICT_SAMPLED_DECAY    # the loop decays in simulation
    # the reason, in numbers, is in the verdict's sentence (summary.csv's description)
    text = res.describe(timing=False)
    assert f"not certified: not attempted: N = {cert.N} samples for {LOOP.n} states" in text
    assert f"{cert.size['variables']} variables" in text and "work units" in text
    assert "above the 1e-06 s a loop gets without a time limit" in text


class _Attempted(Exception):
    pass


def test_a_time_limit_lifts_the_estimate_rule(monkeypatch):
    # with a time limit the same loop is attempted (the first solve is reached; not run here)
    monkeypatch.setattr(ss, "UNTIMED_MAX_ESTIMATE_S", 1e-6)

    def attempted(*args, **kwargs):
        raise _Attempted(kwargs.get("time_limit_s"))

    monkeypatch.setattr(ss, "_solve_lmi", attempted)
    with pytest.raises(_Attempted) as info:
        ss.sampled_certificate(LOOP, seed=0, n_runs=12, time_limit_s=600)
    assert 0 < info.value.args[0] <= 600


def test_untimed_solves_get_the_loop_budget(monkeypatch):
    # without a time limit the first Clarabel solve is bounded by the loop's budget (reached,
    # not run)
    def attempted(*args, **kwargs):
        raise _Attempted(kwargs.get("time_limit_s"))

    monkeypatch.setattr(ss, "_solve_lmi", attempted)
    with pytest.raises(_Attempted) as info:
        ss.sampled_certificate(LOOP, seed=0, n_runs=12)
    assert info.value.args[0] is not None and 0 < info.value.args[0] <= ss.UNTIMED_LOOP_LIMIT_S


def test_a_stalled_solve_names_where_its_dual_weight_lies(monkeypatch):
    # a NumericalError / InsufficientProgress solve (the testbed CLOC-PI's) reports the dual
    # weight of its last iterate, largest first, in the certificate's note
    from cloc_cli.stability.reset_map_lmi import _Solution

    def stalled(trs, n, **kwargs):
        duals = np.zeros(len(trs))
        duals[:3] = [1.0, 3.0, 0.5]
        return _Solution("NumericalError", -np.inf, None, [], duals, 0.1)

    monkeypatch.setattr(ss, "_solve_lmi", stalled)
    cert = ss.sampled_certificate(LOOP, seed=0, n_runs=12)
    trs = ss._transitions(LOOP.transformed(cert.T), cert.N, {})
    assert not cert.certified and cert.n_solves == 1
    assert cert.note == (f"solver: NumericalError (dual weight at its last iterate: "
                         f"{trs[1].label} (67 %), {trs[0].label} (22 %), {trs[2].label} (11 %))")
