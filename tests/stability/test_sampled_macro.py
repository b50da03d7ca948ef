"""Tests of the macro form of the sampled certificate (issue 21): up to ``K - 1`` consecutive
one-sample reset intervals merged into the next transition, a checkpoint of kind ``C`` after
``K`` of them (cloc_cli.stability.sampled_transitions._macro_transitions, the rebuild in
sampled_check, the checkpoint rule in sampled_runs.simulate_sampled).

Two loops: the testbed CLOC-PI 1 (spyder.yaml: surrogate plant, 0.2-sample delay), which chatters
in one-sample intervals, for the transitions and the checkpoint rule (numpy only: its macro LMI,
353 transitions, ends in Clarabel NumericalError, docs/stability.md); and the Clegg loop of
test_sampled.py sampled at 10 Hz (short intervals, a 3-state LMI of about 300 transitions solved
in seconds) for whole certificates of the macro form. The Clegg loop does not *need* the macro
form (the form of sampled.py certifies it too); no small loop that needs it was found.
"""

from __future__ import annotations

from collections import Counter

import numpy as np
import pytest

from cloc_cli.errors import AnalysisError
from cloc_cli.model.plant import plant_from_tf
from cloc_cli.model.system import ResetSystem
from cloc_cli.stability import sampled as ss
from cloc_cli.stability.sampled_check import _rebuild

PLANT = plant_from_tf([1.0, 1.0], [1.0, 0.2, 0.0])
SLOW = 0.1          # s: 10 Hz
K = 3


def clegg_loop(gamma: float) -> ss.SampledLoop:
    return ss.sampled_loop(PLANT, ResetSystem([[0.0]], [1.0], [1.0], 0.0, [gamma], ("clegg",)),
                           SLOW)


@pytest.fixture(scope="module")
def testbed():
    """CLOC-PI 1 on the testbed experiment, in the certificate's coordinates, and 12 starts."""
    from cloc_cli.api.stability import _load, _sampled_plant, _sampled_setup

    T_s, delay, method, truth, model, sat = _sampled_setup("configs/experiments/spyder.yaml",
                                                           None, None)
    (_, c, p), = _load(["configs/controllers/cloc_pi_1.yaml"], None)
    compiled, _ = c.compile_with_kp(p)
    plant, _ = _sampled_plant(p, truth, model, sat)
    loop = ss.sampled_loop(plant, compiled, T_s, delay=delay, discretisation=method)
    T = ss.certificate_scaling(loop.Phi, loop.J)
    return loop.transformed(T), ss.initial_states(loop, T, 12, 0) @ T.T


@pytest.fixture(scope="module")
def macro_cert():
    return ss.sampled_certificate(clegg_loop(0.0), seed=0, n_runs=24, macro=K, macro_first=True,
                                  n_check_runs=200)


def test_macro_transitions_match_their_rebuild_from_matrix_powers(testbed):
    zl, _ = testbed
    trs = ss._macro_transitions(zl, 49, K, {})
    # 2 sources x (K prefixes x (48 intervals + RT + RZ) + RC) + 49 TR + TT + TZ
    assert len(trs) == 2 * (K * 50 + 1) + 49 + 2
    assert {getattr(tr, "ones", 0) for tr in trs} == set(range(K))
    for tr in trs:
        M, E, W = _rebuild(zl, tr)
        scale = np.abs(tr.M).max()
        np.testing.assert_allclose(M, tr.M, rtol=0, atol=1e-10 * scale, err_msg=tr.label)
        if tr.E is None:
            np.testing.assert_allclose(W @ W.T, tr.W @ tr.W.T, atol=1e-9, err_msg=tr.label)
        else:
            np.testing.assert_allclose(E, tr.E, atol=1e-9, err_msg=tr.label)


def _explain(zl, trs, runs):
    """Per consecutive checkpoint pair: the label of the transition whose map carries the first
    state to the second, whose kinds match and whose sign rows hold (None if none)."""
    labels = []
    for kinds, states, logs, _ in runs.checkpoints:
        for a in range(len(kinds) - 1):
            xa, xb = states[a], states[a + 1] * np.exp(logs[a + 1] - logs[a])
            found = None
            for tr in trs:
                if tr.kind_in != kinds[a] or tr.kind_out != kinds[a + 1]:
                    continue
                if np.linalg.norm(tr.M @ xa - xb) > 1e-8 * np.linalg.norm(xb):
                    continue
                tol = -1e-9 * np.linalg.norm(xa)         # the symmetry x -> -x: either sign
                if tr.E is None or max(np.min(tr.E @ xa), np.min(-tr.E @ xa)) >= tol:
                    found = tr.label
                    break
            labels.append(found)
    return labels


def test_macro_checkpoints_are_chains_of_macro_transitions(testbed):
    # every step between two checkpoints of the macro rule is one transition of the macro
    # form, with its sign rows satisfied: the condition the LMI imposes covers every step
    zl, x0 = testbed
    N = 49
    runs = ss.simulate_sampled(zl, x0, 3000, n_tail=N, macro=K)
    labels = _explain(zl, ss._macro_transitions(zl, N, K, {}), runs)
    assert None not in labels
    used = Counter(labels)
    # the chattering cycle (15 or 16, 2, 2, 1, 1, 1, 1, 1) of about 25 samples: the 12 runs of
    # 3000 samples hold about 1,400 cycles, each with one RC and one prefixed 15/16 step (100:
    # a fourteenth of that, so a rule that drops C or the prefixes fails)
    assert used["RC"] > 100 and used["1,1,RR15 from C"] + used["1,1,RR16 from C"] > 100
    kinds = Counter(k for ks, *_ in runs.checkpoints for k in ks)
    plain = ss.simulate_sampled(zl, x0, 3000, n_tail=N)
    assert kinds["C"] > 0
    assert sum(kinds.values()) < sum(len(ks) for ks, *_ in plain.checkpoints)
    # the form of sampled.py's docstring does not explain these steps (the rule differs)
    assert None in _explain(zl, ss._transitions(zl, N, {}), runs)


def test_macro_off_keeps_the_checkpoints_of_the_form_of_sampled_py(testbed):
    # (review: a and b are the same call, macro=0 being the default; the check that can fail
    # is that every step of a is one transition of the form of sampled.py)
    zl, x0 = testbed
    a = ss.simulate_sampled(zl, x0, 1500, n_tail=49)
    assert None not in _explain(zl, ss._transitions(zl, 49, {}), a)
    b = ss.simulate_sampled(zl, x0, 1500, n_tail=49, macro=0)
    for (ka, sa, la, ia), (kb, sb, lb, ib) in zip(a.checkpoints, b.checkpoints, strict=True):
        assert ka.tolist() == kb.tolist() and ia.tolist() == ib.tolist()
        np.testing.assert_array_equal(sa, sb)
        np.testing.assert_array_equal(la, lb)


def test_macro_certificate_is_verified_and_a_perturbed_one_rejected(macro_cert):
    cert = macro_cert
    assert cert.certified, cert.note
    assert cert.macro == K and set(cert.P) == {"R", "C", "T"}
    assert any(getattr(tr, "ones", 0) == K - 1 for tr in cert.transitions)
    assert "macro form K = 3" in cert.describe()
    # re-verified along 200 runs of another seed
    assert cert.trajectories.n_runs == 200 and cert.trajectories.passed
    assert cert.trajectories.max_ratio <= cert.lambda_factor * (1 + ss.TRAJECTORY_TOL)
    zl = clegg_loop(0.0).transformed(cert.T)
    assert ss.verify_sampled_certificate(zl, cert.transitions, cert.P, cert.U).passed
    zero = [None if U is None else np.zeros_like(U) for U in cert.U]
    assert not ss.verify_sampled_certificate(zl, cert.transitions, cert.P, zero).passed
    bent = dict(cert.P, C=cert.P["C"] * 0.5)
    assert not ss.verify_sampled_certificate(zl, cert.transitions, bent, cert.U).passed
    other = clegg_loop(0.3).transformed(cert.T)
    assert not ss.verify_sampled_certificate(other, cert.transitions, cert.P, cert.U).passed


def test_trajectory_check_of_the_macro_form_uses_the_C_checkpoints():
    # K = 1: every one-sample interval ends at a C checkpoint, which these runs reach
    cert = ss.sampled_certificate(clegg_loop(0.0), seed=0, n_runs=24, macro=1,
                                  macro_first=True, improve=False)
    assert cert.certified, cert.note
    assert cert.margin_note == "the improvement was not asked for (improve=False)"
    zl = clegg_loop(0.0).transformed(cert.T)
    runs = ss.simulate_sampled(zl, ss.initial_states(zl, np.eye(zl.n), 24, 0), 2000,
                               n_tail=cert.N, macro=1)
    assert sum(int(np.sum(ks == "C")) for ks, *_ in runs.checkpoints) > 0
    good = ss.check_trajectories(runs, cert.P, cert.lambda_factor)
    assert good.passed
    small = dict(cert.P, C=cert.P["C"] * 1e-3)    # V_C far below: the step into C grows V
    assert not ss.check_trajectories(runs, small, cert.lambda_factor).passed


def test_macro_form_is_tried_only_where_the_first_form_fails():
    # the Clegg loop is certified by the form of sampled.py: macro=K changes nothing
    loop = clegg_loop(0.0)
    a = ss.sampled_certificate(loop, seed=0, n_runs=24)
    b = ss.sampled_certificate(loop, seed=0, n_runs=24, macro=K)
    assert a.certified and b.certified and b.macro == 0
    assert a.describe(timing=False) == b.describe(timing=False)
    for k in a.P:
        np.testing.assert_array_equal(a.P[k], b.P[k])


def test_a_diverging_loop_is_never_certified_by_the_macro_form():
    for gamma in (0.6, 0.9):
        cert = ss.sampled_certificate(clegg_loop(gamma), seed=0, n_runs=12, macro=K,
                                      macro_first=True, solve_if_diverged=True)
        assert cert.diverged and not cert.certified
        assert cert.simulated_decay_rate < 0
        # and the form itself is not accepted (certified already excludes a diverging loop)
        assert cert.check is None or not (cert.check.passed and cert.trajectories.passed)


def test_macro_arguments_are_checked():
    with pytest.raises(AnalysisError, match="macro or classes"):
        ss.sampled_certificate(clegg_loop(0.0), n_runs=6, macro=K, classes=(1,))
    with pytest.raises(AnalysisError, match="macro = K >= 0"):
        ss.sampled_certificate(clegg_loop(0.0), n_runs=6, macro=-1)
