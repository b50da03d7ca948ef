"""``check_stability`` (the library face of ``cloc stability``) on the voice-coil stage and on the
Clegg loop of issue #15: every CLI option has a library argument, an FRF plant skips its loop with
a sentence, the sampled options are honoured."""

from __future__ import annotations

import numpy as np
import pytest

from cloc_cli.api.stability import SkippedLoop, StabilityResult, check_stability
from cloc_cli.errors import ParameterError
from cloc_cli.io.specs import load_controller, load_plant
from cloc_cli.model.plant import plant_from_tf
from cloc_cli.stability.report import VERDICT_RULE

from .. import _voicecoil as vc

CLEGG = """
name: clegg-0.3
controller:
  kp: 1.0
  blocks:
    - type: clegg
      gamma: 0.3
"""
PLANT = """
name: integrator-lead
plant:
  type: transfer_function
  num: [1.0, 1.0]
  den: [1.0, 0.2, 0.0]
"""


def _clegg(tmp_path):
    (tmp_path / "c.yaml").write_text(CLEGG)
    (tmp_path / "p.yaml").write_text(PLANT)
    return tmp_path / "c.yaml", tmp_path / "p.yaml"


# A loop whose sampled certificate is cheap: Clegg 4/s on 1/(s + 1) (stable base, H_beta holds;
# tests/stability/test_sampled.py certifies it at 20 Hz). At 20 Hz its reset-map LMI has about
# 5,000 variables (0.6 s) against 130,000 (15-65 s) for the Clegg loop above at 100 Hz: the
# tests of arguments and of byte-stability below do not depend on which loop is solved.
CLEGG_SMALL = """
name: clegg-4
controller:
  kp: 4.0
  blocks:
    - type: clegg
      gamma: 0
"""
FIRST_ORDER = """
name: first_order
plant:
  type: transfer_function
  num: [1.0]
  den: [1.0, 1.0]
"""


def _small(tmp_path):
    (tmp_path / "c_small.yaml").write_text(CLEGG_SMALL)
    (tmp_path / "p_small.yaml").write_text(FIRST_ORDER)
    return tmp_path / "c_small.yaml", tmp_path / "p_small.yaml"


def test_frf_plant_skips_its_loop_with_a_sentence(tmp_path):
    # issue 19 item 7: the voice-coil stage's measured FRF cannot be analysed (no model); that
    # loop is skipped with a sentence, the other loop (on the model) is analysed
    frf = load_plant(vc.write_frf(tmp_path))
    on_frf = load_controller(vc.PID, plant=frf)
    on_model = load_controller(vc.CGLP_PID)
    res = check_stability([on_frf, on_model], samples=4, seed=0)
    assert isinstance(res, StabilityResult)
    skipped, analysed = res.reports
    assert isinstance(skipped, SkippedLoop) and "needs a plant model" in skipped.reason
    assert "voicecoil-frf" in skipped.reason
    assert not isinstance(analysed, SkippedLoop) and analysed.verdict
    assert any("not analysed" in w for w in res.warnings)
    rows = res.rows()
    assert rows[0]["verdict"] == skipped.reason and rows[1]["verdict"] == analysed.verdict
    files = res.files()
    assert "summary.csv" in files and len([f for f in files if f.endswith(".png")]) == 1


def test_library_arguments_of_every_option(tmp_path):
    spec, plant = _small(tmp_path)  # the cheap loop: the options, not the loop, are under test
    res = check_stability([spec], plant=plant, samples=4, seed=1, horizon_s=5.0,
                          experiment=vc.EXPERIMENT, sample_rate_hz=20.0,
                          discretisation="zoh", sampled_runs=9, sampled_horizon_s=40.0,
                          time_limit_s=120.0)
    r = res.reports[0]
    assert r.simulation.t[-1] == pytest.approx(5.0, rel=1e-6)
    s = r.sampled
    assert s.sample_rate_hz == 20.0 and s.loop.discretisation == "zoh"
    assert s.loop.delay == 1.0          # the voice-coil experiment's computation delay
    assert "command limits [-3, 3] not modelled" in s.where
    row = res.rows()[0]
    assert row["sampled_estimate_s"] > 0 and row["sampled_lmi_variables"] > 0
    assert "reset-map LMI" in repr(res) or "clegg-4" in repr(res)
    for bad, name in (({"samples": 1}, "samples"), ({"sampled_runs": 2}, "sampled_runs"),
                      ({"time_limit_s": -1}, "time_limit_s"), ({"seed": -1}, "seed"),
                      ({"discretisation": "euler"}, "discretisation"),
                      ({"sample_rate_hz": 0}, "sample_rate_hz")):
        with pytest.raises(ParameterError) as err:
            check_stability([spec], plant=plant, **bad)
        assert err.value.parameter == name


def test_time_limit_says_what_was_not_attempted(tmp_path):
    # the small loop: whether a solve is attempted depends on its estimate and the time left,
    # not on the loop (before: the unstable-base Clegg loop, 7.8 s of which 3 s its continuous
    # certificate)
    spec, plant = _small(tmp_path)
    seen = []
    res = check_stability([spec], plant=plant, samples=4, sample_rate_hz=20.0,
                          experiment=vc.EXPERIMENT, time_limit_s=1e-6,
                          progress=lambda d, t, m: seen.append((d, t, m)))
    cert = res.reports[0].sampled.certificate
    assert not cert.certified and cert.note.startswith("not attempted")
    assert any("not attempted" in w and "clegg-4" in w for w in res.warnings)
    assert seen[-1][:2] == (1, 1)
    assert res.rows()[0]["sampled_verdict"] != "certified stable (sampled, reset-map LMI)"


def test_the_verdict_rule_is_stated():
    for words in ("drops by more than 1e3", "grows by more than 1e3", "inconclusive",
                  "never certified"):
        assert words in VERDICT_RULE


def test_plant_object_and_result_plot(tmp_path):
    spec, _ = _clegg(tmp_path)
    res = check_stability([spec], plant=plant_from_tf([1.0], [1.0, 1.0]), samples=4)
    fig = res.plot()
    assert fig.axes and np.isfinite(res.rows()[0]["base_margin_rad_s"])


def test_summary_is_byte_stable_and_wall_times_go_to_timing_csv(tmp_path):
    # identical inputs give a byte-identical summary.csv; before, sampled_solve_s and the
    # seconds in sampled_result differed on every run (on any loop with a sampled solve: the
    # cheap one)
    spec, plant = _small(tmp_path)
    out = []
    for k in range(2):
        res = check_stability([spec], plant=plant, samples=4, sample_rate_hz=20.0,
                              experiment=vc.EXPERIMENT, sampled_runs=12)
        res.save(tmp_path / f"o{k}")
        out.append(tmp_path / f"o{k}" / "stability")
    a, b = ((o / "summary.csv").read_bytes() for o in out)
    assert a == b and b"sampled_solve_s" not in a
    timing = res.rows("timing.csv")[0]
    assert timing["sampled_solve_s"] > 0 and timing["sampled_n_solves"] >= 1
