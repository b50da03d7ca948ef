"""`cloc simulate` / `cloc table2` end to end: contents, determinism, divergence reporting."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from ..conftest import CONFIGS

PID = str(CONFIGS / "controllers" / "pid.yaml")
EXACT = str(CONFIGS / "experiments" / "spyder_exact.yaml")  # truth = model, no limits


def _rows(path):
    with path.open() as fh:
        return list(csv.DictReader(fh))


def test_same_seed_byte_identical_other_seed_different(tmp_path, runner, cli_app):
    outs = {}
    for tag, seed in (("a", "3"), ("b", "3"), ("c", "4")):
        res = runner.invoke(cli_app, ["simulate", PID, "--reference", "steady", "--duration",
                                      "0.05", "--seed", seed, "--experiment", EXACT,
                                      "--out", str(tmp_path / tag)])
        assert res.exit_code == 0, res.output
        outs[tag] = (tmp_path / tag / "simulate" / "steady" / "PID.csv").read_bytes()
    assert outs["a"] == outs["b"]
    assert outs["a"] != outs["c"]
    rows = _rows(tmp_path / "a" / "simulate" / "steady" / "PID.csv")
    assert list(rows[0]) == ["t", "r", "y", "y_measured", "e", "u", "reset"]
    assert len(rows) == 500
    y = np.array([float(r["y"]) for r in rows])
    ym = np.array([float(r["y_measured"]) for r in rows])
    e = np.array([float(r["e"]) for r in rows])
    # e is taken on the quantised true position (100 nm counts), without the noise
    np.testing.assert_allclose(e / 1e-7, np.round(e / 1e-7), atol=1e-6)
    np.testing.assert_allclose(-e, 1e-7 * np.floor(y / 1e-7 + 0.5), atol=1e-15)
    # y_measured - y_q is exactly the injected noise: the seeded draw of the experiment spec
    from cloc_cli.io.specs import load_experiment
    from cloc_cli.simulation.experiment import sensor_noise

    noise = sensor_noise(load_experiment(EXACT), 500, 3)
    np.testing.assert_allclose(ym + e, noise, rtol=0, atol=1e-15)
    assert np.max(np.abs(noise)) <= 2e-6 < 4 * np.std(noise)  # uniform in [-2, 2] um


def test_unstable_loop_reported_not_written(tmp_path, runner, cli_app):
    spec = tmp_path / "hot_pid.yaml"
    spec.write_text(
        f"name: hot PID\nplant: {CONFIGS / 'plant' / 'spyder.yaml'}\n"
        "controller:\n  kp: 4.0e+6\n  blocks:\n    - {type: pi, f_i_hz: 15}\n"
        "    - {type: lead_lag, f_d_hz: 16.43, f_t_hz: 1369.3}\n"
        "    - {type: lowpass1, f_hz: 1500}\n")
    res = runner.invoke(cli_app, ["simulate", str(spec), PID, "--reference", "step",
                                  "--experiment", EXACT, "--out", str(tmp_path)])
    assert res.exit_code == 0, res.output
    assert "hot PID: diverged at t = " in res.output
    folder = tmp_path / "simulate" / "step"
    assert not (folder / "hot_PID.csv").exists()
    assert (folder / "PID.csv").exists()
    text = (folder / "metrics.csv").read_text()
    assert "nan" not in text.lower() and "inf" not in text.lower()
    rows = {r["name"]: r for r in _rows(folder / "metrics.csv")}
    assert rows["hot PID"]["status"] == "diverged"  # display names in CSVs (issue #9 item 9)
    assert 0 < float(rows["hot PID"]["diverged_at_s"]) < 0.08
    assert rows["hot PID"]["rms_error_nm"] == ""
    assert rows["PID"]["status"] == "ok"
    assert (folder / "step_responses.png").stat().st_size > 1000


def test_simulate_warns_on_unstable_base_linear_loop(tmp_path, runner, cli_app):
    spec = str(CONFIGS / "controllers" / "cglp_pi.yaml")
    res = runner.invoke(cli_app, ["simulate", spec, "--reference", "3", "--duration", "0.05",
                                  "--out", str(tmp_path)])
    assert res.exit_code == 0, res.output
    assert "warning: CgLp-PI (GSORE): the base linear closed loop is unstable" in res.output


def test_bad_reference_and_duration_are_errors(tmp_path, runner, cli_app):
    res = runner.invoke(cli_app, ["simulate", PID, "--reference", "7", "--out", str(tmp_path)])
    assert res.exit_code == 2
    assert "expected a reference one of" in res.output
    res = runner.invoke(cli_app, ["simulate", PID, "--reference", "3", "--duration", "-1",
                                  "--out", str(tmp_path)])
    assert res.exit_code == 2
    assert "--duration: expected a positive duration" in res.output
    assert not (tmp_path / "simulate").exists()


def test_table2_end_to_end(tmp_path, runner, cli_app):
    res = runner.invoke(cli_app, ["table2", "--experiment", EXACT, "--out", str(tmp_path)])
    assert res.exit_code == 0, res.output
    folder = tmp_path / "table2"
    rows = _rows(folder / "table2.csv")
    assert list(rows[0]) == ["controller", "ref1_rms_nm", "ref1_max_nm", "ref2_rms_nm",
                             "ref2_max_nm", "ref3_rms_nm", "ref3_max_nm", "steady_max_nm",
                             "kp", "kp_unit", "kp_source"]
    assert {r["kp_unit"] for r in rows} == {"command/um"}
    assert all("on plant 'spyder'" in r["kp_source"] for r in rows)
    assert [r["controller"] for r in rows] == ["PID", "CgLp-PID (GFORE)", "CgLp-PI (GSORE)",
                                               "CLOC-PI 1", "CLOC-PI 2"]
    # With 100 nm quantisation and the model-inverse feedforward the error is the quantisation
    # error shaped by the loop: the RMS of a uniform 100 nm quantiser is 100/sqrt(12) = 28.9 nm and
    # the max about one count (100 nm); reset loops add their harmonics (up to ~2x).
    for r in rows:
        assert 15 < float(r["ref1_rms_nm"]) < 60, r
        assert 50 < float(r["ref1_max_nm"]) < 200, r
        assert 15 < float(r["ref3_rms_nm"]) < 120, r
        # steady state: +-2 um uniform sensor noise through the loop
        assert 100 <= float(r["steady_max_nm"]) <= 6000, r
    metrics = _rows(folder / "metrics.csv")
    assert {m["status"] for m in metrics} == {"ok"}  # Tustin controller: every loop runs
    cmp = _rows(folder / "table2_vs_paper.csv")
    assert float(cmp[0]["paper_ref1_rms_nm"]) == 154.97  # Table II of the paper
    assert float(cmp[4]["paper_steady_max_nm"]) == 1300
    taus = {r["column"]: r for r in _rows(folder / "kendall_tau.csv")}
    assert taus["ref1_max_nm"]["kendall_tau"] == ""  # the paper's column is all 500: undefined
    for name in ("table2.csv", "table2_vs_paper.csv", "kendall_tau.csv", "metrics.csv"):
        text = (folder / name).read_text().lower()
        assert "nan" not in text and "inf" not in text
    assert (folder / "table2.png").stat().st_size > 1000
    assert "Kendall tau" in res.output


def test_table2_on_the_testbed_reports_commands(tmp_path, runner, cli_app):
    """The default experiment is the realistic testbed: the command metrics are written and a
    run that saturates or diverges says so (status and a warning)."""
    res = runner.invoke(cli_app, ["table2", "--out", str(tmp_path)])
    assert res.exit_code == 0, res.output
    folder = tmp_path / "table2"
    metrics = _rows(folder / "metrics.csv")
    assert {"peak_u", "rms_u", "saturated_fraction", "peak_slew_per_us"} <= set(metrics[0])
    by = {(m["name"], m["reference"]): m for m in metrics}
    assert float(by[("PID", "1")]["peak_u"]) < 10 and by[("PID", "1")]["status"] == "ok"
    for m in metrics:
        assert float(m["saturated_fraction"]) == 0 or m["status"] in ("saturated", "diverged")
    cmds = _rows(folder / "table2_commands.csv")
    assert len(cmds) == 20 and {c["reference"] for c in cmds} == {"1", "2", "3", "steady"}
    assert "spyder-surrogate" in res.output and "peak demand" in res.output
    if any(m["status"] == "saturated" for m in metrics):
        assert "the command saturated on reference" in res.output


def test_warns_when_a_run_never_leaves_its_start(tmp_path, runner, cli_app):
    """issue #9 item 4: a controller with no authority (kp 1e-12 per metre) leaves the stage at
    rest: status ok, RMS = max = the reference, and now a warning."""
    spec = tmp_path / "limp.yaml"
    spec.write_text(f"name: limp\nplant: {CONFIGS / 'plant' / 'spyder.yaml'}\n"
                    "controller:\n  kp: 1.0e-12\n  blocks:\n    - {type: pi, f_i_hz: 15}\n")
    res = runner.invoke(cli_app, ["simulate", str(spec), "--reference", "step",
                                  "--experiment", EXACT, "--out", str(tmp_path)])
    assert res.exit_code == 0, res.output
    assert "limp: on reference step the position never left its start" in res.output
    row = _rows(tmp_path / "simulate" / "step" / "metrics.csv")[0]
    assert row["never_left_start"] == "1"
    res = runner.invoke(cli_app, ["simulate", PID, "--reference", "step", "--experiment", EXACT,
                                  "--out", str(tmp_path / "ok")])
    assert "never left its start" not in res.output


@pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")
def test_sigint_swallowed_in_a_destructor_still_aborts(tmp_path, runner, cli_app, monkeypatch):
    """issue #10 item 13: a SIGINT whose KeyboardInterrupt is raised inside a destructor is
    swallowed by Python ("Exception ignored in ..."), and the command used to finish with exit
    0 and its artifacts. The guard remembers the signal: exit 130, nothing written."""
    import importlib
    import signal
    import threading
    import time

    cmd = importlib.import_module("cloc_cli.api.table2")

    class Swallows:
        def __del__(self):
            # to the main thread itself: os.kill may hand the signal to a BLAS thread, and the
            # handler would then run after __del__ returns (not swallowed: not this case)
            signal.pthread_kill(threading.main_thread().ident, signal.SIGINT)
            time.sleep(0.05)  # the handler runs here, inside __del__: its exception is lost

    real = cmd.table2
    # the guard leaves an inherited SIG_IGN alone (a background job keeps ignoring Ctrl-C);
    # this case is about a process that takes Ctrl-C, whatever the test process inherited
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)

    def table2_with_lost_interrupt(*args, **kwargs):
        Swallows()  # collected at once
        return real(*args, **kwargs)

    monkeypatch.setattr(cmd, "table2", table2_with_lost_interrupt)
    try:
        res = runner.invoke(cli_app, ["table2", "--experiment", EXACT, "--out",
                                      str(tmp_path)])
        after = signal.getsignal(signal.SIGINT)  # the guard restores the handler it found
    finally:
        signal.signal(signal.SIGINT, previous)
    assert res.exit_code == 130, res.output
    assert not (tmp_path / "table2").exists()
    assert after is signal.default_int_handler


def test_reference_help_is_truthful(runner, cli_app):
    """issue 19 item 9: --reference names the experiment's own references file, sine and CSV."""
    res = runner.invoke(cli_app, ["simulate", "--help"])
    text = " ".join(res.output.split())
    assert "references file the experiment names" in text and "sine" in text
    assert "CSV of samples" in text


def test_spec_named_metrics_is_one_error_line_and_nothing_written(tmp_path, runner, cli_app):
    """issue 22 item 1: `name: metrics` used to replace metrics.csv with its time series."""
    spec = tmp_path / "m.yaml"
    spec.write_text(f"name: metrics\nplant: {CONFIGS / 'plant' / 'spyder.yaml'}\n"
                    "controller:\n  kp: auto\n  crossover_hz: 150\n  blocks:\n"
                    "    - {type: pi, f_i_hz: 15}\n")
    res = runner.invoke(cli_app, ["simulate", str(spec), "--reference", "step", "--experiment",
                                  EXACT, "--out", str(tmp_path / "out")])
    assert res.exit_code == 2, res.output
    errors = [line for line in res.output.splitlines() if line.startswith("error:")]
    assert len(errors) == 1 and "metrics.csv" in errors[0] and "twice" in errors[0]
    assert not (tmp_path / "out").exists()


def test_gigahertz_experiment_is_one_error_line(tmp_path, runner, cli_app):
    text = (CONFIGS / "experiments" / "spyder_exact.yaml").read_text()
    text = text.replace("references: ../references.yaml",
                        f"references: {CONFIGS / 'references.yaml'}")
    path = tmp_path / "ghz.yaml"
    path.write_text(text.replace("sample_rate_hz: 10000", "sample_rate_hz: 1.0e+9"))
    res = runner.invoke(cli_app, ["table2", PID, "--experiment", str(path), "--out",
                                  str(tmp_path / "out")])
    assert res.exit_code == 2, res.output
    errors = [line for line in res.output.splitlines() if line.startswith("error:")]
    assert len(errors) == 1 and "sample_rate_hz" in errors[0] and "GiB" in errors[0]
    assert str(path) in errors[0]


def test_library_results_equal_the_cli_files(tmp_path, runner, cli_app):
    """issue 18: `cloc table2` / `cloc simulate` write what the library functions save."""
    from cloc_cli.api.simulate import simulate
    from cloc_cli.api.table2 import table2

    res = runner.invoke(cli_app, ["table2", PID, "--experiment", EXACT, "--out",
                                  str(tmp_path / "cli")])
    assert res.exit_code == 0, res.output
    res = runner.invoke(cli_app, ["simulate", PID, "--reference", "step", "--experiment", EXACT,
                                  "--out", str(tmp_path / "cli")])
    assert res.exit_code == 0, res.output
    table2([PID], experiment=EXACT).save(tmp_path / "lib")
    simulate([PID], reference="step", experiment=EXACT).save(tmp_path / "lib")
    csvs = sorted(p.relative_to(tmp_path / "cli") for p in (tmp_path / "cli").rglob("*.csv"))
    assert len(csvs) == 7
    for rel in csvs:
        assert (tmp_path / "cli" / rel).read_bytes() == (tmp_path / "lib" / rel).read_bytes()


def test_a_stale_interrupt_does_not_abort_the_next_command(monkeypatch):
    """An interrupt recorded by one command must not abort the next in the same process, also
    when that one runs with SIGINT ignored (the guard then stands aside): on the old guard the
    stale flag raised KeyboardInterrupt at the next command's commit."""
    import signal

    from cloc_cli.cli import _interrupt

    monkeypatch.setitem(_interrupt._STATE, "interrupted", True)
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        with _interrupt.interrupt_guard():
            _interrupt.check_interrupt()
    finally:
        signal.signal(signal.SIGINT, previous)
