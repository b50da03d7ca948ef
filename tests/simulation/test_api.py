"""The library face of ``cloc simulate`` / ``cloc table2`` (issue 18) and the reference and
feasibility items of issue 19 item 9 / issue 22 items 1 and 6, through the library."""

from __future__ import annotations

import dataclasses
import time

import numpy as np
import pytest

from cloc_cli.api.simulate import SimulateResult, simulate
from cloc_cli.api.table2 import Table2Result, table2
from cloc_cli.errors import ParameterError, SpecError
from cloc_cli.io.specs import load_controller, load_experiment
from cloc_cli.simulation.experiment import StepSpec

from .._voicecoil import EXPERIMENT as VC_EXPERIMENT
from .._voicecoil import PID as VC_PID
from .._voicecoil import PLANT as VC_PLANT
from ..conftest import CONFIGS

EXACT = CONFIGS / "experiments" / "spyder_exact.yaml"
PID = CONFIGS / "controllers" / "pid.yaml"


def test_simulate_result_protocol_and_files(tmp_path):
    res = simulate([PID], reference="step", experiment=EXACT, duration=0.02)
    assert isinstance(res, SimulateResult)
    assert sorted(res.files()) == ["step/PID.csv", "step/metrics.csv", "step/step_responses.png",
                                   "step/tracking.png"]
    assert res.rows()[0]["name"] == "PID" and res.rows()[0]["status"] == "ok"
    assert "reference 'step'" in repr(res) and "\n" not in repr(res)
    paths = res.save(tmp_path)
    assert len(paths) == 4 and (tmp_path / "simulate" / "step" / "PID.csv").stat().st_size > 0


def test_library_objects_equal_spec_paths():
    exp = load_experiment(EXACT)
    ctrl = load_controller(PID)
    a = simulate([PID], reference="step", experiment=EXACT, duration=0.02)
    b = simulate([ctrl], reference="step", experiment=exp, duration=0.02)
    assert a.tables() == b.tables()


def test_table2_result_protocol():
    res = table2([PID], experiment=EXACT)
    assert isinstance(res, Table2Result)
    assert set(res.files()) == {"table2.csv", "table2_vs_paper.csv", "kendall_tau.csv",
                                "metrics.csv", "table2_commands.csv", "table2.png"}
    assert res.rows()[0]["controller"] == "PID"
    assert len(res.rows("metrics.csv")) == 4


def test_sine_reference():
    res = simulate([PID], reference="sine", experiment=EXACT)
    run = res.runs[0]
    ref = run.reference
    assert ref.t.size == int(round(20 / 20 * 1e4))  # 20 periods of 20 Hz at 10 kHz
    np.testing.assert_allclose(ref.r, 10e-6 * np.sin(2 * np.pi * 20 * ref.t), atol=1e-18)
    # the derivatives are the sine's own (exact feedforward can use them)
    np.testing.assert_allclose(ref.derivatives[1], 10e-6 * 2 * np.pi * 20
                               * np.cos(2 * np.pi * 20 * ref.t), rtol=1e-12, atol=1e-15)
    assert run.metrics.status == "ok" and run.metrics.rms_error_nm < 2000


def test_reference_from_a_csv_of_samples(tmp_path):
    path = tmp_path / "my_move.csv"
    t = np.array([0.0, 0.01, 0.03, 0.05])
    r = np.array([0.0, 0.0, 5.0, 5.0])
    path.write_text("\ufefft_s,r_um\n" + "".join(f"{float(a)!r},{float(b)!r}\n"
                                                for a, b in zip(t, r, strict=True)))
    res = simulate([PID], reference=str(path), experiment=EXACT)
    assert res.reference == "my_move" and res.folder == "my_move"
    ref = res.runs[0].reference
    assert ref.t.size == 500  # the duration is the last sample's time
    np.testing.assert_allclose(ref.r, np.interp(ref.t, t, r * 1e-6), rtol=0, atol=1e-18)
    assert res.runs[0].metrics.status == "ok"
    bad = tmp_path / "bad.csv"
    bad.write_text("t_s,r_um\n0,0\n0.01,nan\n")
    with pytest.raises(SpecError, match="row 3: expected finite numbers"):
        simulate([PID], reference=str(bad), experiment=EXACT)


def test_infeasible_move_says_so_and_by_how_much():
    """issue 19 item 9: a move the +-3 A actuator cannot hold on the voice-coil stage (its
    25 Hz flexure needs 24.7 kN/m x 2 mm / 10 N/A = 4.93 A at rest) is named infeasible with
    the factor, not only 'saturated'."""
    exp = load_experiment(VC_EXPERIMENT)
    refs = dict(exp.references, far=StepSpec(type="step", amplitude_um=2000, at_ms=5))
    runs = dict(exp.runs, far=exp.run_spec("step"))
    exp = dataclasses.replace(exp, references=refs, runs=runs)
    res = simulate([VC_PID], reference="far", experiment=exp)
    text = [w for w in res.warnings if "infeasible" in w]
    assert len(text) == 1, res.warnings
    k = (2 * np.pi * 25) ** 2 * 1.0  # N/m
    need = k * 2e-3 / 10.0
    assert f"|u| = {need:.4g} A" in text[0] and f"{need / 3:.3g} x the limit" in text[0]
    ok = simulate([VC_PID], reference="step", experiment=VC_EXPERIMENT)
    assert not [w for w in ok.warnings if "infeasible" in w]


def test_feedforward_poles_error_says_what_to_change():
    from cloc_cli.io.specs import load_plant
    from cloc_cli.simulation.feedforward import inverse_feedforward

    with pytest.raises(SpecError) as err:
        inverse_feedforward(load_plant(VC_PLANT), [800])
    text = str(err.value)
    assert "expected at least 3 feedforward poles; found 1" in text
    assert "4 poles and 2 zeros (relative degree 2)" in text
    assert "feedforward.poles_hz 3 entries" in text and "feedforward.type: none" in text
    assert len(err.value.detail) < 220  # room for the export's own advice (500 characters)


def test_a_spec_named_metrics_is_refused_before_running(tmp_path):
    spec = tmp_path / "m.yaml"
    spec.write_text(PID.read_text().replace("name: PID", "name: metrics")
                    .replace("plant: ../plant/spyder.yaml",
                             f"plant: {CONFIGS / 'plant' / 'spyder.yaml'}"))
    assert "name: metrics" in spec.read_text()
    t0 = time.perf_counter()
    with pytest.raises(ParameterError, match="metrics.csv"):
        simulate([spec], reference="step", experiment=EXACT)
    assert time.perf_counter() - t0 < 10


@pytest.mark.parametrize("command", ["simulate", "table2"])
def test_a_gigahertz_experiment_is_refused_with_an_estimate(tmp_path, command):
    """issue 22 item 6: sample_rate_hz 1e9 allocated 7.5 GiB before failing."""
    text = EXACT.read_text().replace("references: ../references.yaml",
                                     f"references: {CONFIGS / 'references.yaml'}")
    text = text.replace("sample_rate_hz: 10000", "sample_rate_hz: 1.0e+9")
    assert "1.0e+9" in text
    path = tmp_path / "ghz.yaml"
    path.write_text(text)
    t0 = time.perf_counter()
    with pytest.raises(SpecError) as err:
        if command == "simulate":
            simulate([PID], reference="1", experiment=path)
        else:
            table2([PID], experiment=path)
    assert time.perf_counter() - t0 < 20
    msg = str(err.value)
    assert "sample_rate_hz" in msg and "expected at most 5e+07 samples" in msg and "GiB" in msg
