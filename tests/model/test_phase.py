"""Issue #9 item 1: phases follow the low-frequency asymptote, like python-control's Bode plot.

Reference: python-control's ``bode_plot`` phase (first point put in [-360, 0] deg, then
unwrapped). For every plant here that convention is unambiguous (the first point is not at
0 or -360 deg, where the two conventions could differ by a turn), so cloc must agree to
rounding: 1e-9 deg.
"""

from __future__ import annotations

import csv
import warnings

import control
import numpy as np
import pytest

import cloc_cli as cloc
from cloc_cli.analysis.bode import with_responses
from cloc_cli.io.formats.bode import long_rows

from .._fixtures import no_render  # noqa: F401 (fixture)
from ..conftest import PAPER_SPECS, PLANT

S = control.tf("s")

# name: (num, den) in rad/s, output in metres
PLANTS = {
    "mass": ([1.0], [2.0, 0.0, 0.0]),                       # 2 kg: -180 deg throughout
    "mass_spring": ([1.0], [2.0, 4.0, 2.0e4]),              # 0 deg -> -180 deg through 16 Hz
    "integrator_lag": ([1.0], [1.0, 10.0, 0.0]),            # 1/(s (s + 10)): -90 -> -180
    "triple_integrator": ([1.0], [1.0, 0.0, 0.0, 0.0]),      # -270 deg
    "nmp_integrator": ([-1 / 30, 1.0], [1.0, 1.0, 0.0]),    # (1 - s/30)/(s (s + 1)): -> -270
    "unstable": ([1.0], [1.0, 4.0, -5.0]),                  # 1/((s - 1)(s + 5)): -180 -> -180
    "unstable_mass": ([1.0], [1.0, -3.0, 0.0, 0.0]),         # 1/(s^2 (s - 3)): -360 -> -270
}


def _pc_phase_deg(sys, omega):
    """python-control's Bode phase (deg), the reference convention."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FutureWarning)  # the (mag, phase, omega) return form
        freq = None if isinstance(sys, control.FrequencyResponseData) else omega  # FRD: its own
        _, phase, _ = control.bode_plot(sys, freq, plot=False)
    return np.degrees(np.asarray(phase).reshape(-1))


def _write_plant(path, num, den):
    path.write_text(f"name: {path.stem}\nplant:\n  type: transfer_function\n"
                    f"  num: {list(map(float, num))}\n  den: {list(map(float, den))}\n")
    return path


def _gain_spec(path):
    path.write_text("name: unity\ncontroller:\n  kp: 1.0\n  blocks:\n    - type: gain\n"
                    "      k: 1.0\n")
    return path


def _rows(path, loop="open_loop", harmonic="1"):
    with path.open() as fh:
        return [r for r in csv.DictReader(fh) if r["loop"] == loop and r["harmonic"] == harmonic]


def _unity():
    return cloc.Controller("unity", [cloc.blocks.Gain(k=1.0)])


@pytest.mark.parametrize("name", PLANTS)
def test_open_loop_rows_of_a_unity_controller_have_python_controls_plant_phase(name):
    """Open loop of a unity controller = the plant: the CSV rows' phase is python-control's."""
    num, den = PLANTS[name]
    omega = 2 * np.pi * np.logspace(-1, 4, 300)
    data = cloc.bode_data(_unity(), omega, (1,), cloc.plant_from_tf(num, den, name=name))
    rows = [r for r in long_rows(data) if r[2] == "open_loop"]
    np.testing.assert_allclose([r[4] for r in rows], _pc_phase_deg(control.tf(num, den), omega),
                               rtol=0, atol=1e-9)


@pytest.mark.usefixtures("no_render")
def test_mass_phase_in_the_cli_csv(tmp_path, runner, cli_app):
    """Through ``cloc bode``: the 2 kg mass is at -180 deg (the issue: +180)."""
    plant = _write_plant(tmp_path / "mass.yaml", *PLANTS["mass"])
    result = runner.invoke(cli_app, ["bode", str(_gain_spec(tmp_path / "unity.yaml")),
                                     "--plant", str(plant), "--harmonics", "1",
                                     "--points", "30", "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    rows = _rows(tmp_path / "bode" / "unity.csv")
    assert [float(r["phase_deg"]) for r in rows] == pytest.approx([-180.0] * 30, abs=1e-9)


@pytest.mark.parametrize("name", PLANTS)
def test_plant_figure_phase_equals_python_control(name):
    """The plant figure draws the same branch (the issue: +180 deg drawn for the mass)."""
    from cloc_cli.plotting.bode import plot_plant

    num, den = PLANTS[name]
    omega = 2 * np.pi * np.logspace(0, 4, 200)
    fig = plot_plant(cloc.plant_from_tf(num, den, name=name), omega)
    line = fig.axes[1].get_lines()[0]
    np.testing.assert_allclose(line.get_ydata(), _pc_phase_deg(control.tf(num, den), omega),
                               rtol=0, atol=1e-9)


@pytest.mark.usefixtures("no_render")
def test_delay_frf_phase_equals_python_control(tmp_path, runner, cli_app):
    """A measured 2 kg mass with 200 us of delay (1 Hz - 10 kHz): the first point just below
    -180 deg must not be wrapped to +180 deg; python-control's FRD Bode is the reference."""
    f = np.logspace(0, 4, 401)
    w = 2 * np.pi * f
    values = np.exp(-2e-4j * w) / (2 * (1j * w) ** 2)
    (tmp_path / "mass.csv").write_text("freq_hz,re,im\n" + "".join(
        f"{float(a)!r},{float(v.real)!r},{float(v.imag)!r}\n"
        for a, v in zip(f, values, strict=True)))
    (tmp_path / "mass_frf.yaml").write_text("name: mass_frf\nplant:\n  type: frf\n"
                                             "  file: mass.csv\n")
    result = runner.invoke(cli_app, ["bode", str(_gain_spec(tmp_path / "unity.yaml")),
                                     "--plant", str(tmp_path / "mass_frf.yaml"),
                                     "--harmonics", "1", "--points", "401", "--out",
                                     str(tmp_path)])
    assert result.exit_code == 0, result.output
    got = np.array([float(r["phase_deg"]) for r in _rows(tmp_path / "bode" / "unity.csv")])
    expected = _pc_phase_deg(control.frd(values, w), w)
    assert expected[0] == pytest.approx(-180.072, abs=1e-3)  # -180 - 360 f T at 1 Hz
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-6)  # log-interpolated grid


# CgLp-PI (GSORE, damping 1) is left out for time only: its defective A makes every DF point a
# Pade expm (about 10 s per dense grid on 2 cores); its branch comes from the same code.
@pytest.mark.parametrize("spec", [PAPER_SPECS[i] for i in (0, 1, 3, 4)], ids=lambda p: p.stem)
@pytest.mark.parametrize("plant_name", ["spyder", "mass"])
def test_open_loop_phase_at_crossover_is_pm_above_minus_180(spec, plant_name):
    """At the crossover the reported open-loop phase is -180 deg + PM (the summary's PM), for
    the DF of the paper controllers, asked for at that frequency alone: the branch of a reset
    loop is the one of its base linear loop plus the reset phase lead. The issue: +221.7 deg
    with the mass where -138.3 deg is right."""
    plant = cloc.load_plant(PLANT) if plant_name == "spyder" else cloc.plant_from_tf(
        *PLANTS["mass"], name="mass")
    ctrl = cloc.load_controller(spec, plant=plant)
    data = cloc.bode_data(ctrl, [2 * np.pi * 150.0], (1,), plant)
    at_fc = with_responses(data, [2 * np.pi * data.summary.crossover_hz], (1, 3))
    (row,) = [r for r in long_rows(at_fc) if r[2] == "open_loop" and r[1] == 1]
    assert row[4] == pytest.approx(-180.0 + data.summary.phase_margin_deg, abs=1e-6)


@pytest.mark.usefixtures("no_render")
def test_pm_line_through_the_cli(tmp_path, runner, cli_app):
    """K_p re-solved on the mass (``--resolve-kp``): the loop crosses at 150 Hz, where the
    phase is -180 + PM."""
    plant = _write_plant(tmp_path / "mass.yaml", *PLANTS["mass"])
    result = runner.invoke(cli_app, ["bode", str(PAPER_SPECS[1]), "--plant", str(plant),
                                     "--freq", "150", "--harmonics", "1", "--resolve-kp",
                                     "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    with (tmp_path / "bode" / "summary.csv").open() as fh:
        pm = float(next(csv.DictReader(fh))["phase_margin_deg"])
    (row,) = _rows(tmp_path / "bode" / "CgLp-PID_GFORE.csv")
    assert float(row["phase_deg"]) == pytest.approx(-180.0 + pm, abs=1e-6)


def test_double_integrator_loop_with_reset_stays_near_minus_180_line():
    """CLOC-PI 1 on the 2 kg mass: every open-loop phase between 1 Hz and 10 kHz lies in
    (-360, 0) deg (the issue reports +97..+290 deg), in the rows and in the figure."""
    from cloc_cli.plotting.bode import plot_open_loops

    plant = cloc.plant_from_tf(*PLANTS["mass"], name="mass")
    ctrl = cloc.load_controller(PAPER_SPECS[3], plant=plant)
    data = cloc.bode_data(ctrl, 2 * np.pi * np.logspace(0, 4, 200), (1,), plant)
    phase = np.array([r[4] for r in long_rows(data) if r[2] == "open_loop" and r[4] is not None])
    assert phase.size > 150
    assert np.all((phase > -360.0) & (phase < 0.0))
    drawn = plot_open_loops([data]).axes[1].get_lines()[0].get_ydata()
    np.testing.assert_allclose(drawn[np.isfinite(drawn)], phase, rtol=0, atol=1e-9)


def test_linear_phase_function_handles_tf_and_ss_alike():
    """python-control's own ``frequency_response`` gives +180 for ``ss`` and -180 for ``tf`` of
    the same mass (wrapped phases); cloc's phase is the same for both (the asymptote)."""
    omega = 2 * np.pi * np.logspace(-1, 3, 50)
    mass = 1 / (2 * S**2)
    for sys in (mass, control.ss(mass)):
        resp = cloc.describing_function(cloc.from_linear(sys), omega)
        np.testing.assert_allclose(resp.phase_deg[:, 0], -180.0, rtol=0, atol=1e-9)
