"""Closed-loop steady state of reset loops (issue #12): HOSISF, exact periodic orbit, and the
independent exact simulation they are checked against.

Reference values: analytic ones (the base linear loop's sensitivity when ``A_R = I``), the
independent simulator of :mod:`cloc_cli.simulation.exact` (a different algorithm: a
fixed-step march with dyadic bisection, no Newton, no eigendecomposition), and the figures
issue #12 quotes for the Clegg loop and the CgLp-PID on the Spyder model.
"""

from __future__ import annotations

import control
import numpy as np
import pytest

from cloc_cli.errors import ParameterError
from cloc_cli.io.specs import load_controller, load_plant
from cloc_cli.model.closedloop import close_loop
from cloc_cli.model.plant import Plant, plant_from_linear
from cloc_cli.model.system import ResetSystem
from cloc_cli.steady.hosisf import hosisf
from cloc_cli.steady.orbit import FourierInput, periodic_orbit
from cloc_cli.steady.prediction import predict_steady_state
from cloc_cli.steady.simulated import simulate_steady_state
from cloc_cli.steady.validation import validate_steady_state

from ..conftest import CONFIGS, PLANT

TWO_PI = 2 * np.pi


@pytest.fixture(scope="module")
def clegg_loop():
    """Issue #12's Clegg loop: Clegg integrator of gain 2 pi 50, plant 1/(1 + s/(2 pi 20))."""
    s = control.tf("s")
    plant = plant_from_linear(1 / (1 + s / (TWO_PI * 20)))
    clegg = ResetSystem([[0.0]], [1.0], [TWO_PI * 50], 0.0, [0.0])
    return clegg, plant, close_loop(plant, clegg)


@pytest.fixture(scope="module")
def spyder():
    return load_plant(PLANT)


@pytest.fixture(scope="module")
def cglp_pid(spyder):
    c = load_controller(CONFIGS / "controllers" / "cglp_pid.yaml", plant=spyder)
    return c.compile(spyder)


def _linear_sensitivity(system, plant, omega):
    return 1 / (1 + plant.frequency_response(omega) * system.frequency_response(omega))


def test_identity_reset_gives_the_linear_sensitivity_on_both_paths(cglp_pid, spyder):
    linear = cglp_pid.with_a_r(np.ones(cglp_pid.n_states))
    omega = TWO_PI * np.array([1.0, 20.0, 150.0, 1000.0])
    S = _linear_sensitivity(linear, spyder, omega)
    hs = hosisf(linear, spyder, omega)
    np.testing.assert_allclose(hs.harmonic(1), S, rtol=1e-12)
    assert np.all(hs.harmonic(3) == 0) and np.all(hs.harmonic(5) == 0)
    np.testing.assert_allclose(hs.peak_error, np.abs(S), rtol=1e-9)  # a pure sinusoid
    pred = predict_steady_state(linear, spyder, omega, (1, 3), method="exact")
    assert list(pred.method) == ["exact"] * 4
    np.testing.assert_allclose(pred.harmonic(1), S, rtol=1e-9)
    assert np.all(np.abs(pred.harmonic(3)) < 1e-12)
    np.testing.assert_allclose(pred.peak_error, np.abs(S), rtol=1e-9)
    np.testing.assert_allclose(pred.rms_error, np.abs(S) / np.sqrt(2), rtol=1e-9)
    assert np.all(pred.resets_per_period == 0)


def test_identity_reset_disturbance_gives_the_process_sensitivity(cglp_pid, spyder):
    linear = cglp_pid.with_a_r(np.ones(cglp_pid.n_states))
    omega = TWO_PI * np.array([5.0, 150.0])
    PS = -spyder.frequency_response(omega) * _linear_sensitivity(linear, spyder, omega)
    hs = hosisf(linear, spyder, omega, input="disturbance")
    np.testing.assert_allclose(hs.harmonic(1), PS, rtol=1e-12)
    pred = predict_steady_state(linear, spyder, omega, (1,), "exact", "disturbance")
    np.testing.assert_allclose(pred.harmonic(1), PS, rtol=1e-9)


@pytest.mark.parametrize("f_hz", [1.0, 5.0, 20.0, 100.0])
def test_clegg_loop_exact_orbit_matches_the_simulation(clegg_loop, f_hz):
    clegg, plant, loop = clegg_loop
    w = TWO_PI * f_hz
    orbit = periodic_orbit(loop, w)
    sim = simulate_steady_state(loop, w)
    assert orbit.converged and orbit.max_multiplier < 1
    assert orbit.period_multiple == sim.period_multiple == 1
    assert orbit.resets_per_period == sim.resets_per_period
    # targets of issue #12: 1e-6 relative on |e1| and the peak error
    assert abs(abs(orbit.harmonic(1)) / abs(sim.harmonic(1)) - 1) < 1e-8
    assert abs(orbit.peak_error / sim.peak_error - 1) < 1e-8
    assert abs(orbit.rms_error / sim.rms_error - 1) < 1e-8


def test_clegg_loop_resets_and_the_issue_figures(clegg_loop):
    clegg, plant, loop = clegg_loop
    resets = [periodic_orbit(loop, TWO_PI * f).resets_per_period for f in (1.0, 100.0)]
    # every zero of e resets the loop: many per period at 1 Hz (e returns to zero right after
    # each reset of the first-order plant), two at 100 Hz
    assert resets[0] > 20 and resets[1] == 2
    # issue #12: "on a Clegg loop at 1 Hz ... the true peak error is 0.42"
    peak = periodic_orbit(loop, TWO_PI).peak_error
    assert abs(peak - 0.42) < 0.005
    # where the loop resets twice per period the HOSISF is close (issue target 5 %)
    hs = hosisf(clegg, plant, [TWO_PI * 100])
    exact = periodic_orbit(loop, TWO_PI * 100)
    assert abs(abs(hs.harmonic(1)[0]) / abs(exact.harmonic(1)) - 1) < 0.05
    assert hs.crossings_per_period[0] == 2


def test_homogeneity_per_unit_numbers_do_not_depend_on_the_amplitude(cglp_pid, spyder):
    loop = close_loop(spyder, cglp_pid)
    w = TWO_PI * 20  # ten resets per period
    big, small = periodic_orbit(loop, w), periodic_orbit(loop, w, amplitude=1e-6)
    assert big.resets_per_period == small.resets_per_period == 10
    np.testing.assert_allclose(small.error_harmonics, big.error_harmonics, rtol=1e-9)
    np.testing.assert_allclose([small.peak_error, small.rms_error, small.peak_command],
                               [big.peak_error, big.rms_error, big.peak_command], rtol=1e-9)
    np.testing.assert_allclose(small.reset_times, big.reset_times, rtol=0, atol=1e-12 / 20)
    s_big = simulate_steady_state(loop, w, (1,))
    s_small = simulate_steady_state(loop, w, (1,), amplitude=1e-6)
    assert abs(s_small.peak_error / s_big.peak_error - 1) < 1e-9


def test_cglp_pid_period_three_and_the_hosisf_error_at_crossover(cglp_pid, spyder):
    """Issue #12 on the CgLp-PID: period-3 response at 50 Hz; HOSISF 3.3 % off in |S1| at
    150 Hz."""
    loop = close_loop(spyder, cglp_pid)
    orbit = periodic_orbit(loop, TWO_PI * 50)
    sim = simulate_steady_state(loop, TWO_PI * 50, (1,))
    assert orbit.converged and orbit.period_multiple == sim.period_multiple == 3
    assert orbit.reset_times.size == round(sim.resets_per_period * 3) == 22
    assert abs(abs(orbit.harmonic(1)) / abs(sim.harmonic(1)) - 1) < 1e-8
    assert abs(orbit.peak_error / sim.peak_error - 1) < 1e-8
    hs = hosisf(cglp_pid, spyder, [TWO_PI * 150])
    exact = periodic_orbit(loop, TWO_PI * 150)
    assert exact.resets_per_period == 2
    assert abs(abs(hs.harmonic(1)[0]) / abs(exact.harmonic(1)) - 1 - 0.033) < 0.002


def test_multipliers_of_a_linear_loop_are_those_of_its_flow(cglp_pid, spyder):
    linear = cglp_pid.with_a_r(np.ones(cglp_pid.n_states))
    loop = close_loop(spyder, linear)
    w = TWO_PI * 100
    import scipy.linalg

    mu = np.linalg.eigvals(scipy.linalg.expm(loop.A * TWO_PI / w))
    orbit = periodic_orbit(loop, w)
    # eigendecomposition (the orbit's flow) against Pade (scipy): a complex pair agrees to 1e-9
    np.testing.assert_allclose(np.sort(np.abs(orbit.multipliers)), np.sort(np.abs(mu)),
                               rtol=1e-8, atol=1e-12)


def test_fourier_input_of_one_harmonic_is_the_sinusoid(clegg_loop):
    _, _, loop = clegg_loop
    w = TWO_PI * 20
    sine = periodic_orbit(loop, w, (1, 3))
    series = periodic_orbit(loop, w, (1, 3), series=FourierInput([1], [1.0], [0.0]))
    np.testing.assert_allclose(series.error_harmonics, sine.error_harmonics, rtol=1e-9)
    assert series.resets_per_period == sine.resets_per_period
    # a phase shift of the input shifts the reset instants
    shifted = periodic_orbit(loop, w, (1,), series=FourierInput([1], [1.0], [np.pi / 3]))
    np.testing.assert_allclose(np.sort(np.mod(shifted.reset_times + np.pi / 3 / w,
                                              TWO_PI / w)),
                               np.sort(sine.reset_times), rtol=1e-9)


def test_hosisf_of_an_frf_plant_matches_the_model(cglp_pid, spyder):
    f = np.logspace(-1, 5, 4000)
    frf = Plant("frf", frf_omega=TWO_PI * f, frf_values=spyder.frequency_response(TWO_PI * f))
    omega = TWO_PI * np.array([10.0, 150.0])
    a, b = hosisf(cglp_pid, spyder, omega), hosisf(cglp_pid, frf, omega)
    # log-frequency interpolation of a smooth FRF on 4000 points: 1e-4 relative
    np.testing.assert_allclose(b.error[:, :3], a.error[:, :3], rtol=1e-4)
    assert np.all(b.harmonics_complete)
    pred = predict_steady_state(cglp_pid, frf, omega, method="auto")
    assert list(pred.method) == ["hosisf", "hosisf"]
    with pytest.raises(ParameterError):
        predict_steady_state(cglp_pid, frf, omega, method="exact")


def test_validation_rows_meet_the_targets(clegg_loop):
    clegg, plant, _ = clegg_loop
    omega = TWO_PI * np.array([5.0, 100.0])
    v = validate_steady_state("clegg", clegg, plant, omega, sample_rates=())
    exact = [r for r in v.rows if r["method"] == "exact" and r["target"] is not None]
    # every number of the exact path's row, at both frequencies (issue 19 item 1)
    assert {r["quantity"] for r in exact} == {"e1_mag", "peak_error", "rms_error",
                                              "e1_phase_deg", "peak_command",
                                              "resets_per_period"}
    assert len(exact) == 12 and all(r["within_target"] for r in exact), \
        [(r["quantity"], r["rel_error"]) for r in exact if not r["within_target"]]
    hs = [r for r in v.rows if r["method"] == "hosisf" and r["freq_hz"] == 100.0]
    assert all(r["within_target"] for r in hs if r["target"] is not None)
    # five resets per half period at 5 Hz: HOSISF rows there carry no target
    assert all(r["target"] is None for r in v.rows
               if r["method"] == "hosisf" and r["freq_hz"] == 5.0)


def test_bad_arguments_are_parameter_errors(clegg_loop):
    clegg, plant, loop = clegg_loop
    with pytest.raises(ParameterError, match="input"):
        hosisf(clegg, plant, [1.0], input="sideways")
    with pytest.raises(ParameterError, match="amplitude"):
        periodic_orbit(loop, 1.0, amplitude=-1.0)
    with pytest.raises(ParameterError, match="method"):
        predict_steady_state(clegg, plant, [1.0], method="fast")


def test_periodic_reference_of_a_linear_loop_is_exact_superposition(spyder):
    """The generator of a Fourier input in the exact flow: for the PID (no reset) the orbit
    equals the base linear loop's superposition, and the sampled loop at 1 MHz agrees to the
    truncation of the series."""
    from cloc_cli.io.specs import load_experiment
    from cloc_cli.steady.references import (
        predict_reference,
        scan_reference_cycle,
        simulate_periodic_reference,
    )

    pid = load_controller(CONFIGS / "controllers" / "pid.yaml", plant=spyder).compile(spyder)
    exp = load_experiment(CONFIGS / "experiments" / "spyder.yaml")
    ref = scan_reference_cycle("3", exp.references["3"], cycles=3)
    pred = predict_reference("PID", pid, spyder, ref, max_orders=60)
    assert pred.exact.resets_per_period == 0
    assert abs(pred.exact.rms_error / pred.linear_rms - 1) < 1e-9
    assert abs(pred.exact.peak_error / pred.linear_peak - 1) < 1e-6  # peak on a 2^k grid
    run = simulate_periodic_reference(pid, spyder, ref, 1e5)
    assert run.difference < 1e-6  # settled
    assert abs(pred.exact.rms_error / run.rms_error - 1) < 0.01


def test_a_diverging_loop_has_no_steady_state_and_no_validation_rows(spyder):
    """A generalised Clegg (gamma 0.2) with a 1500 Hz low-pass, K_p for 150 Hz: its base linear
    loop is unstable and the reset does not stabilise it (the exact simulation diverges)."""
    from cloc_cli.model.controller import Controller

    ctrl = Controller("div", [ResetSystem([[0.0]], [1.0], [1.0], 0.0, [0.2]),
                              control.tf([1.0], [1 / (TWO_PI * 1500), 1.0])], kp=1.5e7)
    system = ctrl.compile(spyder)
    omega = TWO_PI * np.array([150.0])
    pred = predict_steady_state(system, spyder, omega, (1,), "auto")
    assert pred.exact_status[0] in ("unstable", "no-convergence")
    assert pred.method[0] == "hosisf"
    v = validate_steady_state("div", system, spyder, omega, pred, sample_rates=())
    assert v.simulations == [None] and v.rows == []
