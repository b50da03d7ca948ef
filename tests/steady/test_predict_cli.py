"""``cloc predict`` end to end: CSV columns, validation targets, bad input (issue #12)."""

from __future__ import annotations

import csv
import math

import pytest
from typer.testing import CliRunner

from cloc_cli.cli import app

from ..conftest import CONFIGS, PLANT

CLEGG = """
name: clegg loop
controller:
  kp: 314.1592653589793
  blocks:
    - type: clegg
      gamma: 0
"""
FIRST_ORDER = """
name: lag20
plant:
  type: transfer_function
  num: [1.0]
  den: [0.007957747154594767, 1.0]
"""
COLUMNS = ["freq_hz", "method", "resets_per_period", "period_multiple", "s1_mag",
           "s1_phase_deg", "s3_mag", "s5_mag", "peak_error_per_unit", "rms_error_per_unit",
           "peak_command_per_unit", "linear_sensitivity_mag"]


def _read(path):
    with path.open() as fh:
        return list(csv.DictReader(fh))


@pytest.fixture
def clegg_specs(tmp_path):
    (tmp_path / "clegg.yaml").write_text(CLEGG)
    (tmp_path / "lag.yaml").write_text(FIRST_ORDER)
    return tmp_path / "clegg.yaml", tmp_path / "lag.yaml"


def test_predict_writes_the_issue_columns_and_validates(tmp_path, clegg_specs):
    spec, plant = clegg_specs
    out = tmp_path / "out"
    args = ["predict", str(spec), "--plant", str(plant), "--freq", "5", "--freq", "100",
            "--validate", "--validate-freq", "5", "--validate-freq", "100", "--out", str(out)]
    res = CliRunner().invoke(app, args)
    assert res.exit_code == 0, res.output
    rows = _read(out / "predict" / "clegg_loop.csv")
    assert set(COLUMNS) <= set(rows[0])
    assert [r["method"] for r in rows] == ["exact", "exact"]
    assert [float(r["resets_per_period"]) for r in rows] == [10.0, 2.0]
    # the multiplier's accuracy is an estimate: written to two significant digits
    acc = [float(r["max_multiplier_accuracy"]) for r in rows]
    assert all(math.isfinite(a) and float(f"{a:.2g}") == a for a in acc)
    val = _read(out / "predict" / "validation.csv")
    assert {"controller", "freq_hz", "method", "resets_per_period", "quantity", "predicted",
            "simulated", "rel_error"} <= set(val[0])
    exact = [r for r in val if r["method"] == "exact" and r["quantity"] in ("e1_mag",
                                                                              "peak_error")]
    assert exact and all(float(r["rel_error"]) < 1e-6 for r in exact)
    for name in ("summary.csv", "clegg_loop.png", "validation.png", "resets_clegg_loop.csv"):
        assert (out / "predict" / name).exists()
    # identical inputs give identical CSVs
    again = tmp_path / "again"
    assert CliRunner().invoke(app, args[:-1] + [str(again)]).exit_code == 0
    for name in ("clegg_loop.csv", "summary.csv", "validation.csv"):
        assert (out / "predict" / name).read_bytes() == (again / "predict" / name).read_bytes()


@pytest.mark.parametrize("extra,needle", [
    (["--method", "fast"], "--method"),
    (["--input", "sideways"], "--input"),
    (["--harmonics", "1,x"], "--harmonics"),
    (["--freq", "-3"], "--freq"),
    (["--fmin", "10", "--fmax", "1"], "--fmin"),
])
def test_bad_options_exit_2_with_one_line(tmp_path, clegg_specs, extra, needle):
    spec, plant = clegg_specs
    out = tmp_path / "out"
    res = CliRunner().invoke(app, ["predict", str(spec), "--plant", str(plant), "--out",
                                   str(out)] + extra)
    assert res.exit_code == 2
    assert needle in res.output and res.output.count("\n") == 1
    assert not (out / "predict").exists()


def test_frf_plant_answers_with_hosisf_and_refuses_exact(tmp_path):
    import numpy as np

    from cloc_cli.io.specs import load_plant

    spyder = load_plant(PLANT)
    f = np.logspace(-1, 4.5, 2000)
    H = spyder.frequency_response(2 * np.pi * f) * 1e6  # back to um
    lines = ["freq_hz,re,im"] + [f"{float(a)!r},{float(b.real)!r},{float(b.imag)!r}"
                                 for a, b in zip(f, H, strict=True)]
    (tmp_path / "frf.csv").write_text("\n".join(lines) + "\n")
    (tmp_path / "frf.yaml").write_text("name: frf\nplant:\n  type: frf\n  file: frf.csv\n"
                                       "  output_unit: um\n")
    spec = CONFIGS / "controllers" / "cglp_pid.yaml"
    out = tmp_path / "out"
    res = CliRunner().invoke(app, ["predict", str(spec), "--plant", str(tmp_path / "frf.yaml"),
                                   "--freq", "150", "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert _read(out / "predict" / "CgLp-PID_GFORE.csv")[0]["method"] == "hosisf"
    res = CliRunner().invoke(app, ["predict", str(spec), "--plant", str(tmp_path / "frf.yaml"),
                                   "--freq", "150", "--method", "exact", "--out",
                                   str(tmp_path / "o2")])
    assert res.exit_code == 2 and "model plant" in res.output


@pytest.mark.parametrize("extra,needle", [
    (["--freq", "1e-9"], "--freq"),
    (["--validate", "--validate-freq", "1e-300"], "--validate-freq"),
    (["--workers", "0"], "--workers"),
    (["--max-harmonic", "10002"], "--max-harmonic"),
])
def test_unbounded_work_and_bad_numbers_are_refused_in_one_line(tmp_path, clegg_specs, extra,
                                                                 needle):
    """Issue 22 item 4: --freq 1e-9 gave a 12 TiB allocation traceback."""
    spec, plant = clegg_specs
    out = tmp_path / "out"
    res = CliRunner().invoke(app, ["predict", str(spec), "--plant", str(plant), "--out",
                                   str(out)] + extra)
    assert res.exit_code == 2, res.output
    assert needle in res.output and res.output.count("\n") == 1, res.output
    assert not (out / "predict").exists()


def test_a_spec_named_summary_is_refused_and_nothing_written(tmp_path, clegg_specs):
    """Issue 22 item 1: ``name: summary`` overwrote summary.csv with exit 0."""
    _, plant = clegg_specs
    spec = tmp_path / "summary.yaml"
    spec.write_text(CLEGG.replace("name: clegg loop", "name: summary"))
    out = tmp_path / "out"
    res = CliRunner().invoke(app, ["predict", str(spec), "--plant", str(plant), "--freq", "10",
                                   "--out", str(out)])
    assert res.exit_code == 2 and "name" in res.output and "summary.csv" in res.output
    assert res.output.count("\n") == 1 and not (out / "predict").exists()
