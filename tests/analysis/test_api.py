"""Issue #9 item 7: the Python API for a user who arrives with python-control objects."""

from __future__ import annotations

import control
import numpy as np
import pytest

import cloc_cli as cloc
from cloc_cli import blocks

from ..conftest import PAPER_SPECS

S = control.tf("s")
MASS = 1 / (2 * S**2)


def _pid():
    wi, wd, wt = 2 * np.pi * 15.0, 2 * np.pi * 30.0, 2 * np.pi * 750.0
    return (S + wi) / S * (1 + S / wd) / (1 + S / wt)


@pytest.mark.parametrize("sys", [MASS, control.ss(MASS)], ids=["tf", "ss"])
def test_plant_takes_python_control_systems(sys):
    plant = cloc.Plant("mass", sys)
    omega = np.array([2 * np.pi * 150.0])
    assert plant.frequency_response(omega)[0] == pytest.approx(
        control.evalfr(MASS, 1j * omega[0]), rel=1e-12)
    # and everywhere a plant is taken: open loop, K_p, summary
    kp = cloc.kp_for_crossover(cloc.from_linear(_pid()), sys, omega[0])
    assert abs(control.evalfr(kp * _pid() * MASS, 1j * omega[0])) == pytest.approx(1, rel=1e-9)


def test_plant_rejects_other_objects_naming_the_constructors():
    with pytest.raises(cloc.ClocError, match="read_frf_csv|plant_from_tf"):
        cloc.Plant("mass", [[1.0], [2.0, 0.0, 0.0]])


def test_plant_takes_a_python_control_frd_as_a_measured_frf():
    omega = 2 * np.pi * np.logspace(0, 4, 100)
    frd = control.frd(control.frequency_response(MASS, omega).complex, omega)
    plant = cloc.Plant("mass", frd)
    assert not plant.is_model
    assert plant.omega_range == pytest.approx((omega[0], omega[-1]))
    assert plant.phase_deg(omega[[0, -1]]) == pytest.approx([-180.0, -180.0], abs=1e-9)


def test_blocks_constructible_without_repeating_their_type():
    cg = blocks.CgLp(order=1, f_r_hz=150.0, gamma=0.0, f_f_hz=1500.0)
    assert cg.type == "cglp"
    ctrl = cloc.Controller("c", [cg, blocks.PI(f_i_hz=15.0), blocks.Lowpass1(f_hz=1500.0)])
    assert ctrl.compile().n_states == 4


def test_short_reprs():
    ctrl = cloc.load_controller(PAPER_SPECS[3])
    system = ctrl.compile()
    resp = cloc.describing_function(system, 2 * np.pi * np.logspace(0, 4, 600), (1, 3, 5))
    for obj, must in ((system, "3 reset"), (ctrl, "CLOC-PI 1"), (resp, "600"),
                      (ctrl.plant, "spyder")):
        text = repr(obj)
        assert len(text) < 240 and "\n" not in text, text
        assert must in text, text
    assert "1–1e+04 Hz" in repr(resp) or "1-1e+04 Hz" in repr(resp)


def test_response_attributes_like_python_control():
    """For a linear system the DF is the frequency response: ``magnitude``, ``phase`` (rad,
    unwrapped on the asymptote's branch), ``frequency`` (rad/s) as python-control has them."""
    omega = np.logspace(0, 4, 300)
    loop = _pid() * MASS
    resp = cloc.describing_function(cloc.from_linear(loop), omega)
    ref = control.frequency_response(loop, omega)
    np.testing.assert_allclose(resp.frequency, ref.frequency, rtol=0)
    np.testing.assert_allclose(resp.magnitude, ref.magnitude, rtol=1e-10)
    assert resp.magnitude.shape == (300,)  # one harmonic: squeezed like python-control's SISO
    np.testing.assert_allclose(np.exp(1j * resp.phase), np.exp(1j * ref.phase), atol=1e-10)
    assert resp.phase[0] == pytest.approx(np.radians(-270.0), abs=0.1)  # two int. + PI int.
    assert not hasattr(resp, "plot")  # the model layer does not reach plotting
    from cloc_cli.api.bode import describing_function_response

    fig = describing_function_response(cloc.from_linear(loop), omega).plot()
    assert fig.axes[0].get_lines()


def test_open_loop_response_phase_is_controller_plus_plant():
    ctrl = cloc.load_controller(PAPER_SPECS[1])
    system = ctrl.compile()
    omega = 2 * np.pi * np.logspace(0, 4, 100)
    ol = cloc.open_loop(system, ctrl.plant, omega, harmonics=(1, 3))
    c = cloc.describing_function(system, omega, harmonics=(1, 3))
    p = ctrl.plant.phase_deg(np.multiply.outer(omega, [1, 3]))
    np.testing.assert_allclose(ol.phase_deg, c.phase_deg + p, atol=1e-9)


def test_stability_margins_like_python_control():
    """Linear loop: the DF margins are python-control's ``margin`` (gm ratio, pm deg, phase
    crossover, gain crossover, rad/s)."""
    ctrl = _pid() / (1 + S / (2 * np.pi * 1500)) ** 2
    ctrl = ctrl / abs(control.evalfr(ctrl * MASS, 2j * np.pi * 150))  # crossover at 150 Hz
    gm, pm, wpc, wgc = control.margin(ctrl * MASS)  # gm 6.47 at 633 Hz (the other: 0.075)
    system = cloc.from_linear(ctrl)
    m = cloc.stability_margins(system, MASS)
    assert m.gain_margin == pytest.approx(gm, rel=1e-6)
    assert m.phase_margin_deg == pytest.approx(pm, abs=1e-6)
    assert m.omega_phase_crossover == pytest.approx(wpc, rel=1e-6)
    # rel 1e-7: the canonical-form realisation of this 6th-order tf carries ~1e-8 relative error
    assert m.omega_gain_crossover == pytest.approx(wgc, rel=1e-7)
    pm2, wc2 = cloc.phase_margin(system, MASS)
    assert (pm2, wc2) == pytest.approx((pm, wgc), rel=1e-6)


def test_units_per_layer_are_documented():
    from pathlib import Path

    doc = (Path(__file__).resolve().parents[2] / "docs" / "api.md").read_text()
    for phrase in ("rad/s", "Hz", "omega", "LoopSummary", "per metre"):
        assert phrase in doc
