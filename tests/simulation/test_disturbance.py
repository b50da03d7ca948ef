"""The disturbed testbed (issue 20 item 3): disturbance sources with their spectra, seeded, in
the kernel bit for bit with the plain step."""

from __future__ import annotations

import numpy as np
import pytest

from cloc_cli.io.specs import load_controller, load_experiment
from cloc_cli.simulation.discrete import discretise_loop
from cloc_cli.simulation.disturbance import (
    THIRD_OCTAVE,
    VC_CURVES,
    band_rms,
    command_noise,
    disturbance_signal,
    floor_velocity,
)
from cloc_cli.simulation.experiment import build_reference
from cloc_cli.simulation.loop import LoopOptions, simulate, simulate_reference
from cloc_cli.simulation.runs import run_controller

from ..conftest import CONFIGS

DISTURBED = CONFIGS / "experiments" / "spyder_disturbed.yaml"


def test_floor_velocity_has_the_criterion_band_rms():
    """VC-C: 12.5 um/s RMS in every one-third-octave band from 1 to 80 Hz (mean square over
    the bands within 10 %; a 40 s record), nothing outside."""
    T = 1e-3
    v, x = floor_velocity(40000, T, "VC-C", seed=3)
    centres = 1000 * 2.0 ** (np.arange(-30, -3) / 3)  # 1 Hz .. 63 Hz band centres
    centres = centres[(centres * 2 ** (1 / 6) <= 80) & (centres >= 2)]
    ms = np.mean([band_rms(v, T, c) ** 2 for c in centres])
    assert np.sqrt(ms) == pytest.approx(VC_CURVES["VC-C"], rel=0.1)
    assert band_rms(v, T, 200.0) < 1e-3 * VC_CURVES["VC-C"]
    # displacement is the velocity's integral: v = dx/dt (to the grid's difference error)
    dx = np.gradient(x, T)
    assert np.corrcoef(dx, v)[0, 1] > 0.999
    assert THIRD_OCTAVE == pytest.approx(0.2316, rel=1e-3)


def test_sources_are_seeded_and_independent():
    a = command_noise(1000, 3e-4, seed=1)
    assert np.array_equal(a, command_noise(1000, 3e-4, seed=1))
    assert not np.array_equal(a, command_noise(1000, 3e-4, seed=2))
    assert np.max(np.abs(a)) <= 1.5e-4 and np.std(a) == pytest.approx(3e-4 / np.sqrt(12), rel=0.1)
    v1, _ = floor_velocity(1000, 1e-4, "VC-C", seed=1)
    assert np.corrcoef(v1[:1000], a)[0, 1] < 0.2  # own streams


def test_disturbance_in_the_kernel_equals_the_plain_step():
    exp = load_experiment(DISTURBED)
    c = load_controller(CONFIGS / "controllers" / "cglp_pid.yaml")
    loop = discretise_loop(exp.truth, c.compile(exp.model), exp.sample_time, exp.delay)
    ref = build_reference(exp, "3", duration=0.05)
    K = ref.t.size
    d = disturbance_signal(exp.disturbance, exp.truth, K, exp.sample_time, 0)
    assert d is not None and np.std(d) > 0
    opts = LoopOptions(quantum=1e-7, saturation=(-10.0, 10.0), max_error=1.0,
                       max_command=1e12, max_state=1e300)
    fast = simulate(loop, ref.r, None, None, opts, d)
    slow = simulate_reference(loop, ref.r, None, None, opts, disturbance=d)
    for name in ("y", "e", "u", "u_demand", "reset"):
        assert getattr(fast, name).tobytes() == getattr(slow, name).tobytes(), name
    clean = simulate(loop, ref.r, None, None, opts)
    assert not np.array_equal(clean.y, fast.y)


def test_disturbed_testbed_raises_the_pid_error_and_keeps_the_clean_one():
    """The disturbance-free testbed is unchanged; on the disturbed one the PID's error grows,
    and the error budget per source adds up in quadrature (the PID loop is linear until it
    clips; both sources are zero-mean and independent)."""
    exp = load_experiment(DISTURBED)
    clean = load_experiment(CONFIGS / "experiments" / "spyder.yaml")
    assert clean.disturbance is None and exp.disturbance is not None
    c = load_controller(CONFIGS / "controllers" / "pid.yaml")
    system = c.compile(exp.model)
    ref = build_reference(exp, "1")
    runs = {src: run_controller("pid", system, exp.truth, exp, ref, model=exp.model,
                                disturbance_only=src).metrics.rms_error_nm
            for src in ("floor_vibration", "command_noise")}
    both = run_controller("pid", system, exp.truth, exp, ref, model=exp.model).metrics
    base = run_controller("pid", system, clean.truth, clean, build_reference(clean, "1"),
                          model=clean.model).metrics
    assert both.status == "ok" and both.rms_error_nm > 1.5 * base.rms_error_nm
    quad = np.sqrt(base.rms_error_nm**2 + sum(
        v**2 - base.rms_error_nm**2 for v in runs.values()))
    assert both.rms_error_nm == pytest.approx(quad, rel=0.15)  # encoder rounding: not exact
