"""The sampled-data loop: linear equivalence, kernel vs reference, analytic errors, divergence."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest

from cloc_cli.errors import ParameterError, SpecError
from cloc_cli.io.specs import load_controller, load_experiment
from cloc_cli.simulation.discrete import discretise_loop
from cloc_cli.simulation.experiment import build_reference, sensor_noise
from cloc_cli.simulation.feedforward import inverse_feedforward
from cloc_cli.simulation.loop import LoopOptions, simulate, simulate_reference
from cloc_cli.simulation.runs import feedforward_signal, run_controller

from ..conftest import CONFIGS

T = 1e-4  # 10 kHz (paper, Section IV)
EXPERIMENT = CONFIGS / "experiments" / "spyder_exact.yaml"  # truth = model, no limits


@pytest.fixture(scope="module")
def paper():
    names = ("pid", "cglp_pid", "cglp_pi", "cloc_pi_1", "cloc_pi_2")
    return {n: load_controller(CONFIGS / "controllers" / f"{n}.yaml") for n in names}


def _python_control_response(plant, system, delay, t, r, u_ff, method="zoh"):
    """y of the same base linear loop by python-control (plant ZOH, controller ``method`` c2d,
    feedback, forced_response)."""
    Pd = control.c2d(plant.linear(), T, "zoh")
    Cd = control.c2d(system.base_linear(), T, method)
    if delay:
        Pd = Pd * control.tf([1], [1, 0], T)
    y_r = control.forced_response(control.feedback(Pd * Cd, 1), t, r).outputs
    y_ff = control.forced_response(control.feedback(Pd, Cd), t, u_ff).outputs
    return np.ravel(y_r) + np.ravel(y_ff)


@pytest.mark.parametrize("method", ["tustin", "zoh"])
@pytest.mark.parametrize("name", ["pid", "cglp_pi", "cloc_pi_2"])
@pytest.mark.parametrize("delay", [0, 1])
def test_linear_loop_equals_python_control(paper, name, delay, method):
    """With A_R = I (no quantisation, no noise) the kernel is python-control's discrete loop,
    for both controller discretisations."""
    ctrl = paper[name]
    system = ctrl.compile().with_a_r(np.ones(ctrl.compile().n_states))
    if name == "cloc_pi_2":  # base linear loop unstable: a short run keeps numbers moderate
        n = 300
    else:
        n = 3000
    t = np.arange(n) * T
    rng = np.random.default_rng(1)
    r = 1e-6 * np.sin(2 * np.pi * 40 * t) + 2e-6 * (t > 0.01)
    u_ff = 1e-3 * rng.standard_normal(n)
    loop = discretise_loop(ctrl.plant, system, T, delay, method)
    res = simulate(loop, r, u_ff, options=LoopOptions(quantum=0.0, max_state=1e300,
                                                      max_error=1e300, max_command=1e300))
    assert not res.diverged
    expected = _python_control_response(ctrl.plant, system, delay, t, r, u_ff, method)
    scale = np.max(np.abs(expected))
    assert np.max(np.abs(res.y - expected)) <= 1e-9 * scale
    np.testing.assert_allclose(res.e, r - res.y, rtol=0, atol=1e-18)


@pytest.mark.parametrize("name,delay,sat", [("cglp_pi", 0, None), ("cloc_pi_1", 1, None),
                                            ("cglp_pid", 1, (-0.02, 0.02))])
def test_kernel_equals_reference_step(paper, name, delay, sat):
    """The numba kernel and the plain numpy step agree sample by sample (quantisation, noise,
    resets, saturation and delay all on)."""
    ctrl = paper[name]
    n = 1500
    t = np.arange(n) * T
    r = 3e-6 * (t >= 0.002) + 1e-6 * np.sin(2 * np.pi * 25 * t)
    noise = np.random.default_rng(7).uniform(-2e-7, 2e-7, n)
    u_ff = np.zeros(n)
    loop = discretise_loop(ctrl.plant, ctrl.compile(), T, delay)
    opts = LoopOptions(quantum=1e-7, saturation=sat)
    fast = simulate(loop, r, u_ff, noise, opts)
    slow = simulate_reference(loop, r, u_ff, noise, opts)
    assert fast.diverged_index == slow.diverged_index
    assert fast.t.size == slow.t.size
    assert fast.reset.sum() > 5  # the reset path is exercised
    np.testing.assert_array_equal(fast.reset, slow.reset)
    for key in ("y", "y_measured", "e", "u"):  # same operations in the same order: bit for bit
        np.testing.assert_array_equal(getattr(fast, key), getattr(slow, key), err_msg=key)
    if sat is not None:
        assert np.max(np.abs(fast.u)) == pytest.approx(0.02)


def test_type1_loop_ramp_error(paper):
    """PID loop (one integrator: type 1) on a ramp r = v t: e_ss = v / K_v with
    K_v = lim s C(s) G(s) = K_p w_i G(0) (final-value theorem; the ZOH equivalent keeps K_v)."""
    ctrl = paper["pid"]
    v = 1e-3  # m/s
    n = 20000
    t = np.arange(n) * T
    loop = discretise_loop(ctrl.plant, ctrl.compile(), T, delay=1)
    res = simulate(loop, v * t, options=LoopOptions(quantum=0.0))
    w_i = 2 * math.pi * 15.0  # Table I caption
    g0 = 1.429e8 / 1.361e6 * 1e-6  # eq. (13), um -> m
    e_ss = v / (ctrl.gain() * w_i * g0)
    assert res.e[-1] == pytest.approx(e_ss, rel=1e-6)
    assert res.e[-1] > 0


def test_filtered_inverse_is_strictly_proper_and_inverts_the_plant(paper):
    plant = paper["pid"].plant
    F = inverse_feedforward(plant, [1500.0] * 3)
    num, den = F.num[0][0], F.den[0][0]
    assert len(np.trim_zeros(num, "f")) < len(den)  # strictly proper
    w = 2 * np.pi * np.array([1.0, 10.0, 50.0])
    G = plant.frequency_response(w)
    FG = np.array([complex(F(1j * x)) for x in w]) * G
    expected = 1 / (1 + 1j * w / (2 * np.pi * 1500)) ** 3  # the added poles only
    np.testing.assert_allclose(FG, expected, rtol=1e-9)
    with pytest.raises(SpecError, match="at least 3 feedforward poles"):
        inverse_feedforward(plant, [1500.0, 1500.0])


def test_the_discretised_feedforward_filter_is_computed_once_per_plant_poles_and_rate(paper):
    # Table II's three filtered references and every campaign worker converted the same
    # filter through python-control and cont2discrete (13 ms each): it is computed once per
    # (plant, poles, sample time), read-only, and the filtered command equals the direct one
    import scipy.signal

    from cloc_cli.simulation import feedforward as ffmod

    plant = paper["pid"].plant
    r = np.sin(np.linspace(0.0, 20.0, 500)) * 1e-6
    ffmod._FILTERS.clear()
    first = ffmod.filtered_feedforward(plant, [1500.0] * 3, r, 1e-4)
    F = inverse_feedforward(plant, [1500.0] * 3)
    num_d, den_d, _ = scipy.signal.cont2discrete(
        (np.atleast_1d(np.squeeze(F.num[0][0])), np.atleast_1d(np.squeeze(F.den[0][0]))),
        1e-4, "foh")
    assert np.array_equal(first, scipy.signal.lfilter(np.ravel(num_d), np.ravel(den_d), r))
    assert len(ffmod._FILTERS) == 1
    cached = ffmod._discrete_filter(plant, (1500.0,) * 3, 1e-4)
    assert cached is next(iter(ffmod._FILTERS.values())) and not cached[0].flags.writeable
    assert np.array_equal(ffmod.filtered_feedforward(plant, [1500.0] * 3, r, 1e-4), first)
    ffmod.filtered_feedforward(plant, [1500.0] * 3, r, 2e-4)  # another rate: its own filter
    assert len(ffmod._FILTERS) == 2


def test_feedforward_makes_tracking_error_small(paper):
    """Feedforward from the model inverse removes most of the feedback error on ref 3."""
    exp = load_experiment(EXPERIMENT)
    ref = build_reference(exp, "3")
    ctrl = paper["pid"]
    with_ff = run_controller("pid", ctrl.compile(), ctrl.plant, exp, ref,
                             u_ff=feedforward_signal(ctrl.plant, exp, ref))
    without = run_controller("pid", ctrl.compile(), ctrl.plant, exp, ref,
                             u_ff=np.zeros(ref.t.size))
    assert with_ff.metrics.rms_error_nm < 0.2 * without.metrics.rms_error_nm


def test_noise_is_seeded_uniform_with_the_spec_amplitude():
    exp = load_experiment(EXPERIMENT)
    a = sensor_noise(exp, 20000, 0)
    assert np.array_equal(a, sensor_noise(exp, 20000, 0))
    assert not np.array_equal(a, sensor_noise(exp, 20000, 1))
    assert np.max(np.abs(a)) <= 2e-6
    assert np.std(a) == pytest.approx(2e-6 / math.sqrt(3), rel=0.02)  # uniform [-a, a]


def test_unstable_loop_is_detected_with_its_time(paper):
    """PID with 30x the gain: the linear loop is unstable (|eig| > 1); the run stops at the
    bound with the divergence time, before any NaN or inf."""
    ctrl = paper["pid"]
    system = ctrl.compile().scaled(30.0)
    loop = discretise_loop(ctrl.plant, system, T)
    assert loop.base_linear_spectral_radius() > 1
    n = 5000
    r = 1e-6 * np.ones(n)
    res = simulate(loop, r, options=LoopOptions(quantum=1e-7))
    assert res.diverged
    assert 0 < res.diverged_at < n * T
    assert np.all(np.isfinite(res.y)) and np.all(np.isfinite(res.u))
    assert abs(res.e[-1]) > 1e-3 or abs(res.u[-1]) > 1e6  # a bound was crossed
    slow = simulate_reference(loop, r, options=LoopOptions(quantum=1e-7))
    assert slow.diverged_index == res.diverged_index


def test_stable_discrete_loop_has_spectral_radius_below_one(paper):
    loop = discretise_loop(paper["pid"].plant, paper["pid"].compile(), T)
    assert loop.base_linear_spectral_radius() < 1


def test_experiment_spec_errors(tmp_path):
    bad = tmp_path / "exp.yaml"
    bad.write_text(f"references: {CONFIGS / 'references.yaml'}\nsample_rate_hz: -5\n")
    with pytest.raises(SpecError, match="sample_rate_hz"):
        load_experiment(bad)
    bad.write_text(f"references: {CONFIGS / 'references.yaml'}\nrunz: {{}}\n")
    with pytest.raises(SpecError, match="unknown key 'runz'"):
        load_experiment(bad)
    bad.write_text(f"references: {CONFIGS / 'references.yaml'}\n")
    with pytest.raises(SpecError, match="duration_s"):
        load_experiment(bad)
    exp = load_experiment(EXPERIMENT)
    with pytest.raises(ParameterError, match="expected a reference one of"):
        build_reference(exp, "4")


@pytest.mark.parametrize("name", ["cloc_pi_1", "cloc_pi_2"])
def test_cloc_loops_need_the_same_sample_command(paper, name):
    """docs/simulate.md finding: at 10 kHz the CLOC-PI loops (unstable base linear loops) run with
    a Tustin controller, whose command reacts to e[k] in the same sample, and diverge with the ZOH
    equivalent, whose strictly proper controller adds about one sample of delay. A 1 um step, no
    quantisation: divergence means |e| beyond the experiment bound (1 mm)."""
    ctrl = paper[name]
    n = 3000
    r = 1e-6 * (np.arange(n) >= 50)
    opts = LoopOptions(quantum=0.0)
    ok = simulate(discretise_loop(ctrl.plant, ctrl.compile(), T, 0, "tustin"), r, options=opts)
    bad = simulate(discretise_loop(ctrl.plant, ctrl.compile(), T, 0, "zoh"), r, options=opts)
    assert not ok.diverged and np.max(np.abs(ok.e[-500:])) < 1e-8
    assert bad.diverged and bad.t[-1] < 0.05


def test_linear_controller_never_resets(paper):
    """A controller without reset states ignores zero crossings in both paths (the Tustin reset
    matrix of a linear controller is only I up to rounding, so it must not be applied)."""
    ctrl = paper["pid"]
    loop = discretise_loop(ctrl.plant, ctrl.compile(), T)
    n = 800
    r = 1e-6 * np.sin(2 * np.pi * 50 * np.arange(n) * T)  # many zero crossings of e
    fast = simulate(loop, r, options=LoopOptions(quantum=0.0))
    slow = simulate_reference(loop, r, options=LoopOptions(quantum=0.0))
    assert not fast.reset.any() and not slow.reset.any()
    # 50 Hz over 80 ms: e crosses zero about 8 times
    assert np.sum(np.diff(np.sign(fast.e[10:])) != 0) >= 6
