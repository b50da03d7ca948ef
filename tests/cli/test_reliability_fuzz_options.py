"""Issue 22 ("What it must show"): the fuzz test extended to ``cloc predict`` and ``cloc export``
options and to the names of the specs they write. Random option values (valid, edge and
nonsense) and mutated spec names must end with exit 0 (and then every file the command says it
wrote exists) or with exit 2 and one ``error:`` line (and then no partial output), never a
traceback, within a CPU-time and memory bound per run.

In-process (typer's CliRunner): the test is about the options, not the process. Deterministic:
hypothesis runs derandomised with no example database. ``make test`` runs a few draws of each
(a few seconds); the ``slow`` variants draw many more. Work that is legitimately long but
bounded (``--points 2000`` exact orbits, the default 16 validation frequencies, the four
Table II runs of ``--precision single``, ``--references``) is kept out of the draws: the other
tests cover its bounds; here every run stays small so that a refusal that is missing shows as a
time or memory failure.
"""

from __future__ import annotations

import re
import resource
import shutil
import time
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from .._reliability import CONFIGS, assert_one_error_line
from .._voicecoil import CGLP_PID, CLOC_PI, EXPERIMENT, PID, PLANT, write_frf

#: Bounds per run: CPU time of this process (s; the machine is shared, wall time is not a
#: measure) and growth of its peak RSS (MiB).
MAX_CPU_SECONDS = 20.0
MAX_RSS_GROWTH_MIB = 1500.0
FAST = settings(derandomize=True, database=None, deadline=None, max_examples=5,
                suppress_health_check=[HealthCheck.too_slow,
                                       HealthCheck.function_scoped_fixture])
SLOW = settings(FAST, max_examples=60)

#: Stand-ins replaced by paths of the test's folder: a measured FRF of the voice-coil stage, a
#: missing file, and a file that is not a spec.
FRF, MISSING, NOT_A_SPEC = "<frf>", "<missing>", "<not-a-spec>"
PLANTS = [str(PLANT), str(CONFIGS / "plant" / "spyder.yaml"), FRF, MISSING, NOT_A_SPEC,
          "/dev/zero", str(CLOC_PI)]
EXPERIMENTS = [str(EXPERIMENT), str(CONFIGS / "experiments" / "spyder.yaml"), MISSING,
               NOT_A_SPEC, "/dev/null", str(PLANT)]

#: ``cloc predict`` options and values. A flag is a value of None; ``--validate`` always comes
#: with one validation frequency (the default sixteen are long, bounded work).
PREDICT_OPTIONS = {
    "--freq": ["150", "5", "80", "1e-5", "1e-9", "1e-300", "0", "-5", "nan", "inf", "1e300",
               "abc", "7e3", "0.001", "4000", ""],
    "--points": ["2", "3", "1", "0", "-3", "abc", "2001", "1e3", str(10**12)],
    "--fmin": ["1", "0", "-1", "1e-300", "nan", "3000", "abc", "1e-6"],
    "--fmax": ["2000", "1", "0.5", "1e300", "inf", "nan", "1e5"],
    "--method": ["auto", "exact", "hosisf", "HOSISF", "", "newton"],
    "--max-harmonic": ["1", "3", "99", "0", "-1", "10001", "10002", "abc", "2.5", "1001"],
    "--harmonics": ["1", "1,3,5", "0", "-1", "x", "1,,3", "10001", "1,10001", "2,4", "",
                    "3,3,1", "1;3"],
    "--input": ["reference", "disturbance", "plant", ""],
    "--validate": ["150", "80", "1e-5", "0", "nan", "-1", "2e4", "abc", "4000"],
    "--sample-rate": ["8000", "1e4", "2500", "0", "-1", "nan", "inf", "1e9", "2e6", "1",
                      "abc", "1e-300", "1e6"],
    "--workers": ["1", "2", "0", "-1", "513", "abc", "1.5"],
    "--plant": PLANTS,
    "--experiment": EXPERIMENTS,
}
#: ``cloc export`` options and values (``--reference step`` unless drawn: one short run).
EXPORT_OPTIONS = {
    "--sample-rate": ["8000", "1e4", "2500", "1", "150", "1e7", "1e8", "0", "-1", "nan", "inf",
                      "1e300", "abc", "1e-300"],
    "--discretisation": ["tustin", "zoh", "euler", "", "TUSTIN"],
    "--format": ["c", "json", "matlab", "C", "python", ""],
    "--precision": ["double", "single", "half", ""],
    "--coordinates": ["simulation", "cascade", "modal", ""],
    "--verify": [None],
    "--reference": ["step", "1", "steady", "9", "", "../x", "step"],
    "--seed": ["0", "1", "-1", "9223372036854775808", "abc", "1e3", "7"],
    "--plant": PLANTS,
    "--experiment": EXPERIMENTS,
}
SPECS = [PID, CGLP_PID, CLOC_PI]
#: Spec names: fixed artifact names, the verification driver's, path-like, C-comment trigraphs,
#: empty, long, non-ASCII, reserved on other systems, differing in case only.
NAMES = ["summary", "summary.csv", "SUMMARY", "cloc_verify", "verify", "x/../y", "../up",
         "??/", "a" * 300, "", " ", "résumé", "名前", "CON", ".", "..", "-rf", "a\tb", "x.y",
         "overview", "resets_x", "x", "validation", "1", "'quoted'", "a*/b", "#define"]


def _peak_rss_mib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # Linux: KiB


def _paths(value: str | None, folder: Path) -> str | None:
    if value == FRF:
        return str(write_frf(folder / "frf", points=200))
    if value == MISSING:
        return str(folder / "missing.yaml")
    if value == NOT_A_SPEC:
        (folder / "notes.yaml").write_text("just: [a, list\n")
        return str(folder / "notes.yaml")
    return value


def _invoke(args: list[str], out: Path, command: str) -> None:
    """Run ``cloc <args>`` in process; check the exit-0-or-one-line contract and the bounds."""
    from typer.testing import CliRunner

    from cloc_cli.cli import app

    rss0 = _peak_rss_mib()
    t0 = time.process_time()
    res = CliRunner().invoke(app, [*args, "--out", str(out)])
    seconds = time.process_time() - t0
    where = out / command
    assert res.exit_code in (0, 2), (args, res.output[-800:], res.exception)
    if res.exit_code == 2 and "Usage: " in res.output:  # click's own contract for bad syntax
        assert "Traceback" not in res.output
        assert sum(ln.startswith("Error: ") for ln in res.output.splitlines()) == 1
    elif res.exit_code == 2:
        assert_one_error_line(res.output, only=False)
        assert len([ln for ln in res.output.splitlines() if ln.startswith("error: ")][0]) \
            < 2500
        assert not where.exists() or not any(where.iterdir()), (args, res.output[-300:])
    else:
        wrote = re.search(r"wrote (\d+) files to", res.output)
        assert wrote, res.output[-300:]
        files = [p for p in where.rglob("*") if p.is_file()]
        assert int(wrote.group(1)) == len(files), (args, sorted(files))
    assert seconds < MAX_CPU_SECONDS, (args, seconds)
    assert _peak_rss_mib() - rss0 < MAX_RSS_GROWTH_MIB, args
    shutil.rmtree(out, ignore_errors=True)


def _draw_options(table: dict, data: st.DataObject, folder: Path, max_size: int) -> list[str]:
    args: list[str] = []
    for flag in data.draw(st.lists(st.sampled_from(sorted(table)), max_size=max_size,
                                   unique=True)):
        value = _paths(data.draw(st.sampled_from(table[flag])), folder)
        if flag == "--validate":
            args += ["--validate", "--validate-freq", value]
        elif value is None:
            args.append(flag)
        else:
            args += [flag, value]
    return args


def _predict_args(data: st.DataObject, folder: Path, max_size: int) -> list[str]:
    spec = data.draw(st.sampled_from(SPECS))
    options = _draw_options(PREDICT_OPTIONS, data, folder, max_size)
    if "--freq" not in options and "--points" not in options:  # one small grid by default
        options += ["--freq", "150"]
    if "--points" in options and "--freq" not in options and "--method" not in options:
        options += ["--method", "hosisf"]  # a grid of exact orbits is long, bounded work
    return ["predict", str(spec), *options]


def _export_args(data: st.DataObject, folder: Path, max_size: int) -> list[str]:
    spec = data.draw(st.sampled_from(SPECS))
    options = _draw_options(EXPORT_OPTIONS, data, folder, max_size)
    if "--reference" not in options:
        options += ["--reference", "step"]
    if "--experiment" not in options:
        options += ["--experiment", str(EXPERIMENT)]
    return ["export", str(spec), *options]


@FAST
@given(data=st.data())
def test_random_predict_options(data, tmp_path_factory):
    folder = tmp_path_factory.mktemp("predict")
    _invoke(_predict_args(data, folder, 3), folder / "out", "predict")


@FAST
@given(data=st.data())
def test_random_export_options(data, tmp_path_factory):
    folder = tmp_path_factory.mktemp("export")
    _invoke(_export_args(data, folder, 3), folder / "out", "export")


def _named(folder: Path, spec: Path, name: str, i: int) -> Path:
    """``spec`` with its ``name:`` replaced (relative paths resolved as from the original)."""
    text = spec.read_text()
    quoted = "'" + name.replace("'", "''") + "'"
    text = re.sub(r"^name:.*$", lambda m: f"name: {quoted}", text, count=1, flags=re.M)
    text = text.replace("plant: plant.yaml", f"plant: {PLANT}")
    path = folder / f"spec{i}.yaml"
    path.write_text(text)
    return path


@FAST
@given(names=st.lists(st.sampled_from(NAMES), min_size=1, max_size=2),
       command=st.sampled_from(["predict", "export"]), data=st.data())
def test_random_spec_names(names, command, data, tmp_path_factory):
    """Names equal to fixed artifacts, to each other (``x`` and ``resets_x``), path-like or odd:
    distinct files or one line, and the count printed is the count written."""
    folder = tmp_path_factory.mktemp("names")
    specs = [str(_named(folder, data.draw(st.sampled_from(SPECS)), n, i))
             for i, n in enumerate(names)]
    if command == "predict":
        args = ["predict", *specs, "--freq", "150", "--method", "hosisf"]
    else:
        args = ["export", *specs, "--experiment", str(EXPERIMENT), "--reference", "step",
                *(["--verify"] if data.draw(st.booleans()) else [])]
    _invoke(args, folder / "out", command)


@pytest.mark.slow
@SLOW
@given(data=st.data())
def test_random_predict_options_many(data, tmp_path_factory):
    folder = tmp_path_factory.mktemp("predict")
    _invoke(_predict_args(data, folder, 5), folder / "out", "predict")


@pytest.mark.slow
@SLOW
@given(data=st.data())
def test_random_export_options_many(data, tmp_path_factory):
    folder = tmp_path_factory.mktemp("export")
    _invoke(_export_args(data, folder, 5), folder / "out", "export")


# ------------------------------------------------------------- defects the fuzz found (issue 22)

def _run(args):
    from typer.testing import CliRunner

    from cloc_cli.cli import app

    return CliRunner().invoke(app, args)


def test_frf_range_names_the_option_that_gave_the_frequencies(tmp_path):
    """Found by the fuzz: a frequency outside a measured FRF's range said ``error: --omega:``
    (an option cloc predict does not have), after loading every loop; now ``--freq`` (or
    ``--fmin/--fmax`` for the grid), before any work."""
    frf = str(write_frf(tmp_path / "frf", points=200))
    out = str(tmp_path / "out")
    res = _run(["predict", str(CLOC_PI), "--plant", frf, "--freq", "1e-5", "--out", out])
    assert res.exit_code == 2
    line = assert_one_error_line(res.output, "--freq: expected input frequencies inside the "
                                 "measured FRF range", "found 1e-05 Hz")
    assert "--omega" not in line
    res = _run(["predict", str(CLOC_PI), "--plant", frf, "--fmin", "0.1", "--points", "2",
                "--out", out])
    assert_one_error_line(res.output, "--fmin/--fmax: expected input frequencies inside")
    assert not (tmp_path / "out" / "predict").exists()


def test_a_linear_loop_draws_without_raw_warnings():
    """Found by the fuzz: ``cloc predict voicecoil/pid.yaml --freq 150`` printed matplotlib's
    raw ``UserWarning: Data has no positive values`` (two source lines) on stderr: the overview's
    log axis of resets per period had no positive value for a linear loop (no resets). Also
    a validation without any row (no simulated steady state) drew singular limits and an empty
    legend."""
    import warnings

    import matplotlib

    matplotlib.use("Agg")
    from cloc_cli.api.predict import predict
    from cloc_cli.plotting.predict import plot_validation
    from cloc_cli.steady.validation import Validation

    res = predict([PID], freq=[150])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        res.plot()
        plot_validation([Validation("x", [], [None], {1e4: [None], 1e6: [None]})])
