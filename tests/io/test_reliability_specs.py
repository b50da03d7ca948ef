"""Issue #10 items 7-10 and issue #9 item 6: bad input is one line and exit 2, in bounded time
and memory; spec size, depth and alias expansion are bounded before validation; YAML 1.1
number forms are refused with their key path; an FRF file's two forms must agree; misspelled
keys get a suggestion; a spec of the wrong kind says what it is and which command takes it."""

from __future__ import annotations

import os
import subprocess

import numpy as np
import pytest

from .._reliability import (
    CONFIGS,
    CONTROLLER,
    PLANT,
    TUNE_BIG,
    TUNE_SMALL,
    assert_one_error_line,
    invoke_cloc,
    run_cloc,
    write,
)

ALIAS_BOMB = """\
name: bomb
a: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]
b: &b [*a,*a,*a,*a,*a,*a,*a,*a,*a]
c: &c [*b,*b,*b,*b,*b,*b,*b,*b,*b]
d: &d [*c,*c,*c,*c,*c,*c,*c,*c,*c]
e: &e [*d,*d,*d,*d,*d,*d,*d,*d,*d]
f: &f [*e,*e,*e,*e,*e,*e,*e,*e,*e]
g: &g [*f,*f,*f,*f,*f,*f,*f,*f,*f]
h: &h [*g,*g,*g,*g,*g,*g,*g,*g,*g]
i: &i [*h,*h,*h,*h,*h,*h,*h,*h,*h]
controller:
  blocks:
    - type: clegg
      gamma: *i
"""


def _bode(spec, tmp_path, *extra, timeout=60, memory_gb=2.0):
    return run_cloc("bode", "--no-figures",
                    spec, "--freq", "100", "--out", tmp_path / "out", *extra,
                    timeout=timeout, memory_gb=memory_gb)


def _no_artifacts(tmp_path):
    out = tmp_path / "out"
    return not out.exists() or not any(p.is_file() for p in out.rglob("*"))


# ----------------------------------------------------------------------------- item 7


def test_alias_bomb_is_refused_fast(tmp_path):
    """388 bytes of nested aliases took 3 min and 3 GB before a MemoryError traceback."""
    spec = write(tmp_path, "bomb.yaml", ALIAS_BOMB)
    assert spec.stat().st_size < 600
    res = _bode(spec, tmp_path, timeout=60, memory_gb=1.5)
    assert res.code == 2, (res.code, res.stderr[-2000:])
    assert res.seconds < 30
    line = assert_one_error_line(res.stderr, str(spec), "alias", only=True)
    assert len(line) < 400


def test_huge_file_is_refused_before_parsing(tmp_path):
    """A 50 MB list under an unknown key was still parsing after 300 s at 3.7 GB."""
    spec = tmp_path / "big.yaml"
    with spec.open("w") as fh:
        fh.write(CONTROLLER.format(name="big"))
        fh.write("junk: [")
        fh.write("1, " * (17 * 2**20))
        fh.write("1]\n")
    assert spec.stat().st_size > 50e6
    res = _bode(spec, tmp_path, timeout=60, memory_gb=1.5)
    assert res.code == 2, (res.code, res.stderr[-2000:])
    assert res.seconds < 30
    line = assert_one_error_line(res.stderr, str(spec), "MB", only=True)
    assert len(line) < 400


def test_deep_nesting_is_refused(tmp_path):
    """Lists nested 500 deep gave a RecursionError traceback."""
    spec = write(tmp_path, "deep.yaml", CONTROLLER.format(name="deep")
                 + "junk: " + "[" * 500 + "]" * 500 + "\n")
    res = _bode(spec, tmp_path)
    assert res.code == 2, (res.code, res.stderr[-2000:])
    assert_one_error_line(res.stderr, str(spec), "deep", only=True)


def test_frf_message_does_not_render_a_huge_cell(tmp_path, runner, cli_app):
    (tmp_path / "frf.csv").write_text("freq_hz,re,im\n1," + "9" * 100_000 + "x,0\n2,1,0\n")
    plant = write(tmp_path, "p.yaml", "plant:\n  type: frf\n  file: frf.csv\n")
    spec = write(tmp_path, "c.yaml", CONTROLLER.format(name="c"))
    res = runner.invoke(cli_app, ["bode", "--no-figures", str(spec), "--plant", str(plant), "--out",
                                  str(tmp_path / "out")])
    assert res.exit_code == 2, res.output[-2000:]
    line = assert_one_error_line(res.output, "row 2", only=True)
    assert len(line) < 400, len(line)


# ----------------------------------------------------------------------------- item 8


def test_clegg_gamma_minus_one_says_why(tmp_path, runner, cli_app):
    """``clegg gamma: -1`` gave a singular-matrix traceback."""
    spec = write(tmp_path, "c.yaml", "controller:\n  blocks:\n    - type: clegg\n"
                 "      gamma: -1\n")
    res = runner.invoke(cli_app, ["bode", "--no-figures",
                                  str(spec), "--out", str(tmp_path / "out")])
    assert res.exit_code == 2, res.output[-2000:]
    line = assert_one_error_line(res.output, str(spec), "controller.blocks[0].gamma", "-1",
                                 only=True)
    assert "integrator" in line and "periodic" in line, line
    assert _no_artifacts(tmp_path)


def test_raw_reset_integrator_with_a_rho_minus_one(tmp_path, runner, cli_app):
    """The same element given as raw matrices: an error line or invalid (empty) rows, never a
    traceback."""
    spec = write(tmp_path, "c.yaml", "controller:\n  blocks:\n    - type: reset_state_space\n"
                 "      A: [[0]]\n      B: [1]\n      C: [1]\n      a_rho: [-1]\n")
    res = runner.invoke(cli_app, ["bode", "--no-figures", str(spec), "--freq", "100", "--out",
                                  str(tmp_path / "out")])
    assert "Traceback" not in res.output and res.exit_code in (0, 2), res.output[-3000:]
    if res.exit_code == 2:
        assert_one_error_line(res.output, only=True)


def test_tiny_step_is_refused_before_allocating(tmp_path):
    """``--step 1e-9`` allocated 14.9 GiB before the "very large run" check."""
    # (2e9)^3 combinations without --yes; one axis of 2e9 values (16 GB) even with --yes.
    # In this process (the refusal, not the interpreter, is under test), allowed 2 GiB more
    # than it maps now: an allocation before the check fails as a MemoryError
    for text, extra in ((TUNE_BIG, ()), (TUNE_SMALL, ("--yes",))):
        spec = write(tmp_path, "t.yaml", text.format(name="t"))
        res = invoke_cloc("tune", spec, "--step", "1e-9", *extra, "--out", tmp_path / "out",
                          memory_gb=2.0)
        assert res.code == 2, (res.code, res.stderr[-2000:])
        assert_one_error_line(res.stderr, "--step", only=True)
    assert _no_artifacts(tmp_path)


def test_huge_bode_run_is_refused_by_its_memory_estimate(tmp_path):
    """``--points 1000000`` with harmonics 1..201 asked for 12 GiB."""
    harmonics = ",".join(str(k) for k in range(1, 202, 2))
    res = run_cloc("bode", "--no-figures",
                   CONFIGS / "controllers" / "cloc_pi_1.yaml", "--points", "1000000",
                   "--harmonics", harmonics, "--out", tmp_path / "out", timeout=120,
                   memory_gb=2.5)
    assert res.code == 2, (res.code, res.stderr[-2000:])
    assert res.seconds < 60
    assert_one_error_line(res.stderr, "GiB", only=True)
    assert _no_artifacts(tmp_path)


def _make_unwritable(folder):
    """Make ``folder`` unwritable even for root (``chattr +i``); returns an undo callable or
    None when this file system cannot do it."""
    if os.geteuid() != 0:
        folder.chmod(0o555)
        return lambda: folder.chmod(0o755)
    ok = subprocess.run(["chattr", "+i", str(folder)], capture_output=True).returncode == 0
    if not ok:
        return None
    return lambda: subprocess.run(["chattr", "-i", str(folder)], check=True)


def test_read_only_tune_folder(tmp_path):
    """A read-only ``<out>/tune/<name>`` gave a PermissionError traceback."""
    spec = write(tmp_path, "t.yaml", TUNE_SMALL.format(name="ro"))
    folder = tmp_path / "out" / "tune" / "ro"
    folder.mkdir(parents=True)
    undo = _make_unwritable(folder)
    if undo is None:
        pytest.skip("cannot make a folder unwritable here")
    try:
        res = invoke_cloc("tune", spec, "--workers", "1", "--out", tmp_path / "out")
    finally:
        undo()
    assert res.code == 2, (res.code, res.stderr[-2000:])
    assert_one_error_line(res.stderr, str(folder), only=True)


# ----------------------------------------------------------------------------- item 9


@pytest.mark.parametrize("text,meaning", [("0x10", "16"), ("1:30", "90"), ("1_000", "1000"),
                                          ("0o17", "15"), ("017", "15"), ("+1_0.5", "10.5"),
                                          ("0b11", "3"), ("1:30.5", "90.5")])
def test_yaml_1_1_number_forms_are_refused(text, meaning, tmp_path, runner, cli_app):
    """YAML 1.1 read ``0x10`` as 16, ``1:30`` as 90 (sexagesimal), ``1_000`` as 1000 silently."""
    spec = write(tmp_path, "c.yaml", "controller:\n  blocks:\n    - type: pi\n"
                 f"      f_i_hz: {text}\n")
    res = runner.invoke(cli_app, ["bode", "--no-figures",
                                  str(spec), "--out", str(tmp_path / "out")])
    assert res.exit_code == 2, res.output[-2000:]
    line = assert_one_error_line(res.output, str(spec), "controller.blocks[0].f_i_hz", text,
                                 only=True)
    assert meaning in line, line


# ----------------------------------------------------------------------------- item 10


def _frf(tmp_path, rows):
    (tmp_path / "frf.csv").write_text("freq_hz,re,im,mag_db,phase_deg\n"
                                      + "".join(",".join(repr(float(v)) for v in r) + "\n"
                                                for r in rows))
    return write(tmp_path, "p.yaml", "plant:\n  type: frf\n  file: frf.csv\n")


def _frf_rows(mag_db_offset=0.0):
    rows = []
    for f in (10.0, 100.0, 1000.0):
        g = 1 / (1j * 2 * np.pi * f) ** 2
        rows.append((f, g.real, g.imag, 20 * np.log10(abs(g)) + mag_db_offset,
                     float(np.degrees(np.angle(g)))))
    return rows


def test_frf_with_both_forms_that_disagree_is_refused(tmp_path, runner, cli_app):
    plant = _frf(tmp_path, _frf_rows(mag_db_offset=3.0))
    spec = write(tmp_path, "c.yaml", CONTROLLER.format(name="c"))
    res = runner.invoke(cli_app, ["bode", "--no-figures",
                                  str(spec), "--plant", str(plant), "--freq", "100",
                                  "--out", str(tmp_path / "out")])
    assert res.exit_code == 2, res.output[-2000:]
    assert_one_error_line(res.output, "frf.csv", "row 2", "mag_db", only=True)


# ----------------------------------------------------------------------------- issue 9 item 6


def test_misspelled_key_is_named_with_a_suggestion(tmp_path, runner, cli_app):
    spec = write(tmp_path, "c.yaml", "controller:\n  blocks:\n    - type: pi\n"
                 "      f_i_hzz: 15\n")
    res = runner.invoke(cli_app, ["bode", "--no-figures",
                                  str(spec), "--out", str(tmp_path / "out")])
    assert res.exit_code == 2
    line = assert_one_error_line(res.output, "controller.blocks[0].f_i_hzz", "f_i_hz'?",
                                 only=True)
    assert "did you mean" in line


def test_misspelled_top_level_key(tmp_path, runner, cli_app):
    spec = write(tmp_path, "c.yaml", "name: x\ncontroler:\n  blocks:\n    - type: clegg\n")
    res = runner.invoke(cli_app, ["bode", "--no-figures",
                                  str(spec), "--out", str(tmp_path / "out")])
    assert res.exit_code == 2
    assert_one_error_line(res.output, "controler", "did you mean 'controller'?", only=True)


@pytest.mark.parametrize("command,spec,fragments", [
    (["bode"], PLANT, ("plant spec", "--plant")),
    (["bode"], CONFIGS / "tuning" / "cloc_pi_1.yaml", ("tuning spec", "cloc tune")),
    (["bode"], CONFIGS / "experiments" / "spyder.yaml", ("experiment spec", "--experiment")),
    (["bode"], CONFIGS / "references.yaml", ("references", "experiment")),
    (["tune"], CONFIGS / "controllers" / "pid.yaml", ("controller spec", "cloc bode")),
    (["tune"], PLANT, ("plant spec", "--plant")),
    (["bode", str(CONFIGS / "controllers" / "pid.yaml"), "--plant"],
     CONFIGS / "controllers" / "pid.yaml", ("controller spec", "plant")),
    (["simulate", "--reference", "step", "--experiment"], PLANT, ("plant spec", "--plant")),
])
def test_spec_of_the_wrong_kind_says_what_it_is(command, spec, fragments, tmp_path, runner,
                                                 cli_app):
    res = runner.invoke(cli_app, [*command, str(spec), "--out", str(tmp_path / "out")])
    assert res.exit_code == 2, res.output[-2000:]
    assert_one_error_line(res.output, str(spec), *fragments, only=True)
