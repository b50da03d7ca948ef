"""``cloc_cli.api.tune.tune``: the library face of ``cloc tune`` (issue 18), the stage checks
(issue 20 item 1), one gain-margin definition (issue 19 item 4), every CgLp candidate and the
bound warning (issue 19 item 8), on the voice-coil stage where the item is about a user's stage.
"""

from __future__ import annotations

import textwrap

import numpy as np
import pytest

from cloc_cli.analysis.loop import loop_summary
from cloc_cli.api.tune import CglpReport, TuneReport, tune
from cloc_cli.errors import ParameterError
from cloc_cli.io.specs import load_tuning_spec
from cloc_cli.tuning.run import loop_figures, point_measures

from .. import _voicecoil as vc
from ..conftest import CONFIGS


def _vc_spec(tmp_path, extra: str = "", step: float = 0.5):
    spec = tmp_path / "vc.yaml"
    spec.write_text(textwrap.dedent(f"""\
        kind: cloc
        name: vc_cloc
        controller: {vc.CLOC_PI}
        beta: 0.9475
        step: {step}
        """) + extra)
    return spec


def test_library_call_equals_cli_files(tmp_path, runner, cli_app):
    """The api result's tables are the CLI's files, byte for byte."""
    spec = _vc_spec(tmp_path, f"experiment: {vc.EXPERIMENT}\n")
    report = tune(spec, workers=1)
    assert isinstance(report, TuneReport)
    assert "a_rho=[" in repr(report)
    lib = report.save(tmp_path / "lib", figures=False)
    res = runner.invoke(cli_app, ["tune", str(spec), "--workers", "1", "--out",
                                  str(tmp_path / "cli")])
    assert res.exit_code == 0, res.output
    for p in lib:
        if p.suffix in (".csv", ".npz"):
            rel = p.relative_to(tmp_path / "lib")
            assert (tmp_path / "cli" / rel).read_bytes() == p.read_bytes(), rel
    assert f"wrote {len(report.files())} files" in res.output


def test_bad_arguments_are_parameter_errors(tmp_path, runner, cli_app):
    spec = _vc_spec(tmp_path)
    with pytest.raises(ParameterError) as err:
        tune(spec, workers=0)
    assert err.value.parameter == "workers"
    with pytest.raises(ParameterError) as err:
        tune(spec, step=3.0)
    assert err.value.parameter == "step"
    res = runner.invoke(cli_app, ["tune", str(spec), "--workers", "0", "--out",
                                  str(tmp_path / "o")])
    assert res.exit_code == 2 and "--workers" in res.output


def test_stage_checks_voicecoil_warn_in_summary(tmp_path):
    """Issue 20 item 1: the voice-coil CLOC-PI (non-reset poles at 10 f_h = 8 kHz, above the
    4 kHz Nyquist frequency) on its own 8 kHz +-3 A experiment: every check is a number in
    summary.csv and the failing ones are warnings."""
    spec = _vc_spec(tmp_path, f"experiment: {vc.EXPERIMENT}\n")
    report = tune(spec, workers=1)
    rows = dict(report.tables()["vc_cloc/summary.csv"].rows)
    assert rows["stage_sample_rate_hz"] == vc.SAMPLE_RATE_HZ
    assert rows["stage_nyquist_hz"] == vc.SAMPLE_RATE_HZ / 2
    assert rows["stage_command_max"] == vc.COMMAND_LIMIT_A
    assert rows["stage_nonreset_poles_above_nyquist"] == 3
    assert rows["stage_experiment_named"] == 1
    text = " ".join(report.warnings)
    assert "above the 4000 Hz Nyquist" in text
    # the jump per unit error and the error filling the range are consistent
    jump = rows["stage_reset_jump_per_unit_error_per_nm"]
    assert rows["stage_error_filling_range_nm"] == pytest.approx(vc.COMMAND_LIMIT_A / jump)
    if rows["stage_error_filling_range_nm"] < rows["stage_error_floor_nm"]:
        assert "fills the +-3 range" in text
    assert any(w.startswith("the tuning spec names no experiment") for w in report.warnings) \
        is False


def test_stage_checks_default_testbed_is_said(tmp_path):
    report = tune(_vc_spec(tmp_path), workers=1)
    rows = dict(report.tables()["vc_cloc/summary.csv"].rows)
    assert rows["stage_experiment_named"] == 0 and rows["stage_sample_rate_hz"] == 10000.0
    assert report.warnings[0].startswith("the tuning spec names no experiment")


def test_reset_jump_matches_simulated_command(tmp_path):
    """The command jump per unit error is the peak of ``K_p C e^{At} dx`` for the jump of the
    periodic orbit: checked against a direct time simulation of the controller driven by a
    sine at the crossover (scipy lsim between resets), within 5 %."""
    import scipy.signal

    from cloc_cli.tuning.stage import reset_command_jump

    p = load_tuning_spec(_vc_spec(tmp_path))
    a = np.array([0.21, -0.22, 0.1])
    ctrl = p.loop.controller(p.cloc_block(a))
    shape = ctrl.shape()
    kp = ctrl.gain(shape=shape)
    _, jump = reset_command_jump(shape, kp, a, p.loop.crossover_hz,
                                 p.system(np.zeros(p.n)))
    # simulate the reset controller over many periods; at each zero crossing of e the
    # reset states are multiplied by a_rho; measure the peak of the command deviation from
    # the same run without that one reset (the jump's own contribution) at a late crossing
    f = p.loop.crossover_hz
    per = 1 / f
    n_per, k = 40, 400
    A, B, C, D = shape.A, shape.B, shape.C, shape.D
    mask = shape.reset_mask
    Ar = np.eye(A.shape[0])
    Ar[np.ix_(np.flatnonzero(mask), np.flatnonzero(mask))] = np.diag(a)
    sysd = scipy.signal.cont2discrete((A, B[:, None], C[None, :], np.atleast_2d(D)),
                                      per / 2 / k)
    Ad, Bd = sysd[0], sysd[1][:, 0]
    x = np.zeros(A.shape[0])
    t = np.arange(k) * per / 2 / k
    for h in range(2 * n_per):
        for tk in t:
            x = Ad @ x + Bd * np.sin(2 * np.pi * f * (tk + h * per / 2))
        x_before = x.copy()
        x = Ar @ x
    dx = x - x_before
    times = np.linspace(0, per, 4000)
    import scipy.linalg
    peak = max(abs(C @ scipy.linalg.expm(A * tt) @ dx) for tt in times) * kp
    assert jump == pytest.approx(peak, rel=0.05)


def test_gain_margin_one_definition_with_frequency_voicecoil(tmp_path):
    """Issue 19 item 4: the voice-coil loop with A_rho = 0.9 I has its gain margin at the
    900 Hz mode; the fast model's coarse grid gave 40.6 dB there while the loop summary
    (cloc bode) gives 38.6 dB. Every reported row now carries the loop summary's value and
    its frequency."""
    p = load_tuning_spec(_vc_spec(tmp_path))
    a = np.array([0.9, 0.9, 0.9])
    m = point_measures(p, a[None])
    s = loop_figures(p, a)
    assert m["gain_margin_db"][0] == s.gain_margin_db
    assert m["gain_margin_freq_hz"][0] == pytest.approx(900, rel=0.03)
    ctrl = p.loop.controller(p.cloc_block(a))
    shape = ctrl.shape()
    kp = ctrl.gain(shape=shape)
    bode = loop_summary("x", shape.scaled(kp), p.loop.plant, kp)
    assert bode.gain_margin_db == pytest.approx(m["gain_margin_db"][0], abs=1e-9)


def test_summary_has_one_gain_margin(tmp_path):
    report = tune(_vc_spec(tmp_path), workers=1, stage_checks=False)
    keys = [k for k, _ in report.tables()["vc_cloc/summary.csv"].rows]
    assert "tuned_gain_margin_db" in keys and "tuned_gain_margin_freq_hz" in keys
    assert "tuned_loop_gain_margin_db" not in keys


def test_cglp_every_candidate_and_bound_warning():
    """Issue 19 item 8: cglp_pi_loop chooses f_r = 150 Hz, the top of f_r_range_hz [20, 150]:
    cglp.csv lists every f_r evaluated (9) and a warning says the optimum is on the bound."""
    report = tune(CONFIGS / "tuning" / "cglp_pi_loop.yaml")
    assert isinstance(report, CglpReport)
    rows = report.rows()
    assert len(rows) == 9 and rows[0]["chosen"] == 1 and sum(r["chosen"] for r in rows) == 1
    assert rows[0]["f_r_hz"] == pytest.approx(150)
    assert {round(r["f_r_hz"], 6) for r in rows} == {
        round(v, 6) for v in np.logspace(np.log10(20), np.log10(150), 9)}
    assert any("upper bound of the range [20, 150] Hz" in w for w in report.warnings)


def test_landscape_legend_below_axes(tmp_path):
    """Issue 19 item 16: the legend sits below the panels (off the data), the refined point is
    drawn on top of the image, the title explains white cells."""
    report = tune(_vc_spec(tmp_path, step=0.25), workers=1, stage_checks=False)
    fig = report.figures()["vc_cloc/landscape.png"]
    assert fig.legends and "white" in fig._suptitle.get_text()
    for ax in fig.axes:
        assert ax.get_legend() is None
    ax = fig.axes[0]
    img = ax.get_images()[0]
    refined = [ln for ln in ax.get_lines() if ln.get_label() == "refined"][0]
    assert refined.get_zorder() > img.get_zorder()
