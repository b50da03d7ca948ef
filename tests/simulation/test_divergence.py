"""Divergence judged scale-free (issue 19 item 2) and the non-finite-input rule (issue 22 item
11), on the voice-coil stage (nm per A) and on loops whose state units are changed."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from cloc_cli.errors import SpecError
from cloc_cli.io.specs import load_controller, load_experiment
from cloc_cli.simulation.discrete import discretise_loop
from cloc_cli.simulation.divergence import divergence_options, gramian_diagonal
from cloc_cli.simulation.experiment import build_reference
from cloc_cli.simulation.loop import LoopOptions, simulate, simulate_reference
from cloc_cli.simulation.runs import analyse_loop, run_controller

from .._voicecoil import EXPERIMENT as VC_EXPERIMENT
from .._voicecoil import PID as VC_PID
from ..conftest import CONFIGS

EXACT = CONFIGS / "experiments" / "spyder_exact.yaml"


def test_stable_voicecoil_pid_is_not_diverged():
    """The voice-coil PID's sampled base loop has pole radius 0.9956 (stable); the raw
    ``max_state: 1e12`` rule called it "diverged at 5.1 ms" on the step (23.6 ms on reference 3)
    because its nm plant and A command give state components near 1e12."""
    exp = load_experiment(VC_EXPERIMENT)
    c = load_controller(VC_PID)
    system = c.compile(exp.model)
    loop = analyse_loop(exp.truth, system, exp)
    assert 0.99 < loop.spectral_radius < 1.0
    for key in ("step", "3"):
        ref = build_reference(exp, key)
        run = run_controller("pid", system, exp.truth, exp, ref, model=exp.model, loop=loop)
        assert run.metrics.status == "ok", (key, run.metrics)
        assert run.result.t.size == ref.t.size
        # the raw Euclidean state norm does pass the old bound: the old rule would fire
        raw = simulate(loop.discrete, ref.r, None, None, LoopOptions(
            quantum=exp.options.quantum, max_error=1.0, max_command=1e6, max_state=1e12))
        assert raw.diverged and raw.diverged_by == "state"


def _scaled(loop, s: float):
    """The same loop with every plant state measured in units 1/s as large (x' = s x)."""
    return dataclasses.replace(loop, phi_p=loop.phi_p, gam_p=loop.gam_p * s,
                               gam_p_prev=loop.gam_p_prev * s, c_p=loop.c_p / s)


def test_verdict_and_state_measure_do_not_depend_on_units():
    """Plant states in m or in units 1e12 smaller: the same run, the same verdict and the same
    weighted state norm (reachability coordinates), where the raw norm changes by 1e12."""
    exp = load_experiment(EXACT)
    c = load_controller(CONFIGS / "controllers" / "pid.yaml")
    loop = discretise_loop(c.plant, c.compile(), exp.sample_time)
    ref = build_reference(exp, "3")
    base = LoopOptions(quantum=0.0, max_error=np.inf, max_command=np.inf, max_state=np.inf)
    norms = []
    for s in (1.0, 1e12):
        lp = _scaled(loop, s)
        opts = divergence_options(base, lp, ref.r, None, 0.0, error_factor=10,
                                  command_factor=1e4, state_factor=1e6)
        res = simulate(lp, ref.r, None, None, opts)
        assert not res.diverged
        w = np.array(opts.state_weights)
        n_c = lp.c_c.size
        # the Gramian diagonal of a scaled state scales by s^2, its weight by 1/s
        np.testing.assert_allclose(w[n_c:] * s, np.array(
            divergence_options(base, loop, ref.r, None, 0.0, error_factor=10,
                               command_factor=1e4, state_factor=1e6).state_weights)[n_c:],
            rtol=1e-9)
        norms.append(res)
        raw = simulate(lp, ref.r, None, None, dataclasses.replace(base, max_state=1e12))
        assert raw.diverged == (s > 1)  # the raw rule depends on the units
    np.testing.assert_allclose(norms[0].e, norms[1].e, rtol=0, atol=1e-15)


def test_gramian_diagonal_bounds_the_reachable_state():
    """By Cauchy-Schwarz, |x_i[k]| <= sqrt(K W_ii) max|u| for any input within the horizon."""
    rng = np.random.default_rng(1)
    phi = np.array([[1.0, 1e-4], [-0.3, 0.99]])
    gam = np.array([0.0, 1e-4])
    K = 3000
    d = gramian_diagonal(phi, gam, K)
    u = rng.uniform(-1, 1, K)
    x = np.zeros(2)
    peak = np.zeros(2)
    for k in range(K):
        x = phi @ x + gam * u[k]
        peak = np.maximum(peak, np.abs(x))
    assert np.all(peak <= np.sqrt(K * d))
    assert np.all(peak >= 1e-3 * np.sqrt(K * d))  # not vacuous


def test_diverging_loop_still_diverges_and_the_message_names_the_bound(tmp_path):
    from cloc_cli.api.simulate import simulate as api_simulate

    spec = tmp_path / "hot_pid.yaml"
    spec.write_text(
        f"name: hot PID\nplant: {CONFIGS / 'plant' / 'spyder.yaml'}\n"
        "controller:\n  kp: 4.0e+6\n  blocks:\n    - {type: pi, f_i_hz: 15}\n"
        "    - {type: lead_lag, f_d_hz: 16.43, f_t_hz: 1369.3}\n"
        "    - {type: lowpass1, f_hz: 1500}\n")
    res = api_simulate([spec], reference="step", experiment=EXACT)
    m = res.runs[0].metrics
    assert m.status == "diverged" and m.diverged_by == "error"
    assert m.divergence_value > m.divergence_bound == pytest.approx(10 * 3e-6)
    text = next(w for w in res.warnings if "diverged" in w)
    assert "|r - y_q| = " in text and "exceeded its bound 3e-05 m" in text
    assert "10 x the error scale 3e-06 m" in text
    row = res.rows()[0]
    assert row["diverged_by"] == "error" and row["divergence_bound"] == m.divergence_bound


def test_a_raw_state_bound_in_a_spec_is_refused(tmp_path):
    text = (CONFIGS / "experiments" / "spyder_exact.yaml").read_text()
    text = text.replace("references: ../references.yaml",
                        f"references: {CONFIGS / 'references.yaml'}")
    text = text.replace("  state_factor: 1.0e+6", "  max_state: 1.0e+12")
    path = tmp_path / "exp.yaml"
    path.write_text(text)
    with pytest.raises(SpecError, match="expected state_factor") as err:
        load_experiment(path)
    assert "divergence" in str(err.value)


def _faulty_noise(K, where):
    noise = np.zeros(K)
    noise[list(where)] = np.nan
    return noise


@pytest.mark.parametrize("spec,delay,sat", [("cglp_pi.yaml", 0, None),
                                            ("cloc_pi_2.yaml", 0.2, (-10.0, 10.0)),
                                            ("pid.yaml", 1, (-0.5, 0.5))])
def test_nonfinite_error_sample_holds_the_controller(spec, delay, sat):
    """issue 22 item 11 (HELPERS.md rule): at a sample whose controller input is not finite the
    controller holds (state, feedback and applied command of the previous sample; no reset; the
    sign memory kept), the plant runs on, and the samples are counted; the kernel equals the
    plain step bit for bit."""
    exp = load_experiment(EXACT)
    c = load_controller(CONFIGS / "controllers" / spec)
    loop = discretise_loop(c.plant, c.compile(), exp.sample_time, delay)
    ref = build_reference(exp, "3", duration=0.08)
    K = ref.t.size
    bad = (0, 1, 200, 201, 202, 500)
    noise = _faulty_noise(K, bad)
    opts = LoopOptions(quantum=1e-7, saturation=sat, max_error=1.0, max_command=1e12,
                       max_state=1e300)
    fast = simulate(loop, ref.r, None, noise, opts)
    slow = simulate_reference(loop, ref.r, None, noise, opts)
    assert not fast.diverged and fast.nonfinite_inputs == slow.nonfinite_inputs == len(bad)
    for name in ("y", "y_measured", "e", "u", "u_demand", "reset"):
        assert getattr(fast, name).tobytes() == getattr(slow, name).tobytes(), name
    assert fast.u[0] == fast.u[1] == 0.0  # held at rest before the first finite sample
    for k in (200, 201, 202, 500):
        assert fast.u[k] == fast.u[199 if k < 500 else 499]
        assert fast.u_demand[k] == fast.u_demand[199 if k < 500 else 499]
        assert not fast.reset[k]
    clean = simulate(loop, ref.r, None, np.zeros(K), opts)
    assert clean.nonfinite_inputs == 0 and not np.array_equal(clean.u, fast.u)
    assert np.all(np.isfinite(fast.u)) and np.all(np.isfinite(fast.y))


def test_nonfinite_inputs_reach_the_metrics():
    exp = load_experiment(EXACT)
    c = load_controller(CONFIGS / "controllers" / "pid.yaml")
    system = c.compile()
    ref = build_reference(exp, "step")
    loop = analyse_loop(c.plant, system, exp)
    from cloc_cli.simulation.experiment import run_options
    from cloc_cli.simulation.runs import compute_metrics

    opts = run_options(exp, loop.discrete, ref, None)
    res = simulate(loop.discrete, ref.r, None, _faulty_noise(ref.t.size, (10, 11)), opts)
    m = compute_metrics("pid", ref, res, True, loop.spectral_radius, opts)
    assert m.nonfinite_inputs == 2 and m.row()["nonfinite_inputs"] == 2
