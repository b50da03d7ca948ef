"""The one exact reset-loop simulator (:mod:`cloc_cli.simulation.exact`): against closed-form
reset instants with several resets per grid step, and against the plain-Python marcher it
replaced (``_plain_exact``, kept here as the test oracle) on the paper's loops."""

from __future__ import annotations

import numpy as np
import pytest

from cloc_cli.io.specs import load_controller, load_plant
from cloc_cli.model.closedloop import close_loop
from cloc_cli.simulation.exact import OK, ExactFlow, decay_runs
from cloc_cli.steady.simulated import simulate_steady_state

from ..conftest import CONFIGS
from . import _plain_exact

RESTITUTION = 0.8


def _ball():
    """A bouncing ball: ``p' = v, v' = -g`` (``g`` a held state), ``e = p``, reset
    ``v <- -0.8 v`` at ``p = 0``. Dropped from ``p = 1`` at rest: impacts at ``t_1 = sqrt 2``,
    then intervals ``2 v_k`` with ``v_k = sqrt(2) 0.8^k`` (Zeno at ``sqrt 2 (1 + 8)``)."""
    M = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, -1.0], [0.0, 0.0, 0.0]])
    c_e = np.array([1.0, 0.0, 0.0])
    a_r = np.array([1.0, -RESTITUTION, 1.0])
    return M, c_e, a_r


def _impacts(count: int) -> np.ndarray:
    v = np.sqrt(2.0) * RESTITUTION ** np.arange(1, count)
    return np.sqrt(2.0) + np.concatenate([[0.0], np.cumsum(2 * v)])


def test_several_resets_per_step_at_their_closed_form_instants():
    M, c_e, a_r = _ball()
    h = 0.5  # impact intervals fall from 2.26 to below h / 10: up to a dozen resets per step
    flow = ExactFlow(M, c_e, a_r, h, merge_time=1e-12)
    z = np.array([1.0, 0.0, 1.0])
    steps = 25  # t = 12.5 < Zeno time 12.73
    sign, offsets, states, status, done = flow.march(z, 1.0, steps, 10_000, store_states=True)
    assert status == OK and done == steps
    times = offsets * h
    want = _impacts(60)
    want = want[want < steps * h]
    assert times.size == want.size
    np.testing.assert_allclose(times, want, rtol=1e-9, atol=1e-12)
    per_step = np.bincount(np.floor(times / h).astype(int))
    assert per_step.max() >= 5  # the case the one-reset-per-step kernel of evidence.py missed
    # post-reset velocities: sqrt(2) 0.8^k, upward
    np.testing.assert_allclose(states[:, 1], np.sqrt(2.0) * RESTITUTION ** np.arange(
        1, times.size + 1), rtol=1e-8)


def test_a_given_ladder_replaces_the_default_and_a_short_one_locates_resets_coarser():
    """``ExactFlow(ladder=...)``: scipy's own ladder passed in gives the default march bit for
    bit (existing callers unchanged); a ladder of 31 levels (the forward run's first guess)
    finds the same impacts to 2^-30 of a step; one that does not reach the merge offset, or of
    the wrong size, is refused."""
    import scipy.linalg

    M, c_e, a_r = _ball()
    h = 0.5
    default = ExactFlow(M, c_e, a_r, h, merge_time=1e-12)
    given = ExactFlow(M, c_e, a_r, h, merge_time=1e-12, ladder=np.array(
        [scipy.linalg.expm(M * (h * 2.0**-q)) for q in range(53)]))
    short = ExactFlow(M, c_e, a_r, h, merge_time=1e-6, ladder=default.ladder[:31])
    runs = [flow.march(np.array([1.0, 0.0, 1.0]), 1.0, 25, 10_000, store_states=True)
            for flow in (default, given, short)]
    assert np.array_equal(runs[0][1], runs[1][1]) and np.array_equal(runs[0][2], runs[1][2])
    assert runs[2][1].size == runs[0][1].size
    assert np.max(np.abs(runs[2][1] - runs[0][1])) < 1e-8  # steps: 2^-30 plus the drift
    with pytest.raises(ValueError, match="ladder"):
        ExactFlow(M, c_e, a_r, h, merge_time=1e-12, ladder=default.ladder[:31])  # q_first 38
    with pytest.raises(ValueError, match="ladder"):
        ExactFlow(M, c_e, a_r, h, merge_time=1e-6, ladder=default.ladder[:, :2, :2])


def test_decay_runs_count_every_reset_and_the_shortest_interval():
    """The evidence path (renormalised runs): the same count and intervals as the closed
    form, recorded every 4 steps (the old evidence kernel found one reset per step at most)."""
    M, c_e, a_r = _ball()
    h, steps = 0.5, 24
    runs = decay_runs(M, c_e, a_r, np.array([[1.0, 0.0, 1.0]]), h, steps, 4, 2,
                      merge_time=1e-12)
    want = _impacts(60)
    want = want[want < steps * h]
    assert runs.status[0] == OK
    assert runs.n_resets[0] == want.size
    assert runs.gap_min[0] == pytest.approx(np.min(np.diff(want)), rel=1e-8)
    assert runs.gap_max[0] == pytest.approx(np.max(np.diff(want)), rel=1e-8)


@pytest.fixture(scope="module")
def spyder():
    return load_plant(CONFIGS / "plant" / "spyder.yaml")


@pytest.mark.parametrize("spec,f_hz", [("cglp_pi", 5.0), ("cloc_pi_2", 200.0),
                                       ("cglp_pid", 5.0)])
def test_kernel_equals_the_plain_marcher_it_replaced(spyder, spec, f_hz):
    """Same algorithm, compiled: reset count, period, harmonics, RMS and peaks to 1e-9
    (CgLp-PI at 5 Hz chatters at 138 resets per period; the CgLp-PID at 5 Hz has dips of |e|
    through zero between grid points)."""
    c = load_controller(CONFIGS / "controllers" / f"{spec}.yaml", plant=spyder)
    loop = close_loop(spyder, c.compile(spyder))
    w = 2 * np.pi * f_hz
    new = simulate_steady_state(loop, w, (1, 3))
    old = _plain_exact.simulate_steady_state(loop, w, (1, 3))
    assert new.period_multiple == old.period_multiple
    assert new.resets_per_period == old.resets_per_period
    np.testing.assert_allclose(new.reset_times, old.reset_times, rtol=0, atol=1e-12)
    np.testing.assert_allclose(new.error_harmonics, old.error_harmonics, rtol=1e-9)
    for q in ("rms_error", "peak_error", "peak_command"):
        assert getattr(new, q) == pytest.approx(getattr(old, q), rel=1e-9)
