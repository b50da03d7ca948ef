"""Loop analysis: plant check values, K_p/crossover, margins vs python-control, slopes."""

from __future__ import annotations

import control
import numpy as np
import pytest

from cloc_cli.analysis.bode import bode_data
from cloc_cli.analysis.loop import crossover_frequency, gain_margin, local_slopes, loop_summary
from cloc_cli.io.specs import load_controller, load_plant
from cloc_cli.model.system import ResetSystem

from ..conftest import PAPER_SPECS, PLANT


def test_spyder_plant_check_values():
    # REFERENCE.md: at 150 Hz -0.709 dB, -177.30 deg (in um per command unit)
    plant = load_plant(PLANT)
    g = plant.frequency_response(np.array([2 * np.pi * 150]))[0] / 1e-6
    assert 20 * np.log10(abs(g)) == pytest.approx(-0.709, abs=5e-4)
    assert np.degrees(np.angle(g)) == pytest.approx(-177.30, abs=5e-3)


@pytest.mark.parametrize("spec", PAPER_SPECS, ids=lambda p: p.stem)
def test_kp_puts_crossover_at_150_hz(spec):
    ctrl = load_controller(spec)
    system = ctrl.compile()
    wc = crossover_frequency(system, ctrl.plant)
    # the issue asks for 0.01 Hz; K_p is exact and Brent's method gives < 1e-9 Hz
    assert wc / (2 * np.pi) == pytest.approx(150.0, abs=1e-6)


def test_pid_margins_equal_python_control():
    """For a linear controller the DF margins are the linear margins: python-control's."""
    ctrl = load_controller(PAPER_SPECS[0])
    system = ctrl.compile()
    summary = loop_summary("PID", system, ctrl.plant, ctrl.gain())
    loop = system.base_linear() * ctrl.plant.linear()
    gm, pm, wcg, wcp = control.margin(loop)
    assert summary.phase_margin_deg == pytest.approx(pm, abs=1e-3)
    assert summary.crossover_hz == pytest.approx(wcp / (2 * np.pi), rel=1e-6)
    assert summary.gain_margin_db == pytest.approx(20 * np.log10(gm), abs=1e-3)
    assert summary.gain_margin_freq_hz == pytest.approx(wcg / (2 * np.pi), rel=1e-5)
    assert summary.third_harmonic_ratio_db is None  # linear: no third harmonic


def test_margins_of_paper_controllers_are_far_above_30_degrees():
    """REFERENCE.md known discrepancy: with this plant model the DF phase margins exceed the
    paper's 30 deg ("PID alone about 69-74 deg"). Our PID has the 1500 Hz low-pass (-5.7 deg at
    150 Hz), so it sits at the low end. Pinned so a regression in the DF or K_p shows up."""
    pms = {}
    for spec in PAPER_SPECS:
        ctrl = load_controller(spec)
        pms[ctrl.name] = loop_summary(ctrl.name, ctrl.compile(), ctrl.plant, ctrl.gain()
                                      ).phase_margin_deg
    assert 68.0 <= pms["PID"] <= 74.0
    assert all(pm > 45.0 for pm in pms.values())


def test_local_slopes_of_known_systems():
    integrator = ResetSystem([[0.0]], [1.0], [1.0], 0.0, [1.0])
    gs, ps = local_slopes(integrator, 10.0)
    assert gs == pytest.approx(-20.0, abs=1e-6) and ps == pytest.approx(0.0, abs=1e-6)
    # first-order lag at its corner: -10 dB/dec... exactly -20 log10(2)/2 per half... use the
    # analytic derivative: d|G|dB/dlog10w = -20 w^2/(w^2+1) = -10 at w = 1;
    # d phase/dlog10 w = -ln(10) w/(1+w^2) rad = -ln(10)/2 rad/dec at w = 1
    lag = ResetSystem([[-1.0]], [1.0], [1.0], 0.0, [1.0])
    gs, ps = local_slopes(lag, 1.0)
    assert gs == pytest.approx(-10.0, abs=1e-4)
    assert ps == pytest.approx(-np.degrees(np.log(10) / 2), abs=1e-3)


def test_cloc_slopes_at_crossover_have_the_complex_order_signs():
    """CLOC-PI controllers: negative gain slope with positive phase slope at crossover."""
    ctrl = load_controller(PAPER_SPECS[3])
    d = bode_data(ctrl, 2 * np.pi * np.array([150.0]), (1, 3))
    assert d.summary.gain_slope_db_per_dec < 0 < d.summary.phase_slope_deg_per_dec


def test_gain_margin_none_when_phase_never_reaches_minus_180():
    integrator = ResetSystem([[0.0]], [1.0], [1.0], 0.0, [1.0])
    from cloc_cli.model.plant import plant_from_tf

    plant = plant_from_tf([1.0], [1.0, 1.0])  # phase in (-180, -90): no -180 crossing
    assert gain_margin(integrator, plant) == (None, None)


def test_conditionally_stable_loop_margins_equal_python_control():
    """Both -180 deg crossings of a conditionally stable linear loop, against python-control's
    ``stability_margins(returnall=True)``: the lower (gain-reduction) and upper margins."""
    from cloc_cli import from_linear, lower_gain_margin

    s = control.tf("s")
    ctrl = 20 * (s + 1) ** 2 / (s * (s / 100 + 1) ** 2)
    plant = control.tf([1], [1, 0, 0])
    gms, _, _, wpcs, _, _ = control.stability_margins(ctrl * plant, returnall=True)
    ref = sorted(zip(20 * np.log10(gms), wpcs, strict=True))  # [(lower, w), (upper, w)]
    system = from_linear(ctrl)
    gm, w_gm = gain_margin(system, plant)
    lgm, w_lgm = lower_gain_margin(system, plant)
    assert lgm == pytest.approx(ref[0][0], abs=1e-6) and w_lgm == pytest.approx(ref[0][1], rel=1e-6)
    assert gm == pytest.approx(ref[1][0], abs=1e-6) and w_gm == pytest.approx(ref[1][1], rel=1e-6)
    assert lgm < 0 < gm


# Regression pins of the README's DF summary (this implementation on the Spyder model; the PID row
# is independently checked against python-control above, the CLOC rows against the exact
# time-domain simulation in test_df.py). A change here means the published table must change.
README_SUMMARY = {  # name: (kp in command/um, PM deg, gain slope dB/dec, phase slope deg/dec)
    "PID": (0.11885, 68.77, 19.13, 0.00),
    "CgLp-PID (GFORE)": (0.54918, 57.53, 13.70, 15.88),
    "CgLp-PI (GSORE)": (1.3705, 52.64, 0.51, 65.19),
    "CLOC-PI 1": (5.7215, 69.82, -10.27, 120.41),
    "CLOC-PI 2": (4.8067, 63.53, -11.41, 121.87),
}


@pytest.mark.parametrize("spec", PAPER_SPECS, ids=lambda p: p.stem)
def test_readme_summary_table(spec):
    ctrl = load_controller(spec)
    s = loop_summary(ctrl.name, ctrl.compile(), ctrl.plant, ctrl.gain())
    kp, pm, gs, ps = README_SUMMARY[ctrl.name]
    assert s.kp == pytest.approx(kp, rel=1e-4) and s.kp_unit == "command/um"
    assert s.phase_margin_deg == pytest.approx(pm, abs=0.005)
    assert s.gain_slope_db_per_dec == pytest.approx(gs, abs=0.005)
    assert s.phase_slope_deg_per_dec == pytest.approx(ps, abs=0.005)


def test_cloc_1_meets_its_target_slopes_at_crossover():
    """Table I's CLOC-PI 1 realises the paper's target -10 dB/dec, 125 deg/dec (order
    -0.5 + 0.9475j) at the 150 Hz crossover within 0.5 dB/dec and 5 deg/dec (PI and low-pass
    included); CLOC-PI 2 falls short of its 150 deg/dec (docs/tune.md)."""
    ctrl = load_controller(PAPER_SPECS[3])
    s = loop_summary(ctrl.name, ctrl.compile(), ctrl.plant, ctrl.gain())
    assert s.gain_slope_db_per_dec == pytest.approx(-10.0, abs=0.5)
    assert s.phase_slope_deg_per_dec == pytest.approx(125.0, abs=5.0)


# -- issue 23: the summary's search grid ---------------------------------------------------------

def test_search_grid_gives_the_exact_grids_summary_to_the_bit(monkeypatch):
    """The loop summary of the GSORE loop (the one whose search grid differs from the exact
    one) equals the summary computed on the exact grid, field by field, to the bit."""
    from cloc_cli.analysis import loop

    plant = load_plant(PLANT)
    ctrl = load_controller(PAPER_SPECS[2])  # CgLp-PI (GSORE)
    kp = ctrl.kp_choice(plant, ctrl.shape(), None).value
    system = ctrl.shape().scaled(kp)
    omega, _, exact = loop._first_harmonic_open_loop(system, plant)
    assert not exact  # the search path was used
    fast = loop.loop_summary("x", system, plant, kp)
    monkeypatch.setattr(loop, "search_path_differs", lambda s: True)
    monkeypatch.setattr(loop, "_decisions_clear", lambda L1, resp: False)  # exact grid
    assert loop._first_harmonic_open_loop(system, plant)[2]
    assert loop.loop_summary("x", system, plant, kp) == fast


def test_decisions_near_a_threshold_send_the_grid_to_the_exact_path():
    """A search value within SEARCH_MARGIN of 0 dB or of -180 deg is not trusted."""
    from cloc_cli.analysis.loop import SEARCH_MARGIN, _decisions_clear
    from cloc_cli.model.df import HarmonicResponse

    def resp(L1):
        k = L1.size
        return HarmonicResponse(np.arange(1.0, k + 1), np.array([1]), L1[:, None],
                                np.ones(k, bool), np.zeros(k))

    mag = np.array([2.0, 1.5, 0.5, 0.25])
    L1 = mag * np.exp(1j * np.radians([-100.0, -120.0, -150.0, -170.0]))
    assert _decisions_clear(L1, resp(L1))
    near_0db = L1.copy()
    near_0db[1] = 10 ** (0.5 * SEARCH_MARGIN / 20) * np.exp(1j * np.radians(-120.0))
    assert not _decisions_clear(near_0db, resp(near_0db))
    near_180 = L1.copy()
    near_180[3] = 0.25 * np.exp(1j * np.radians(-180.0 + 0.5 * SEARCH_MARGIN))
    assert not _decisions_clear(near_180, resp(near_180))
