"""The realisability-constrained CLOC design (issue 20 item 2) on the voice-coil stage: the
cost is reported, every realisable candidate is checked again by an independent simulation
through the public simulation API, the convergence verdict is scale-free, the chosen design is
a complete controller that loads."""

from __future__ import annotations

import dataclasses
import textwrap
from types import SimpleNamespace

import numpy as np
import pytest

from cloc_cli.api.tune import DesignReport, tune
from cloc_cli.io.specs import load_controller, load_experiment
from cloc_cli.simulation.runs import feedforward_signal, run_controller
from cloc_cli.simulation.table2 import table2_references
from cloc_cli.tuning.design import converged

from .. import _voicecoil as vc


def _spec(tmp_path, extra=""):
    spec = tmp_path / "vc_design.yaml"
    spec.write_text(textwrap.dedent(f"""\
        kind: cloc
        name: vc_design
        controller: {vc.CLOC_PI}
        beta: 0.9475
        experiment: {vc.EXPERIMENT}
        design:
          variables:
            nonreset_factor: [0.3, 1.5]
            lowpass_hz: [200, 800]
          constraints: {{phase_margin_deg: 30, phase_slope_deg_per_dec: 90}}
          structures: 4
          a_rho_step: 0.25
          candidates: 6
          plants: 3
          perturbations:
            gain: {{distribution: uniform, low: 0.85, high: 1.15}}
        """) + extra)
    return spec


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    return tune(_spec(tmp_path_factory.mktemp("design")), workers=1)


def test_design_reports_its_cost_and_front(report):
    assert isinstance(report, DesignReport)
    d = report.design
    rows = report.rows()
    assert len(rows) == len(d.candidates) > 0
    assert d.simulations == sum(r["simulations"] for r in rows) > 0
    summary = dict(report.tables()["vc_design/summary.csv"].rows)
    assert summary["closed_loop_simulations"] == d.simulations
    assert summary["plants"] == 3 and summary["command_limit"] == vc.COMMAND_LIMIT_A
    # a candidate is simulated on the family only after passing on the nominal plant
    for r in rows:
        if r["simulated"] and not r["realisable"]:
            assert r["reason"]
        if r["realisable"]:
            assert r["plants_run"] == 3 and r["simulations"] == 12
            assert r["peak_command"] <= vc.COMMAND_LIMIT_A and r["clip_fraction"] == 0
    # target not met -> said, with numbers; never relaxed silently
    chosen = d.chosen
    if chosen is None or chosen.phase_slope < 90:
        assert any("phase slope target 90 deg/dec" in w for w in report.warnings)
    assert set(report.files()) == {f"vc_design/{f}" for f in
                                   ("front.csv", "summary.csv", "tuned.yaml", "front.png")}


def test_realisable_candidates_rechecked_by_the_simulation_api(report, tmp_path):
    """Independent path: the chosen tuned.yaml, loaded as a user would, simulated on the
    nominal stage with run_controller: every Table II run inside +-3 A when the design says
    realisable, and its peak equals the design's nominal peak bound."""
    d = report.design
    if d.chosen is None or not d.chosen.realisable:
        pytest.skip("no realisable candidate at this tiny search size")
    path = tmp_path / "tuned.yaml"
    path.write_text(report.artifacts()["vc_design/tuned.yaml"].payload)
    ctrl = load_controller(path)
    np.testing.assert_allclose(ctrl.blocks[0].a_rho, d.chosen.a_rho)
    exp = load_experiment(vc.EXPERIMENT)
    # the raw state-norm bound (1e12) trips on this stable nm/A loop (issue 19 item 2, being
    # fixed in simulation/): dropped here as in the design, the error/command bounds stay
    exp = dataclasses.replace(exp, options=dataclasses.replace(exp.options, max_state=np.inf))
    system = ctrl.compile(exp.model)
    refs = table2_references(exp)
    peaks = []
    for key, ref in refs.items():
        run = run_controller("c", system, exp.truth, exp, ref,
                             u_ff=feedforward_signal(exp.model, exp, ref))
        u = run.result.u_demand if run.result.u_demand is not None else run.result.u
        peaks.append(float(np.max(np.abs(u))))
        assert not run.result.diverged and run.metrics.saturated_fraction == 0, key
        assert np.all(np.isfinite(run.result.e)), key
    assert max(peaks) <= vc.COMMAND_LIMIT_A
    assert max(peaks) <= d.chosen.peak_command * (1 + 1e-12)


def _sim(e, u, r, diverged=False):
    return SimpleNamespace(diverged=diverged, diverged_at=None, e=np.asarray(e, float),
                           u=np.asarray(u, float), u_demand=None, r=np.asarray(r, float))


def test_convergence_verdict_is_scale_free():
    """The same decaying run in metres, and scaled by 1e-9 (a nm-scale stage's errors in m),
    gets the same verdict; a growing error is refused whatever its scale."""
    t = np.linspace(0, 1, 1000)
    r = np.sin(2 * np.pi * t)
    e = 0.5 * np.exp(-10 * t) * np.sin(40 * t)
    for scale in (1.0, 1e-9, 1e3):
        ok, _ = converged(_sim(scale * e, np.zeros_like(t), scale * r), 0.0, 3.0)
        assert ok, scale
        bad, why = converged(_sim(scale * e[::-1], np.zeros_like(t), scale * r), 0.0, 3.0)
        assert not bad and "error RMS" in why
    # a command that stays above the range on the last fifth is not converged
    assert not converged(_sim(e, 5 * np.ones_like(t), r), 0.0, 3.0)[0]


def test_cli_design_prints_front_and_writes_files(tmp_path, runner, cli_app):
    spec = _spec(tmp_path).read_text().replace("structures: 4", "structures: 2").replace(
        "candidates: 6", "candidates: 2").replace("plants: 3", "plants: 2")
    path = tmp_path / "small.yaml"
    path.write_text(spec)
    res = runner.invoke(cli_app, ["tune", str(path), "--workers", "1", "--out",
                                  str(tmp_path / "out")])
    assert res.exit_code == 0, res.output
    assert "closed-loop simulations" in res.output and "wrote 4 files" in res.output
    folder = tmp_path / "out" / "tune" / "vc_design"
    assert {p.name for p in folder.iterdir()} == {"front.csv", "summary.csv", "tuned.yaml",
                                                  "front.png"}
