"""Issue #9 item 3: FRF plants. Rows outside the measured range are marked, one warning, figures
inside the range; base linear stability judged by the Nyquist criterion when the spec gives the
plant's unstable pole count, otherwise said to be not judged.

The FRF is the Spyder model sampled at 1 Hz - 10 kHz, so the model's closed-loop eigenvalues
are an independent reference for the Nyquist verdicts.
"""

from __future__ import annotations

import csv

import control
import numpy as np
import pytest

import cloc_cli as cloc

from .._fixtures import no_render  # noqa: F401 (fixture)
from ..conftest import PAPER_SPECS, PLANT


def _rows(path):
    with path.open() as fh:
        return list(csv.DictReader(fh))


def _frf_plant(tmp_path, extra=""):
    model = cloc.load_plant(PLANT)
    f = np.logspace(0, 4, 401)
    g = model.frequency_response(2 * np.pi * f) / 1e-6  # back to um per command
    (tmp_path / "spyder.csv").write_text("freq_hz,mag_db,phase_deg\n" + "".join(
        f"{float(a)!r},{float(20 * np.log10(abs(v)))!r},{float(np.degrees(np.angle(v)))!r}\n"
        for a, v in zip(f, g, strict=True)))
    path = tmp_path / "spyder_frf.yaml"
    path.write_text("name: spyder_frf\nplant:\n  type: frf\n  file: spyder.csv\n"
                    f"  output_unit: um\n{extra}")
    return path


@pytest.mark.usefixtures("no_render")
def test_rows_outside_the_measured_range_are_marked_and_warned_once(tmp_path, runner, cli_app):
    plant = _frf_plant(tmp_path)
    result = runner.invoke(cli_app, ["bode", "--no-figures",
                                     str(PAPER_SPECS[1]), str(PAPER_SPECS[0]),
                                     "--plant", str(plant), "--fmin", "0.01", "--fmax", "1e5",
                                     "--points", "61", "--harmonics", "1,3",
                                     "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    rows = _rows(tmp_path / "bode" / "CgLp-PID_GFORE.csv")
    for r in rows:
        f_n = float(r["freq_hz"]) * int(r["harmonic"])
        outside = r["loop"] == "open_loop" and not (1.0 <= f_n <= 1e4)
        assert (r["empty_reason"] == "outside_frf") == outside, r
        if outside:
            assert r["mag_db"] == r["phase_deg"] == r["re"] == r["im"] == ""
        else:
            assert r["mag_db"] != ""
    warnings = [ln for ln in result.output.splitlines() if "outside the measured" in ln]
    assert len(warnings) == 1, result.output  # one warning for both controllers


@pytest.mark.usefixtures("no_render")
def test_empty_reason_for_zero_harmonics_and_invalid_df(tmp_path, runner, cli_app):
    result = runner.invoke(cli_app, ["bode", "--no-figures", str(PAPER_SPECS[0]), "--freq", "150",
                                     "--harmonics", "1,3", "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    reasons = {(r["loop"], r["harmonic"]): r["empty_reason"]
               for r in _rows(tmp_path / "bode" / "PID.csv")}
    assert reasons[("controller", "1")] == "" and reasons[("controller", "3")] == "zero"


def test_open_loop_figures_stay_inside_the_measured_range(tmp_path):
    from cloc_cli.plotting.bode import plot_open_loops, plot_third_harmonic

    plant = cloc.load_plant(_frf_plant(tmp_path))
    ctrl = cloc.load_controller(PAPER_SPECS[1], plant=plant)
    data = cloc.bode_data(ctrl, 2 * np.pi * np.logspace(-2, 5, 200), (1, 3), plant)
    lo, hi = plot_open_loops([data]).axes[0].get_xlim()
    assert 1.0 <= lo < hi <= 1e4
    lo, hi = plot_third_harmonic([data]).axes[0].get_xlim()
    assert 1.0 <= lo < hi <= 1e4 / 3


@pytest.mark.usefixtures("no_render")
def test_frf_without_pole_count_is_said_not_judged(tmp_path, runner, cli_app):
    result = runner.invoke(cli_app, ["bode", "--no-figures", str(PAPER_SPECS[3]), "--plant",
                                     str(_frf_plant(tmp_path)), "--points", "20",
                                     "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    (row,) = _rows(tmp_path / "bode" / "summary.csv")
    assert row["base_linear_stable"] == ""
    assert "unstable_poles" in row["base_linear_check"]
    assert "cannot be judged from an FRF alone" in result.output


@pytest.mark.parametrize("spec", PAPER_SPECS, ids=lambda p: p.stem)
def test_nyquist_on_the_frf_agrees_with_the_model_eigenvalues(spec, tmp_path):
    """PID and CgLp-PID: stable base linear loops; CgLp-PI and both CLOC-PI: unstable
    (README): the Nyquist count on the sampled FRF gives the eigenvalue count of the model."""
    model = cloc.load_plant(PLANT)
    frf = cloc.load_plant(_frf_plant(tmp_path, "  unstable_poles: 0\n"))
    ctrl = cloc.load_controller(spec, plant=model)
    system = ctrl.compile()
    eig = np.linalg.eigvals(cloc.close_loop(model, system).A)
    check = cloc.base_linear_nyquist(system, frf)
    assert check.closed_loop_unstable_poles == int(np.sum(eig.real > 0))
    assert check.stable == bool(np.all(eig.real < 0))


@pytest.mark.usefixtures("no_render")
def test_frf_pole_count_through_the_cli(tmp_path, runner, cli_app):
    plant = _frf_plant(tmp_path, "  unstable_poles: 0\n")
    result = runner.invoke(cli_app, ["bode", "--no-figures",
                                     str(PAPER_SPECS[0]), str(PAPER_SPECS[3]),
                                     "--plant", str(plant), "--points", "20",
                                     "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    rows = {r["name"]: r for r in _rows(tmp_path / "bode" / "summary.csv")}
    assert rows["PID"]["base_linear_stable"] == "1"
    assert rows["CLOC-PI 1"]["base_linear_stable"] == "0"
    assert rows["PID"]["base_linear_check"].startswith("nyquist")
    assert "CLOC-PI 1: the base linear closed loop is unstable" in result.output


S = control.tf("s")
SYNTHETIC = {  # plants whose Nyquist counts differ: unstable, integrating, negative gain, NMP
    "unstable": 1 / ((S - 10) * (S + 50)),
    "unstable_integrator": 1 / ((S - 10) * (S + 50) * S),
    "negative_gain": -1 / ((S + 10) * (S + 50)),
    "nmp": (1 - S / 30) / ((S + 1) * (S + 3)),
    "mass": 1 / (2 * S**2),
}


@pytest.mark.parametrize("name", SYNTHETIC)
def test_nyquist_agrees_with_eigenvalues_on_sampled_plants(name):
    """Sampled at 0.0016 Hz - 16 kHz (an FRF with the true unstable pole count), a PI-lead
    controller over seven decades of gain, both signs: wherever the Nyquist count is judged it
    is python-control's closed-loop unstable pole count."""
    plant = SYNTHETIC[name]
    ctrl = (S + 5) / S * (1 + S / 20) / (1 + S / 2000)
    omega = np.logspace(-2, 5, 2000)
    n_p = int(np.sum(np.real(plant.poles()) > 0))
    frf = cloc.Plant(name, control.frd(control.frequency_response(plant, omega).complex, omega),
                     unstable_poles=n_p)
    judged = 0
    for k in np.concatenate([np.logspace(-2, 5, 8), -np.logspace(-2, 5, 8)]):
        z_eig = int(np.sum(np.real(control.feedback(k * ctrl * plant, 1).poles()) > 0))
        check = cloc.base_linear_nyquist(cloc.from_linear(k * ctrl), frf)
        if check.closed_loop_unstable_poles is not None:
            judged += 1
            assert check.closed_loop_unstable_poles == z_eig, (k, check)
            assert check.stable == (z_eig == 0)
        else:
            assert check.reason.startswith("not judged")
    assert judged >= 12
