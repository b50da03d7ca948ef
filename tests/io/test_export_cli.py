"""`cloc export` end to end: artifacts, determinism, equality with a `cloc simulate` CSV, the
single-precision report, and bad input (exit 2, one line, nothing written)."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from cloc_cli.io.export.c import CCode
from cloc_cli.io.export.verify import compile_c, find_compiler

from ..conftest import CONFIGS

CGLP_PID = str(CONFIGS / "controllers" / "cglp_pid.yaml")
CLOC_1 = str(CONFIGS / "controllers" / "cloc_pi_1.yaml")
needs_cc = pytest.mark.skipif(find_compiler() is None, reason="no C compiler ($CC, cc, gcc, "
                              "clang) on PATH: the generated C cannot be compiled here")


def _rows(path):
    with path.open() as fh:
        return list(csv.DictReader(fh))


@needs_cc
def test_export_verify_files_and_determinism(tmp_path, runner, cli_app):
    outs = {}
    for tag in ("a", "b"):
        res = runner.invoke(cli_app, ["export", CGLP_PID, "--verify", "--reference", "3",
                                      "--out", str(tmp_path / tag)])
        assert res.exit_code == 0, res.output
        root = tmp_path / tag / "export"
        outs[tag] = {p.relative_to(root): p.read_bytes() for p in root.rglob("*") if p.is_file()}
    assert outs["a"] == outs["b"]
    names = {str(p) for p in outs["a"]}
    base = "CgLp-PID_GFORE/cglp_pid_gfore"
    assert names == {f"{base}.h", f"{base}.c", f"{base}.json", f"{base}_step.m",
                     "CgLp-PID_GFORE/verify.csv", "summary.csv"}
    check = _rows(tmp_path / "a" / "export" / "CgLp-PID_GFORE" / "verify.csv")[0]
    assert check["against"] == "kernel" and check["mismatches"] == "0"
    assert int(check["resets"]) > 1000 and float(check["max_abs_vs_kernel"]) == 0.0
    row = _rows(tmp_path / "a" / "export" / "summary.csv")[0]
    assert (row["n_states"], row["multiplies"], row["additions"]) == ("5", "36", "32")
    assert row["verified"] == "1" and int(row["text_bytes"]) > 0
    assert "bit for bit" in res.output


@needs_cc
def test_exported_files_equal_a_cloc_simulate_csv(tmp_path, runner, cli_app):
    """Independent path: the files on disk, compiled, driven with e = r - y_measured read back
    from `cloc simulate`'s CSV (the step: no feedforward, so <name>_step itself), reproduce its
    command column exactly."""
    res = runner.invoke(cli_app, ["simulate", CGLP_PID, "--reference", "step", "--out",
                                  str(tmp_path)])
    assert res.exit_code == 0, res.output
    res = runner.invoke(cli_app, ["export", CGLP_PID, "--format", "c", "--out", str(tmp_path)])
    assert res.exit_code == 0, res.output
    folder = tmp_path / "export" / "CgLp-PID_GFORE"
    code = CCode("cglp_pid_gfore", "double", (folder / "cglp_pid_gfore.h").read_text(),
                 (folder / "cglp_pid_gfore.c").read_text())
    rows = _rows(tmp_path / "simulate" / "step" / "CgLp-PID_GFORE.csv")
    r, ym, u = (np.array([float(row[k]) for row in rows]) for k in ("r", "y_measured", "u"))
    reset = np.array([row["reset"] == "1" for row in rows])
    lib = compile_c(code)
    assert lib.diagnostics == ""
    u_c, reset_c = lib.run(r - ym)
    assert np.array_equal(u_c, u) and np.array_equal(reset_c, reset) and reset.sum() > 10


def test_single_precision_prints_bound_and_advice(tmp_path, runner, cli_app):
    res = runner.invoke(cli_app, ["export", CLOC_1, "--precision", "single", "--format", "json",
                                  "--out", str(tmp_path / "a")])
    assert res.exit_code == 0, res.output
    assert "single precision against the double-precision kernel over 4 runs" in res.output
    assert "badly conditioned" in res.output and "--coordinates cascade" in res.output
    rows = _rows(tmp_path / "a" / "export" / "CLOC-PI_1" / "single_precision.csv")
    assert {r["coordinates"] for r in rows} == {"simulation", "cascade"} and len(rows) == 8
    res = runner.invoke(cli_app, ["export", CLOC_1, "--precision", "single", "--coordinates",
                                  "cascade", "--format", "json", "--out", str(tmp_path / "b")])
    assert res.exit_code == 0 and "badly conditioned" not in res.output


@needs_cc
def test_pure_mass_plant(tmp_path, runner, cli_app):
    """Not the Spyder model: kp solved against 1/(2 s^2); still bit for bit."""
    plant = tmp_path / "mass.yaml"
    plant.write_text("name: mass\nplant:\n  type: transfer_function\n  num: [1]\n"
                     "  den: [2, 0, 0]\n  output_unit: m\n")
    res = runner.invoke(cli_app, ["export", CGLP_PID, "--plant", str(plant), "--verify",
                                  "--reference", "step", "--out", str(tmp_path)])
    assert res.exit_code == 0, res.output
    assert "plant: mass" in (tmp_path / "export" / "CgLp-PID_GFORE" /
                             "cglp_pid_gfore.c").read_text()


@pytest.mark.parametrize("args,needle", [
    (["--format", "pdf"], "--format"),
    (["--precision", "half"], "--precision"),
    (["--coordinates", "modal"], "--coordinates"),
    (["--discretisation", "euler"], "--discretisation"),
    (["--sample-rate", "-1"], "--sample-rate"),
    (["--sample-rate", "nan"], "--sample-rate"),
    (["--verify", "--format", "json"], "--verify"),
    (["--precision", "single", "--reference", "nope"], "references"),
])
def test_bad_input_exit_2_nothing_written(tmp_path, runner, cli_app, args, needle):
    res = runner.invoke(cli_app, ["export", CGLP_PID, *args, "--out", str(tmp_path)])
    assert res.exit_code == 2, res.output
    lines = [ln for ln in res.output.splitlines() if ln.startswith("error:")]
    assert len(lines) == 1 and needle in lines[0], res.output
    assert not (tmp_path / "export").exists()


def test_no_plant_no_compiler(tmp_path, runner, cli_app, monkeypatch):
    spec = tmp_path / "clegg.yaml"
    spec.write_text("name: clegg\ncontroller:\n  kp: 2.0\n  blocks:\n    - type: clegg\n")
    res = runner.invoke(cli_app, ["export", str(spec), "--precision", "single", "--out",
                                  str(tmp_path)])
    assert res.exit_code == 0, res.output
    assert "no plant, so the single-precision error bound was not measured" in res.output
    res = runner.invoke(cli_app, ["export", str(spec), "--verify", "--out", str(tmp_path / "v")])
    assert res.exit_code == 2 and "expected a model plant for --verify" in res.output
    monkeypatch.setattr("cloc_cli.io.export.verify.find_compiler", lambda: None)
    res = runner.invoke(cli_app, ["export", CGLP_PID, "--verify", "--out", str(tmp_path / "w")])
    assert res.exit_code == 2 and "expected a C compiler" in res.output
    assert not (tmp_path / "v").exists() and not (tmp_path / "w").exists()


@needs_cc
def test_zoh_divergence_and_sample_rate_override(tmp_path, runner, cli_app):
    """The ZOH CLOC-PI loop diverges on the step (docs/simulate.md): said, and the samples up
    to there still match; --sample-rate re-discretises (20 kHz: T = 5e-5 s in the header)."""
    exact = str(CONFIGS / "experiments" / "spyder_exact.yaml")  # the exact-model loop
    res = runner.invoke(cli_app, ["export", CLOC_1, "--discretisation", "zoh", "--verify",
                                  "--experiment", exact,
                                  "--reference", "step", "--format", "c", "--out",
                                  str(tmp_path / "a")])
    assert res.exit_code == 0, res.output
    assert "diverged at t =" in res.output and "bit for bit" in res.output
    res = runner.invoke(cli_app, ["export", CGLP_PID, "--sample-rate", "20000", "--verify",
                                  "--reference", "step", "--format", "c", "--out",
                                  str(tmp_path / "b")])
    assert res.exit_code == 0, res.output
    header = (tmp_path / "b" / "export" / "CgLp-PID_GFORE" / "cglp_pid_gfore.h").read_text()
    assert "#define CGLP_PID_GFORE_SAMPLE_TIME 5e-05 /* s */" in header


def test_identifier_collision(tmp_path, runner, cli_app):
    for stem, name in (("a", "CLOC PI"), ("b", "cloc-pi")):
        (tmp_path / f"{stem}.yaml").write_text(
            f"name: {name}\ncontroller:\n  kp: 1.0\n  blocks:\n    - type: clegg\n")
    res = runner.invoke(cli_app, ["export", str(tmp_path / "a.yaml"), str(tmp_path / "b.yaml"),
                                  "--out", str(tmp_path)])
    assert res.exit_code == 2 and "distinct identifiers" in res.output
    assert not (tmp_path / "export").exists()
