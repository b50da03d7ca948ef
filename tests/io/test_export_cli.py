"""`cloc export` end to end: artifacts, determinism, equality with a `cloc simulate` CSV, the
single-precision report, and bad input (exit 2, one line, nothing written)."""

from __future__ import annotations

import csv
import re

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


# --------------------------------------------------------------------------------------------
# the voice-coil stage (issues 19 and 22): a user's plant in nm and A, 8 kHz, +-3 A


def _vc_experiment(tmp_path, **saturation):
    """The voice-coil experiment spec with another saturation section, paths made absolute."""
    from .. import _voicecoil as vc

    text = vc.EXPERIMENT.read_text().replace("../../references.yaml",
                                             str(CONFIGS / "references.yaml"))
    text = text.replace("truth: plant.yaml", f"truth: {vc.PLANT}").replace(
        "model: plant.yaml", f"model: {vc.PLANT}")
    lines = "".join(f"  {k}: {v}\n" for k, v in saturation.items())
    text = text.replace("  anti_windup: none\n  blocks_reset: false\n", lines)
    path = tmp_path / "experiment.yaml"
    path.write_text(text)
    return path


@needs_cc
def test_voicecoil_anti_windup_exported_or_refused(tmp_path, runner, cli_app):
    """anti_windup: clamping on the voice-coil stage: the header says so (it said "none"
    before), --verify is bit for bit; cascade coordinates are refused naming the option."""
    from .. import _voicecoil as vc

    exp = _vc_experiment(tmp_path, anti_windup="clamping", blocks_reset="true")
    res = runner.invoke(cli_app, ["export", str(vc.PID), "--experiment", str(exp), "--verify",
                                  "--reference", "step", "--out", str(tmp_path / "a")])
    assert res.exit_code == 0, res.output
    header = (tmp_path / "a" / "export" / "VC_PID" / "vc_pid.h").read_text()
    header = re.sub(r"\n \*\s+", " ", header)  # unwrap the comment lines
    assert "anti-windup: clamping of the integrator states" in header
    assert "anti-windup: none" not in header
    row = _rows(tmp_path / "a" / "export" / "summary.csv")[0]
    assert row["anti_windup"] == "clamping" and row["verified"] == "1"
    res = runner.invoke(cli_app, ["export", str(vc.PID), "--experiment", str(exp),
                                  "--coordinates", "cascade", "--out", str(tmp_path / "b")])
    lines = [ln for ln in res.output.splitlines() if ln.startswith("error:")]
    assert res.exit_code == 2 and len(lines) == 1 and "--coordinates" in lines[0], res.output
    assert not (tmp_path / "b").exists()


def test_voicecoil_units_in_the_first_lines(tmp_path, runner, cli_app):
    """K_p per the plant's output unit (A/nm) and e's unit in the header's first lines; the
    summary's kp is the library's gain (A/m) times 1e-9."""
    from cloc_cli.io.specs import load_controller

    from .. import _voicecoil as vc

    res = runner.invoke(cli_app, ["export", str(vc.PID), "--experiment", str(vc.EXPERIMENT),
                                  "--format", "c", "--out", str(tmp_path)])
    assert res.exit_code == 0, res.output
    head = (tmp_path / "export" / "VC_PID" / "vc_pid.h").read_text().splitlines()[:6]
    assert any("input e = r - y in m (metres)" in ln and "output unit is nm" in ln
               for ln in head), head
    row = _rows(tmp_path / "export" / "summary.csv")[0]
    kp_m = load_controller(vc.PID).gain()
    assert row["kp_unit"] == "A/nm" and float(row["kp"]) == kp_m * 1e-9
    assert f"K_p: {kp_m * 1e-9!r} A per nm" in (tmp_path / "export" / "VC_PID" /
                                                 "vc_pid.c").read_text()


def test_voicecoil_feedforward_message_says_what_to_change(tmp_path, runner, cli_app):
    """--plant with a relative-degree-4 model and the stage's 3 feedforward poles: one line
    naming the experiment file, the key and what to change."""
    from .. import _voicecoil as vc

    plant = tmp_path / "reldeg4.yaml"
    plant.write_text("name: reldeg4\nplant:\n  type: transfer_function\n  num: [1.0e+10]\n"
                     "  den: [3.127197e-8, 7.270041e-6, 1.000816e+0, 6.457718e+0, "
                     "2.467401e+4]\n  output_unit: nm\n  input_unit: A\n")
    res = runner.invoke(cli_app, ["export", str(vc.PID), "--plant", str(plant), "--experiment",
                                  str(vc.EXPERIMENT), "--verify", "--out", str(tmp_path / "o")])
    lines = [ln for ln in res.output.splitlines() if ln.startswith("error:")]
    assert res.exit_code == 2 and len(lines) == 1, res.output
    for needle in ("experiment.yaml", "feedforward.poles_hz", "at least 5", "--experiment",
                   "feedforward.type: none"):
        assert needle in lines[0], lines[0]


@pytest.mark.parametrize("args,code,needle", [
    (["--sample-rate", "1"], 0, "warning: VC PID: the sample rate 1 Hz (--sample-rate) puts "
     "the Nyquist frequency 0.5 Hz at or below the 80 Hz crossover"),
    (["--sample-rate", "1", "--verify"], 2, "error: --sample-rate: expected at least 2 samples"),
    (["--sample-rate", "1e300"], 2, "error: --sample-rate: expected a sample rate"),
    (["--sample-rate", "1e7", "--verify"], 2, "GiB and"),
])
def test_sample_rate_bounds(tmp_path, runner, cli_app, args, code, needle):
    """Issue 22.17 / 22.6: below crossover warned; too few samples and too many refused up
    front, naming --sample-rate (the last with the estimate, before any allocation)."""
    from .. import _voicecoil as vc

    res = runner.invoke(cli_app, ["export", str(vc.PID), "--experiment", str(vc.EXPERIMENT),
                                  "--format", "c", *args, "--out", str(tmp_path)])
    assert res.exit_code == code and needle in res.output, res.output
    assert (tmp_path / "export").exists() == (code == 0)


def test_update_rounding_to_identity_refused():
    """A sample time so short that PHI rounds to I (the experiment's own rate: 1e300 Hz)."""
    import dataclasses

    from cloc_cli.api.export import export
    from cloc_cli.errors import SpecError
    from cloc_cli.io.specs import load_experiment

    from .. import _voicecoil as vc

    exp = dataclasses.replace(load_experiment(vc.EXPERIMENT), sample_time=1e-300)
    with pytest.raises(SpecError, match="PHI rounds to I") as err:
        export(vc.PID, experiment=exp, formats="json")
    assert err.value.key_path == "sample_rate_hz"


def test_name_like_an_export_file(tmp_path, runner, cli_app):
    """`name: summary.csv` (its folder would replace summary.csv): refused up front, naming the
    spec's name, nothing written."""
    spec = tmp_path / "s.yaml"
    spec.write_text("name: summary.csv\ncontroller:\n  kp: 1.0\n  blocks:\n    - type: clegg\n")
    res = runner.invoke(cli_app, ["export", str(spec), "--out", str(tmp_path / "o")])
    lines = [ln for ln in res.output.splitlines() if ln.startswith("error:")]
    assert res.exit_code == 2 and len(lines) == 1 and "name" in lines[0], res.output
    assert "summary.csv" in lines[0] and "folder there" not in lines[0]
    assert not (tmp_path / "o").exists()


def test_library_equals_cli(tmp_path, runner, cli_app):
    """cloc_cli.api.export.export(...) gives the CLI's files (bytes) and rows."""
    from cloc_cli.api.export import export

    from .. import _voicecoil as vc

    res = runner.invoke(cli_app, ["export", str(vc.CGLP_PID), "--experiment",
                                  str(vc.EXPERIMENT), "--out", str(tmp_path / "cli")])
    assert res.exit_code == 0, res.output
    result = export([vc.CGLP_PID], experiment=vc.EXPERIMENT)
    paths = result.save(tmp_path / "lib")
    assert len(paths) == 5 and f"wrote {len(paths)} files" in res.output
    cli_root, lib_root = tmp_path / "cli" / "export", tmp_path / "lib" / "export"
    files = sorted(p.relative_to(cli_root) for p in cli_root.rglob("*") if p.is_file())
    assert files == sorted(p.relative_to(lib_root) for p in lib_root.rglob("*") if p.is_file())
    for f in files:
        assert (cli_root / f).read_bytes() == (lib_root / f).read_bytes(), f
    assert result.rows()[0]["identifier"] == "vc_cglp_pid"
    assert "vc_cglp_pid" in repr(result)


def test_experiment_rate_1e9_refused_with_estimate():
    """Issue 22.6: an experiment's `sample_rate_hz: 1e9` with recorded runs was a 7.55 GiB
    _ArrayMemoryError traceback; now one SpecError on that key with the estimate, before any
    allocation."""
    import dataclasses

    from cloc_cli.api.export import export
    from cloc_cli.errors import SpecError
    from cloc_cli.io.specs import load_experiment

    from .. import _voicecoil as vc

    exp = dataclasses.replace(load_experiment(vc.EXPERIMENT), sample_time=1e-9)
    with pytest.raises(SpecError, match=r"about [0-9.]+ GiB") as err:
        export(vc.PID, experiment=exp, precision="single", formats="json")
    assert err.value.key_path == "sample_rate_hz" and err.value.file.endswith("experiment.yaml")
