"""``cloc stability`` end to end on a small loop, plus the paper loops (slow)."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest
from typer.testing import CliRunner

from cloc_cli.cli import app

ROOT = Path(__file__).resolve().parents[2]

PLANT = """
name: first_order
plant:
  type: transfer_function
  num: [1.0]
  den: [1.0, 1.0]
"""

CLEGG = """
name: clegg on 1/(s+1)
controller:
  kp: 4.0
  blocks:
    - type: clegg
      gamma: 0
"""


def _write(tmp_path):
    (tmp_path / "plant.yaml").write_text(PLANT)
    (tmp_path / "clegg.yaml").write_text(CLEGG)
    return tmp_path / "plant.yaml", tmp_path / "clegg.yaml"


def test_cli_writes_summary_and_png_deterministically(tmp_path):
    plant, spec = _write(tmp_path)
    runner = CliRunner()
    args = ["stability", str(spec), "--plant", str(plant), "--samples", "8", "--seed", "3"]
    res = runner.invoke(app, args + ["--out", str(tmp_path / "a")])
    assert res.exit_code == 0, res.output
    assert "clegg on 1/(s+1): certified stable (H_beta)" in res.output
    summary = tmp_path / "a" / "stability" / "summary.csv"
    rows = list(csv.DictReader(summary.open()))
    assert len(rows) == 1
    row = rows[0]
    for col in ("name", "base_linear_stable", "hbeta_feasible", "hbeta_margin_rad_s",
                "reset_interval_method", "reset_interval_result", "simulated_decay_rate_per_s",
                "verdict"):
        assert col in row
    assert row["hbeta_feasible"] == "1" and row["verdict"] == "certified stable (H_beta)"
    assert float(row["hbeta_margin_rad_s"]) > 0
    assert (tmp_path / "a" / "stability" / "clegg_on_1_s_1.png").stat().st_size > 1000
    res = runner.invoke(app, args + ["--out", str(tmp_path / "b")])
    assert res.exit_code == 0
    assert summary.read_bytes() == (tmp_path / "b" / "stability" / "summary.csv").read_bytes()


def test_cli_rejects_bad_input_before_writing(tmp_path):
    plant, spec = _write(tmp_path)
    runner = CliRunner()
    res = runner.invoke(app, ["stability", str(spec), "--plant", str(plant), "--samples", "1",
                              "--out", str(tmp_path / "o")])
    assert res.exit_code == 2
    assert "--samples: expected 2 <= samples <= 100000; found 1" in res.output
    res = runner.invoke(app, ["stability", str(tmp_path / "missing.yaml"), "--out",
                              str(tmp_path / "o")])
    assert res.exit_code == 2 and "expected an existing file" in res.output
    assert not (tmp_path / "o").exists()
    # a key typo: one line, before the progress bar (a user saw the bar's line first)
    typo = tmp_path / "typo.yaml"
    typo.write_text(spec.read_text().replace("kp:", "kpp:", 1))
    res = runner.invoke(app, ["stability", str(typo), "--plant", str(plant), "--out",
                              str(tmp_path / "o")])
    assert res.exit_code == 2 and "unknown key 'kpp'" in res.output
    assert res.output.strip().count("\n") == 0 and "stability" not in res.output.split(":")[0]
    assert not (tmp_path / "o").exists()


CLEGG_UNSTABLE_BASE = """
name: clegg-0.3
controller:
  kp: 1.0
  blocks:
    - type: clegg
      gamma: 0.3
"""

PLANT_UNSTABLE_BASE = """
name: integrator-lead
plant:
  type: transfer_function
  num: [1.0, 1.0]
  den: [1.0, 0.2, 0.0]
"""


def test_summary_columns_carry_units():
    # issue #9 item 5: every number's unit is in its column name, as in `cloc bode`; the old
    # names are gone (hbeta_margin_freq held a margin in rad/s, not a frequency)
    from cloc_cli.io.formats.stability import COLUMNS

    for old in ("hbeta_margin_freq", "base_margin", "hbeta_margin", "reset_interval_min",
                "reset_interval_max", "simulated_decay_rate"):
        assert old not in COLUMNS
    units = ("_rad_s", "_per_s", "_hz", "_s", "_samples")
    unitless = {"name", "n_states", "n_reset", "base_linear_stable", "hbeta_feasible",
                "hbeta_freq_feasible", "lmi_freq_agree", "lmi_freq_margins_agree",
                "certificate_verified", "reset_interval_method", "reset_interval_holds",
                "reset_interval_factor", "reset_interval_result", "max_amplification",
                "n_simulations", "continuous_verdict", "discretisation",
                "sampled_base_spectral_radius", "sampled_certified", "sampled_lambda",
                "sampled_margin", "sampled_lmi_status", "sampled_blocking",
                "sampled_max_rho_reset_map", "sampled_result", "sampled_verdict", "seed",
                "verdict", "continuous_map_certified", "continuous_map_lambda",
                "continuous_map_margin", "continuous_map_cells", "continuous_map_result",
                "sampled_conditions", "sampled_feasible_margin", "sampled_lmi_variables",
                "sampled_check_runs", "sampled_check_max_ratio"}
    for col in COLUMNS:
        assert col in unitless or col.endswith(units), col


@pytest.mark.slow  # sampled LMI solves (20-65 s): `make test-slow`, run by CI
def test_cli_sampled_certificate_of_unstable_base_loop(tmp_path):
    # the loop at 100 Hz: certified as sampled, the table keeps to short cells and the
    # sentences come below it
    (tmp_path / "p.yaml").write_text(PLANT_UNSTABLE_BASE)
    (tmp_path / "c.yaml").write_text(CLEGG_UNSTABLE_BASE)
    res = CliRunner().invoke(app, ["stability", str(tmp_path / "c.yaml"), "--plant",
                                   str(tmp_path / "p.yaml"), "--samples", "8",
                                   "--experiment", str(ROOT / "configs" / "experiments" /
                                                       "spyder_exact.yaml"),
                                   "--sample-rate", "100", "--out", str(tmp_path / "o")])
    assert res.exit_code == 0, res.output
    row = next(csv.DictReader((tmp_path / "o" / "stability" / "summary.csv").open()))
    assert row["base_linear_stable"] == "0" and row["hbeta_feasible"] == "0"
    assert row["sampled_certified"] == "1"
    assert row["sampled_verdict"] == "certified stable (sampled, reset-map LMI)"
    # the continuous-time loop is certified too (reported separately, and first in the verdict)
    assert row["continuous_map_certified"] == "1"
    assert row["verdict"] == "certified stable (continuous, reset-map LMI)"
    assert float(row["sample_rate_hz"]) == 100.0 and row["discretisation"] == "tustin"
    assert 0 < float(row["sampled_lambda"]) < 1 and int(row["sampled_tail_samples"]) > 100
    table = res.output[:res.output.index("clegg-0.3: certified")]
    rows = [line for line in table.splitlines() if line.startswith("\u2502")]
    cells = [c.strip() for line in rows for c in line.strip("\u2502").split("\u2502")]
    assert rows and max(len(c) for c in cells) < 40
    # the sentences (reset-interval result, sampled certificate) are below the table, not in it
    for word in ("contracts", "interval", "shrinks", "lambda ="):
        assert not any(word in line for line in rows)
    assert "sampled at 100 Hz (tustin, delay 0): V shrinks by lambda" in res.output
    # issue 19 items 6 and 7: the verdict rule is stated; size and estimate before solving
    assert "Rule: A simulation decays when" in res.output
    assert "variables; estimate" in res.output


def test_cli_time_limit_says_what_was_not_attempted(tmp_path):
    # issue 19 item 7: a sampled certificate that does not fit the time limit is not attempted,
    # the table says "not attempted" (no cells like "no (nan / 85)") and a sentence says why.
    # The small loop at 20 Hz: what is printed does not depend on the loop (the library test
    # tests/stability/test_api.py checks the result object)
    plant, spec = _write(tmp_path)
    res = CliRunner().invoke(app, ["stability", str(spec), "--plant", str(plant), "--samples",
                                   "4", "--sample-rate", "20", "--time-limit", "1e-6", "--out",
                                   str(tmp_path / "o")])
    assert res.exit_code == 0, res.output
    assert "nan" not in res.output and "not attempted" in res.output
    assert "warning: clegg on 1/(s+1): sampled certificate not attempted: solve 1 estimated" \
        in res.output
    res = CliRunner().invoke(app, ["stability", str(spec), "--time-limit", "0",
                                   "--out", str(tmp_path / "o2")])
    assert res.exit_code == 2 and "--time-limit: expected a positive number" in res.output


def test_cli_sampled_with_the_testbed_says_what_it_models(tmp_path):
    # the default experiment is the testbed: 0.2 samples of command delay, +-10 V limits and a
    # surrogate stage that stands for the Spyder model only; a loop on another plant keeps it.
    # The loop is the small one at 20 Hz (a 5,000-variable LMI, under a second; the Clegg loop
    # on the integrator-lead plant at 100 Hz took 20-65 s): what is modelled does not depend on it
    plant, spec = _write(tmp_path)
    res = CliRunner().invoke(app, ["stability", str(spec), "--plant", str(plant), "--samples",
                                   "4", "--sampled", "--sample-rate", "20", "--out",
                                   str(tmp_path / "o")])
    assert res.exit_code == 0, res.output
    row = next(csv.DictReader((tmp_path / "o" / "stability" / "summary.csv").open()))
    assert float(row["delay_samples"]) == pytest.approx(0.2)
    # issue 19 item 6: a sentence on which plant ran, not "on X, not the experiment's Y"
    assert row["sampled_conditions"].startswith("on the loop's own plant first_order: the "
                                                "experiment's truth plant spyder-surrogate "
                                                "stands for spyder, not for it")
    assert "not modelled" in row["sampled_conditions"]


def test_cli_explains_not_certified(tmp_path, monkeypatch):
    # "not certified; all simulations decay" is followed by what it means and what to do
    import cloc_cli.cli.stability as cli_stability
    from cloc_cli.stability import report

    (tmp_path / "p.yaml").write_text(PLANT)
    (tmp_path / "c.yaml").write_text(CLEGG)
    original = report.decide_verdict
    monkeypatch.setattr(report, "decide_verdict", lambda *a, **k: report.VERDICT_SIM)
    res = CliRunner().invoke(app, ["stability", str(tmp_path / "c.yaml"), "--plant",
                                   str(tmp_path / "p.yaml"), "--samples", "4", "--out",
                                   str(tmp_path / "o")])
    assert res.exit_code == 0, res.output
    assert cli_stability.EXPLAIN_DECAY.split(":")[0] in res.output
    assert "--sampled" in res.output and "docs/stability.md" in res.output
    assert original is not report.decide_verdict


def test_cli_rejects_bad_sample_rate_before_writing(tmp_path):
    plant, spec = _write(tmp_path)
    res = CliRunner().invoke(app, ["stability", str(spec), "--plant", str(plant),
                                   "--sample-rate", "-5", "--out", str(tmp_path / "o")])
    assert res.exit_code == 2 and "--sample-rate: expected a sample rate" in res.output
    res = CliRunner().invoke(app, ["stability", str(spec), "--plant", str(plant),
                                   "--discretisation", "euler", "--out", str(tmp_path / "o")])
    assert res.exit_code == 2 and "expected tustin or zoh" in res.output
    assert not (tmp_path / "o").exists()


@pytest.mark.slow
def test_paper_loops_verdicts(tmp_path, monkeypatch):
    # PID is linear and stable; the four reset loops are not certified (H_beta fails: CgLp-PID
    # by margin, the others because the base linear loop is unstable) but every simulation
    # decays. Source: this project's analysis (docs/stability.md); the paper states no verdicts.
    # Run from elsewhere: the default specs must not depend on the working directory.
    monkeypatch.chdir(tmp_path)
    res = CliRunner().invoke(app, ["stability", "--samples", "32", "--out", str(tmp_path)])
    assert res.exit_code == 0, res.output
    rows = {r["name"]: r for r in csv.DictReader(
        (tmp_path / "stability" / "summary.csv").open())}
    assert rows["PID"]["verdict"] == "certified stable (linear)"
    for name in ("CgLp-PID (GFORE)", "CgLp-PI (GSORE)", "CLOC-PI 1", "CLOC-PI 2"):
        assert rows[name]["hbeta_feasible"] == "0"
        assert rows[name]["lmi_freq_agree"] == "1"
        assert rows[name]["verdict"] == "not certified; all simulations decay"
    for name in ("CgLp-PI (GSORE)", "CLOC-PI 1", "CLOC-PI 2"):
        assert rows[name]["base_linear_stable"] == "0"
