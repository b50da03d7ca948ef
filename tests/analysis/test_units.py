"""Issue #9 item 2: SI inside, the spec's units outside (K_p, controller gains, labels).

Independent path: the loop as a MATLAB user in um writes it, straight from the spec's
coefficients with python-control (no scaling anywhere): ``K_p = 1 / |C(j w_c) P_um(j w_c)|``.
"""

from __future__ import annotations

import csv

import control
import numpy as np
import pytest

import cloc_cli as cloc

from .._fixtures import no_render  # noqa: F401 (fixture)
from ..conftest import PAPER_SPECS, PLANT

W_C = 2 * np.pi * 150.0


def _rows(path):
    with path.open() as fh:
        return list(csv.DictReader(fh))


def _pid_shape_um():
    """The PID of configs/controllers/pid.yaml with unit gain, as python-control writes it."""
    s = control.tf("s")
    wi, wd, wt, wf = (2 * np.pi * f for f in (15.0, 16.43, 1369.3, 1500.0))
    return (s + wi) / s * (1 + s / wd) / (1 + s / wt) / (1 + s / wf)


@pytest.mark.usefixtures("no_render")
def test_kp_and_controller_rows_in_the_plants_units(tmp_path, runner, cli_app):
    p_um = control.tf([1.429e8], [175.9, 7738, 1.361e6])  # spyder.yaml verbatim: um/command
    kp_um = 1 / abs(control.evalfr(_pid_shape_um() * p_um, 1j * W_C))
    result = runner.invoke(cli_app, ["bode", "--no-figures",
                                     str(PAPER_SPECS[0]), "--plant", str(PLANT),
                                     "--freq", "150", "--harmonics", "1", "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    (row,) = _rows(tmp_path / "bode" / "summary.csv")
    assert float(row["kp"]) == pytest.approx(kp_um, rel=1e-9)  # 0.118848..., not 1.19e5
    assert row["kp_unit"] == "command/um"
    assert "[command/um]" in result.output  # the header K_p [command/um] (rich may wrap it)
    ctrl = next(r for r in _rows(tmp_path / "bode" / "PID.csv") if r["loop"] == "controller")
    c_um = kp_um * control.evalfr(_pid_shape_um(), 1j * W_C)
    assert ctrl["value_unit"] == "command/um"
    assert complex(float(ctrl["re"]), float(ctrl["im"])) == pytest.approx(c_um, rel=1e-9)
    assert float(ctrl["mag_db"]) == pytest.approx(20 * np.log10(abs(c_um)), abs=1e-9)
    ol = next(r for r in _rows(tmp_path / "bode" / "PID.csv") if r["loop"] == "open_loop")
    assert ol["value_unit"] == "1"
    assert float(ol["mag_db"]) == pytest.approx(0.0, abs=1e-9)


@pytest.mark.usefixtures("no_render")
def test_units_follow_input_and_output_unit(tmp_path, runner, cli_app):
    """A 2 kg mass in N -> m: K_p in N/m, the plant figure in m/N (the issue: ``1/m`` and
    ``m/unit`` whatever the spec said)."""
    (tmp_path / "mass.yaml").write_text(
        "name: mass\nplant:\n  type: transfer_function\n  num: [1]\n  den: [2, 0, 0]\n"
        "  output_unit: m\n  input_unit: N\n")
    result = runner.invoke(cli_app, ["bode", "--no-figures", str(PAPER_SPECS[0]), "--plant",
                                     str(tmp_path / "mass.yaml"), "--points", "20",
                                     "--resolve-kp", "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    (row,) = _rows(tmp_path / "bode" / "summary.csv")
    assert row["kp_unit"] == "N/m"
    kp_si = 1 / abs(control.evalfr(_pid_shape_um() * control.tf([1], [2, 0, 0]), 1j * W_C))
    assert float(row["kp"]) == pytest.approx(kp_si, rel=1e-9)
    assert "[N/m]" in result.output
    plant = cloc.load_plant(tmp_path / "mass.yaml")
    assert (plant.input_unit, plant.output_unit) == ("N", "m")


def test_loop_summary_reports_kp_per_output_unit():
    ctrl = cloc.load_controller(PAPER_SPECS[0])
    s = cloc.loop_summary(ctrl.name, ctrl.compile(), ctrl.plant, ctrl.gain())
    assert s.kp == pytest.approx(ctrl.gain() * 1e-6, rel=1e-12)  # per um
    assert s.kp_unit == "command/um"


def test_plant_figure_in_spec_units():
    """Spyder: 1.429e8/1.361e6 = 105.0 um/command at DC, i.e. +40.4 dB in the figure."""
    from cloc_cli.plotting.bode import plot_plant

    plant = cloc.load_plant(PLANT)
    fig = plot_plant(plant, 2 * np.pi * np.logspace(-1, 3, 50))
    assert "um/command" in fig.axes[0].get_ylabel()
    mag = fig.axes[0].get_lines()[0].get_ydata()
    assert mag[0] == pytest.approx(20 * np.log10(1.429e8 / 1.361e6), abs=1e-3)
