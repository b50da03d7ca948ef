"""Tests of the sampled reset-map certificate (cloc_cli.stability.sampled).

Reference loop of issue #15: a Clegg integrator ``1/s`` on ``P(s) = (s + 1)/(s (s + 0.2))``,
sampled at 100 Hz. Its base linear loop ``s^3 + 0.2 s^2 + s + 1`` has eigenvalues
``0.262 +- 1.145j`` and ``-0.725`` (unstable), so H_beta cannot hold; the sampled loop converges
with full reset and ``gamma = 0.3`` and diverges with ``gamma = 0.6`` (checked below with the
simulation package itself, Tustin and ZOH alike).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from cloc_cli.model.closedloop import close_loop
from cloc_cli.model.plant import plant_from_tf
from cloc_cli.model.system import ResetSystem
from cloc_cli.simulation.discrete import discretise_loop
from cloc_cli.simulation.loop import LoopOptions, StepState, reference_step, simulate
from cloc_cli.stability import sampled as ss
from cloc_cli.stability import sampled_verdict as sv
from cloc_cli.stability.report import VERDICT_HBETA, analyse_stability

PLANT = plant_from_tf([1.0, 1.0], [1.0, 0.2, 0.0])
SAMPLE_TIME = 0.01  # 100 Hz
FREE = LoopOptions(max_error=1e12, max_command=1e15, max_state=1e30)


def clegg(gamma: float, k: float = 1.0) -> ResetSystem:
    return ResetSystem([[0.0]], [1.0], [k], 0.0, [gamma], ("clegg",))


def _pulse_response(gamma: float, method: str) -> np.ndarray:
    """|e| of `cloc simulate`'s loop after a 0.5 s plant-input pulse, r = 0, no quantisation."""
    dl = discretise_loop(PLANT, clegg(gamma), SAMPLE_TIME, 0, method)
    K = 20_000
    u_ff = np.zeros(K)
    u_ff[:50] = 1.0
    res = simulate(dl, np.zeros(K), u_ff, None, FREE)
    return np.abs(res.e), res.diverged


@pytest.mark.parametrize("method", ["tustin", "zoh"])
def test_reference_cases_with_the_simulation_package(method):
    # the premise of the certificate tests: gamma 0 and 0.3 converge, 0.6 diverges, under both
    # discretisations (the discretisation does not change which converge)
    for gamma in (0.0, 0.3):
        e, diverged = _pulse_response(gamma, method)
        assert not diverged and e[-1000:].max() < 1e-4 * e[:1000].max()
    e, diverged = _pulse_response(0.6, method)
    assert diverged or e[-1000:].max() > 1e3 * e[:1000].max()


@pytest.mark.parametrize("delay,method", [(0, "tustin"), (1, "zoh"), (0.2, "tustin")])
def test_vectorised_simulation_is_the_reset_law_of_cloc_simulate(delay, method):
    # same initial state in both: reset samples and the final state agree with the plain-numpy
    # step of the simulation package (the specification of its numba kernel)
    dl = discretise_loop(PLANT, clegg(0.3), SAMPLE_TIME, delay, method)
    loop = ss.SampledLoop.from_discrete(dl, method)
    rng = np.random.default_rng(4)
    x0 = rng.standard_normal(loop.n)
    n_p, n_c = dl.c_p.size, dl.c_c.size
    # the held command u[k-1] is the last state with a whole or fractional delay
    assert dl.history == (1 if delay else 0)
    state = StepState(x0[:n_p].copy(), x0[n_p:n_p + n_c].copy(),
                      history=[float(x0[-1])] if delay else [])
    resets = []
    K = 3000
    for k in range(K):
        (_, _, _, _, reset, _), _ = reference_step(dl, FREE, state, 0.0, 0.0, 0.0,
                                                   ordered=False)
        if reset:
            resets.append(k)
    x_ref = np.concatenate([state.xp, state.xc] + ([[state.history[-1]]] if delay else []))
    runs = ss.simulate_sampled(loop, x0[None, :], K)
    assert len(resets) > 10
    assert runs.intervals.tolist() == np.diff(resets).tolist()
    expected = np.log(np.linalg.norm(x_ref) / np.linalg.norm(x0))
    assert runs.log_norm_final[0] == pytest.approx(expected, abs=1e-9)


def test_sampled_loop_matrices_match_the_discrete_loop():
    dl = discretise_loop(PLANT, clegg(0.3), SAMPLE_TIME, 0, "tustin")
    loop = ss.sampled_loop(PLANT, clegg(0.3), SAMPLE_TIME)
    np.testing.assert_array_equal(loop.Phi, dl.base_linear_matrix())
    # the Tustin reset: continuous-equivalent state 1 / (1 - 0) = 1 for A = 0, so the reset
    # sets x_d to (gamma - 1)(T/2) e (discretise_loop's formula), e = -y
    x = np.array([0.3, -0.7, 2.0])
    e = -dl.c_p @ x[:2]
    assert (loop.J @ x)[2] == pytest.approx(0.3 * 2.0 + (0.3 - 1.0) * SAMPLE_TIME / 2 * e,
                                            rel=1e-14)
    np.testing.assert_array_equal((loop.J @ x)[:2], x[:2])


@pytest.fixture(scope="module")
def certificates():
    # gamma 0: the full search (feasibility solve, then the margin raised). gamma 0.3 is
    # certified in tests/stability/test_regional.py (the same loop with a command limit: the
    # certificate is of the unsaturated loop) and checked there with the helpers below
    return {0.0: ss.sampled_certificate(ss.sampled_loop(PLANT, clegg(0.0), SAMPLE_TIME),
                                        seed=0, n_runs=24)}


def assert_certified_clegg(cert) -> None:
    """What a certificate of the reference loop must show (used here and in test_regional)."""
    assert cert.certified, cert.note
    assert cert.check.passed and cert.trajectories.passed
    assert cert.check.margin >= ss.VERIFY_MARGIN
    assert 0 < cert.lambda_factor < 1
    assert cert.N > cert.simulated_intervals[1]
    # the certified decrease is consistent with the simulations: V shrinks at least by lambda
    # every N + 1 samples, so ||x|| decays at least at -ln(lambda) / (2 (N + 1) T)
    bound = -np.log(cert.lambda_factor) / (2 * (cert.N + 1) * SAMPLE_TIME)
    assert cert.simulated_decay_rate >= bound
    # rho(J Phi^j) > 1 on the observed intervals: no condition without sign rows could hold
    assert cert.spectral_radius[cert.simulated_intervals[1] - 1] > 1


def assert_trajectory_check_rejects_a_smaller_lambda(cert, gamma: float) -> None:
    """The trajectory check passes the certificate's lambda and refuses half the ratio seen."""
    zl = ss.sampled_loop(PLANT, clegg(gamma), SAMPLE_TIME).transformed(cert.T)
    x0 = ss.initial_states(zl, np.eye(zl.n), 6, 1)
    runs = ss.simulate_sampled(zl, x0, 4000, n_tail=cert.N)
    good = ss.check_trajectories(runs, cert.P, cert.lambda_factor)
    assert good.passed and good.n_checkpoints > 20
    assert not ss.check_trajectories(runs, cert.P, 0.5 * good.max_ratio).passed


def test_the_margin_is_raised_after_the_feasible_point(certificates):
    """Issue 21: after a feasible point the margin is improved. Measured on this loop
    (2026-12-18): the feasible point (improve=False, same N = 344) verifies at margin 3.1e-4 with
    lambda 0.99969; the improved certificate at 1.35e-2 with lambda 0.98651. The bounds below
    sit between the two, so the test fails if the improvement step stops improving."""
    improved = certificates[0.0]
    assert improved.check.margin >= 100 * ss.VERIFY_MARGIN
    assert improved.check.margin >= 3e-3
    assert improved.lambda_factor <= 0.995


def test_a_margin_left_at_the_feasible_point_says_why(certificates):
    """Issue 21: the verified margin, or the reason. The improved certificate says nothing more;
    one whose improvement did not fit the time left says so, without the seconds in the
    byte-stable text (the voice-coil CLOC-PI under --time-limit 120 kept 1.45e-9 silently)."""
    cert = certificates[0.0]
    assert cert.margin_note == "" and "feasible point" not in cert.describe()
    thin = dataclasses.replace(cert, margin_note="the improvement solve, estimated at 181 s, "
                                                 "did not fit the 27 s left")
    assert thin.describe().endswith("did not fit the 27 s left)")
    assert thin.describe(timing=False).endswith(
        "; the feasible point: the improvement solve, estimated at 181 s, did not fit the time "
        "left)")


def test_clegg_on_unstable_base_loop_is_certified(certificates):
    assert_certified_clegg(certificates[0.0])


def test_diverging_loop_is_never_certified():
    loop = ss.sampled_loop(PLANT, clegg(0.6), SAMPLE_TIME)
    res = sv.analyse_sampled(loop, seed=0, n_runs=12)
    assert res.certificate.diverged and not res.certificate.certified
    assert res.verdict == sv.VERDICT_SAMPLED_UNSTABLE


@pytest.mark.slow
def test_diverging_loop_lmi_is_infeasible():
    # solved anyway: the LMI itself finds no certificate (t <= 0), and the numpy check fails
    loop = ss.sampled_loop(PLANT, clegg(0.6), SAMPLE_TIME)
    cert = ss.sampled_certificate(loop, seed=0, n_runs=12, solve_if_diverged=True,
                                  max_refinements=1)
    assert not cert.certified and cert.diverged
    assert cert.check is None or not cert.check.passed


def test_verification_rejects_perturbed_certificates(certificates):
    cert = certificates[0.0]
    zl = ss.SampledLoop.from_discrete(discretise_loop(PLANT, clegg(0.0), SAMPLE_TIME),
                                      "tustin").transformed(cert.T)
    ok = ss.verify_sampled_certificate(zl, cert.transitions, cert.P, cert.U)
    assert ok.passed
    # without the sign conditions (U = 0) no quadratic V can shrink: rho(J Phi^j) > 1
    zero = [None if U is None else np.zeros_like(U) for U in cert.U]
    assert not ss.verify_sampled_certificate(zl, cert.transitions, cert.P, zero).passed
    # negative multipliers are clipped, not trusted
    neg = [None if U is None else -U for U in cert.U]
    assert not ss.verify_sampled_certificate(zl, cert.transitions, cert.P, neg).passed
    # a P perturbed by 20 % along its weakest direction
    w, V = np.linalg.eigh(cert.P["R"])
    bent = dict(cert.P, R=cert.P["R"] + 0.2 * w[-1] * np.outer(V[:, 0], V[:, 0]))
    assert not ss.verify_sampled_certificate(zl, cert.transitions, bent, cert.U).passed
    # the right certificate for the wrong loop (gamma 0.6 instead of 0)
    other = dataclasses.replace(zl, J=cert.T @ ss.sampled_loop(PLANT, clegg(0.6), SAMPLE_TIME).J
                                @ np.linalg.inv(cert.T))
    assert not ss.verify_sampled_certificate(other, cert.transitions, cert.P, cert.U).passed


def test_trajectory_check_rejects_a_smaller_lambda(certificates):
    assert_trajectory_check_rejects_a_smaller_lambda(certificates[0.0], 0.0)


def test_stable_base_loop_certified_by_hbeta_and_sampled():
    # plant 1/(s + 1), Clegg 4/s: H_beta holds (tests/stability/test_stability.py) and the
    # sampled loop at 20 Hz is certified too
    plant = plant_from_tf([1.0], [1.0, 1.0])
    rep = analyse_stability(close_loop(plant, clegg(0.0, 4.0)), seed=0, samples=8,
                            sampled=ss.sampled_loop(plant, clegg(0.0, 4.0), 0.05))
    assert rep.verdict == VERDICT_HBETA
    assert rep.sampled.verdict == ss.VERDICT_SAMPLED
    assert rep.sampled.certificate.check.passed


def test_direct_clarabel_assembly_matches_cvxpy():
    pytest.importorskip("cvxpy")
    loop = ss.sampled_loop(plant_from_tf([1.0], [1.0, 1.0]), clegg(0.0, 4.0), 0.05)
    T = ss.lyapunov_scaling(loop.Phi)
    zl = loop.transformed(T)
    trs = ss._transitions(zl, 23, {})
    a = ss._solve_lmi(trs, zl.n)
    b = ss._solve_lmi_cvxpy(trs, zl.n)
    assert a.status == "optimal" and b.status == "optimal"
    assert a.t == pytest.approx(b.t, rel=1e-4)


def test_an_unfinished_solve_names_the_solvers_own_status():
    # the macro helper (2026-12-18) found solves reported "unfinished" that had stopped in
    # Clarabel NumericalError, not at the iteration cap: the status says which
    loop = ss.sampled_loop(plant_from_tf([1.0], [1.0, 1.0]), clegg(0.0, 4.0), 0.05)
    zl = loop.transformed(ss.lyapunov_scaling(loop.Phi))
    trs = ss._transitions(zl, 23, {})
    a = ss._solve_lmi(trs, zl.n, max_iter=2, accept_unfinished=True)
    assert a.status == "unfinished (MaxIterations)" and a.P is not None


def test_sign_row_refinement_keeps_valid_rows():
    loop = ss.sampled_loop(PLANT, clegg(0.3), SAMPLE_TIME)
    trs = ss._transitions(loop, 40, {})
    rows: dict = {}
    rr = next(t for t in trs if t.label == "RR30")
    assert ss._refine(rows, rr)
    new = rows["RR30"]
    assert set(rr.rows) < set(new) and min(new) >= 0 and max(new) == 29
    dense = dict(rows, RR30=tuple(range(30)))
    assert not ss._refine(dense, next(t for t in ss._transitions(loop, 40, dense)
                                      if t.label == "RR30"))


def test_linear_controller_sampled_by_spectral_radius():
    plant = plant_from_tf([1.0], [1.0, 1.0])
    ctrl = ResetSystem([[0.0]], [1.0], [4.0], 0.0, [1.0], ("integrator",))
    res = sv.analyse_sampled(ss.sampled_loop(plant, ctrl, 0.05))
    assert res.certificate is None and res.verdict == sv.VERDICT_SAMPLED_LINEAR
    assert res.base_spectral_radius < 1


@pytest.mark.slow
@pytest.mark.parametrize("index", [1, 2])
def test_paper_cglp_loops_certified_at_10khz(index):
    # docs/stability.md: CgLp-PID (stable base) and CgLp-PI (unstable base, rho(Phi) = 1.021)
    # are certified as sampled at 10 kHz with the Tustin controller of configs/experiments
    from cloc_cli.io.specs import load_controller

    from ..conftest import PAPER_SPECS

    ctrl = load_controller(PAPER_SPECS[index])
    loop = ss.sampled_loop(ctrl.plant, ctrl.compile(ctrl.plant), 1e-4)
    cert = ss.sampled_certificate(loop, seed=0)
    assert cert.certified, cert.note
    # issue 21: the verified margin is at least 100 times the verification threshold
    assert cert.margin >= 100 * ss.VERIFY_MARGIN
    if index == 2:
        assert np.max(np.abs(np.linalg.eigvals(loop.Phi))) > 1
        assert cert.spectral_radius.max() > 1


def _paper_loop(index):
    from cloc_cli.io.specs import load_controller

    from ..conftest import PAPER_SPECS

    ctrl = load_controller(PAPER_SPECS[index])
    return ss.sampled_loop(ctrl.plant, ctrl.compile(ctrl.plant), 1e-4)


def test_scaling_balances_the_reset_map_too():
    # issue 21 cause 1: balancing Phi alone left ||J|| = 42, cond(J) = 1.8e4 on CLOC-PI 1 at
    # 10 kHz (the old lyapunov_scaling(Phi)); balancing |Phi| + |J| gives 7.1 and 350
    loop = _paper_loop(3)
    old = loop.transformed(ss.lyapunov_scaling(loop.Phi))
    new = loop.transformed(ss.lyapunov_scaling(loop.Phi, loop.J))
    assert np.linalg.norm(old.J, 2) > 30 and np.linalg.cond(old.J) > 1e4
    assert np.linalg.norm(new.J, 2) < 10 and np.linalg.cond(new.J) < 1e3


def test_default_sign_rows_are_spread_over_long_intervals_and_tails():
    # issue 21 cause 2: intervals longer than about 16 samples and the tails get 16 spread rows
    loop = ss.sampled_loop(PLANT, clegg(0.3), SAMPLE_TIME)
    trs = {t.label: t for t in ss._transitions(loop, 40, {})}
    assert len(trs["RR30"].rows) == 16 and trs["RR30"].rows[-1] == 29
    assert len(trs["RT"].rows) == 16 and len(trs["TT"].rows) == 16
    assert trs["RR5"].rows == (0, 1, 2, 3, 4)


def test_time_limit_skips_the_solve_with_a_sentence():
    # issue 19 item 7 / issue 21: size and estimate before solving; a solve that does not fit
    # the time limit is not attempted, and the result says so
    loop = ss.sampled_loop(PLANT, clegg(0.3), SAMPLE_TIME)
    said = []
    cert = ss.sampled_certificate(loop, seed=0, n_runs=12, time_limit_s=1e-6,
                                  progress=said.append)
    assert not cert.certified and cert.n_solves == 0 and cert.solve_seconds == 0
    assert cert.note.startswith("not attempted: solve 1 estimated at")
    assert "variables" in cert.note and cert.size["variables"] > 1000
    assert cert.estimate_seconds > 0 and not said
    res = sv.analyse_sampled(loop, seed=0, n_runs=12, time_limit_s=1e-6)
    assert res.verdict != ss.VERDICT_SAMPLED


@pytest.mark.slow
@pytest.mark.parametrize("index", [3, 4])
def test_cloc_pi_certified_and_reverified_along_200_runs(index):
    # issue 21: CLOC-PI 1 and 2 are certified on the exact model at 10 kHz (Tustin, no
    # delay), with a margin >= 100x the verification threshold, and V shrinks by lambda at
    # every checkpoint of 200 further runs (another seed)
    loop = _paper_loop(index)
    said = []
    cert = ss.sampled_certificate(loop, seed=0, n_check_runs=200, progress=said.append)
    assert cert.certified, cert.note
    assert cert.margin >= 100 * ss.VERIFY_MARGIN
    assert cert.trajectories.n_runs == 200 and cert.trajectories.n_checkpoints > 20_000
    assert cert.trajectories.max_ratio <= cert.lambda_factor * (1 + ss.TRAJECTORY_TOL)
    assert any("estimate" in m and "variables" in m for m in said)
    # and the certificate is that of this loop: perturbing the reset map breaks it
    zl = loop.transformed(cert.T)
    assert ss.verify_sampled_certificate(zl, cert.transitions, cert.P, cert.U).passed
    bent = dataclasses.replace(zl, J=zl.J * 1.05)
    assert not ss.verify_sampled_certificate(bent, cert.transitions, cert.P, cert.U).passed
