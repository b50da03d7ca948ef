"""Issue #9 item 9: CLI conventions. ``--version`` and ``-h``; boolean options shown as flags;
every command's help names the files it writes and where; ``cloc --help`` imports nothing heavy
(the time itself is a benchmark ratio in bench/bench_cli.py, not a timed test); the same display
name in every command's CSVs, file-safe only in file names."""

from __future__ import annotations

import csv
import json
import os
import re
import subprocess
import sys

import pytest

from .._reliability import CONFIGS, ROOT, cloc_env

#: Where each command writes (its --help must say so) and a file it writes there.
WRITES = {"bode": ("DIR/bode/", "summary.csv"), "simulate": ("DIR/simulate/", "metrics.csv"),
          "table2": ("DIR/table2/", "table2.csv"), "stability": ("DIR/stability/", "summary.csv"),
          "tune": ("DIR/tune/NAME/", "best.csv"), "export": ("DIR/export/", "summary.csv"),
          "campaign": ("DIR/campaign/NAME/", "table2.csv"),
          "predict": ("DIR/predict/", "summary.csv")}


def _commands() -> list[str]:
    """Every registered command (a new one must be added to WRITES)."""
    import typer.main

    from cloc_cli.cli import app

    return sorted(typer.main.get_command(app).commands)


COMMANDS = _commands()


def test_version(runner, cli_app):
    import cloc_cli

    res = runner.invoke(cli_app, ["--version"])
    assert res.exit_code == 0, res.output
    assert res.output.strip() == f"cloc {cloc_cli.__version__}"


@pytest.mark.parametrize("args", [["-h"], *[[c, "-h"] for c in COMMANDS]])
def test_short_help_option(args, runner, cli_app):
    res = runner.invoke(cli_app, args)
    assert res.exit_code == 0, res.output
    assert "Usage:" in res.output and "-h, --help" in res.output


def test_boolean_options_are_flags(runner, cli_app):
    """``--yes`` is a flag: shown without a value, and given without one."""
    res = runner.invoke(cli_app, ["tune", "-h"])
    line = next(ln for ln in res.output.splitlines() if ln.strip().startswith("--yes"))
    assert re.match(r"\s*--yes\s{2,}\S", line) and "<bool>" not in res.output, line
    assert "BOOLEAN" not in res.output


@pytest.mark.parametrize("command", COMMANDS)
def test_help_lists_the_files_written_and_where(command, runner, cli_app):
    res = runner.invoke(cli_app, [command, "-h"])
    assert res.exit_code == 0
    assert command in WRITES, f"add the new command {command!r} to WRITES"
    where, example = WRITES[command]
    text = " ".join(res.output.split())
    assert f"Writes {where}" in text and example in text, res.output


HEAVY = ("numba", "cvxpy", "distributed", "dask", "matplotlib", "control", "scipy")


def test_help_imports_nothing_heavy():
    """``cloc --help`` took 2.3 s warm: it imported numba kernels, python-control, matplotlib
    and scipy through every command module and the package root."""
    code = ("import sys\nfrom cloc_cli.cli import app\ntry:\n    app(['--help'])\n"
            "except SystemExit:\n    pass\nimport json\n"
            f"print(json.dumps(sorted(m for m in {HEAVY!r} if m in sys.modules)))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env=cloc_env(), cwd=ROOT, timeout=120)
    assert out.returncode == 0, out.stderr
    loaded = json.loads(out.stdout.strip().splitlines()[-1])
    assert loaded == [], f"cloc --help imported {loaded}"


BLAS_THREADS = ("import os, sys\n{pre}from cloc_cli.cli import app\nimport numpy\n"
                "from cloc_cli.simulation._blas import _openblas_controls\n"
                "print(sorted({{get() for get, _ in _openblas_controls()}}))")


@pytest.mark.skipif((os.cpu_count() or 1) < 2, reason="OpenBLAS starts one thread on one core")
@pytest.mark.parametrize("user, expected", [(None, [1]), ("2", [2])])
def test_the_cli_runs_one_blas_thread_unless_the_user_chose(user, expected):
    """At load 4 on 2 cores, OpenBLAS's per-core threads made ``cloc bode`` of the five paper
    loops 9.0 s wall and 7.5 s CPU instead of 1.7 s and 1.1 s: the CLI starts numpy with one
    BLAS thread, unless the user set a count (then theirs)."""
    env = cloc_env()
    for name in ("OPENBLAS_NUM_THREADS", "GOTO_NUM_THREADS", "OMP_NUM_THREADS"):
        env.pop(name, None)
    if user is not None:
        env["OMP_NUM_THREADS"] = user
    out = subprocess.run([sys.executable, "-c", BLAS_THREADS.format(pre="")],
                         capture_output=True, text=True, env=env, cwd=ROOT, timeout=120)
    assert out.returncode == 0, out.stderr
    counts = json.loads(out.stdout.strip().splitlines()[-1])
    if counts:  # an OpenBLAS build was found (none: numpy on another BLAS)
        assert counts == expected


def _names(path) -> list[str]:
    with open(path, newline="") as fh:
        return [row.get("name") or row.get("controller") for row in csv.DictReader(fh)]


def test_same_display_name_in_every_commands_csvs(tmp_path, runner, cli_app):
    """simulate wrote ``CgLp-PID_GFORE`` in metrics.csv where bode wrote ``CgLp-PID (GFORE)``:
    CSV cells carry the display name, file names the file-safe one."""
    spec = str(CONFIGS / "controllers" / "cglp_pid.yaml")
    out = tmp_path / "out"
    res = runner.invoke(cli_app, ["bode", "--no-figures", spec, "--freq", "150", "--out", str(out)])
    assert res.exit_code == 0, res.output
    res = runner.invoke(cli_app, ["simulate", spec, "--reference", "step", "--duration", "0.01",
                                  "--out", str(out)])
    assert res.exit_code == 0, res.output
    bode_names = _names(out / "bode" / "summary.csv")
    sim_names = _names(out / "simulate" / "step" / "metrics.csv")
    assert bode_names == sim_names == ["CgLp-PID (GFORE)"], (bode_names, sim_names)
    assert (out / "bode" / "CgLp-PID_GFORE.csv").is_file()
    assert (out / "simulate" / "step" / "CgLp-PID_GFORE.csv").is_file()
