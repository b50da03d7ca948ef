"""The simulation kernel against an independent event-driven reference (expm + brentq)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
from scipy.optimize import brentq

from cloc_cli.model.closedloop import close_loop
from cloc_cli.model.plant import plant_from_tf
from cloc_cli.model.system import ResetSystem
from cloc_cli.stability.evidence import simulate_evidence


def reference_final_state(cl, x0, T, n_grid=4000):
    """Event-driven simulation: crossings of e = C_e expm(A t) x found by brentq on a fine grid,
    exact flow by expm, reset x <- A_R x. Returns x(T) (original coordinates)."""
    A, ce, a_r = cl.A, cl.C_e, cl.a_r
    t, x = 0.0, np.array(x0, float)
    grid_dt = T / n_grid
    just_reset = False
    while t < T:
        # next crossing within the remaining time; right after a reset e is 0 up to roundoff,
        # so its sign there is meaningless and the search starts one grid step later
        found = None
        s_prev, e_prev = 0.0, (0.0 if just_reset else ce @ x)
        s = 0.0
        while s < T - t:
            s = min(s + grid_dt, T - t)
            e = ce @ scipy.linalg.expm(A * s) @ x
            if e_prev != 0 and e * e_prev < 0:
                found = brentq(lambda u, x=x: ce @ scipy.linalg.expm(A * u) @ x, s_prev, s,
                               xtol=1e-15)
                break
            s_prev, e_prev = s, e
        if found is None:
            return scipy.linalg.expm(A * (T - t)) @ x
        x = a_r * (scipy.linalg.expm(A * found) @ x)
        t += found
        just_reset = True
    return x


@pytest.mark.parametrize("gamma", [0.0, 0.4])
def test_kernel_matches_event_driven_reference(gamma):
    # Clegg integrator 3/s (reset factor gamma) on 1/((s+1)(s+2)): base linear stable
    # (s^3 + 3 s^2 + 2 s + 3, Routh 3*2 > 3), oscillatory, so e keeps crossing zero
    cl = close_loop(plant_from_tf([1.0], [1.0, 3.0, 2.0]),
                    ResetSystem([[0.0]], [1.0], [3.0], 0.0, [gamma], ("ci",)))
    T = 12.0
    ev = simulate_evidence(cl, n_initial=3, n_pulses=0, seed=11, horizon=T)
    _, (scale, _) = scipy.linalg.matrix_balance(cl.A, permute=False, separate=True)
    rng = np.random.default_rng(11)
    dirs = rng.standard_normal((3, cl.n_states))
    z0 = dirs / np.linalg.norm(dirs, axis=1, keepdims=True)
    for r in range(3):
        xT = reference_final_state(cl, scale * z0[r], ev.t[-1])
        ref = np.log(np.linalg.norm(xT / scale))
        # several resets happen, each located to ~1e-15; agreement to 1e-6 in log-norm
        assert ev.lognorm[r, -1] == pytest.approx(ref, abs=1e-6)
    assert ev.n_resets_min >= 3


def test_pulse_runs_of_a_linear_loop_decay_at_the_eigenvalue_rate():
    # linear loop (no reset) excited by pulses on the plant input: after the pulse the state
    # decays with the slowest eigenvalue
    pi = ResetSystem([[0.0]], [1.0], [2.0], 1.0, [1.0], ("pi",))
    cl = close_loop(plant_from_tf([1.0], [1.0, 1.0]), pi)
    ev = simulate_evidence(cl, n_initial=0, n_pulses=2, seed=2)
    # linear loop decay rate: -max Re eig = 1 (s^2 + 2 s + 2), 0.5 %
    assert ev.decay_rates == pytest.approx(1.0, rel=5e-3)
    assert ev.all_decay and not ev.any_diverge


def test_a_loop_without_reset_states_has_no_resets():
    """The evidence runs on the one exact simulator (cloc_cli.simulation.exact): a linear loop
    has no reset events (the old kernel counted sign changes of e as resets of a loop without
    reset states, e.g. one for the paper PID)."""
    pi = ResetSystem([[0.0]], [1.0], [2.0], 1.0, [1.0], ("pi",))
    cl = close_loop(plant_from_tf([1.0], [1.0, 1.0]), pi)
    ev = simulate_evidence(cl, n_initial=2, n_pulses=2, seed=3)
    assert ev.n_resets_min == 0
    assert np.all(np.isnan(ev.reset_interval_range))
