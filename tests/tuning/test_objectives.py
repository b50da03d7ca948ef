"""Tests of the ``cloc tune`` objectives, the solution family, the loop model and constraints,
and the tune-to-controller path (issues 13, 9 item 4, 10 item 12).

References: the core DF (:func:`cloc_cli.model.df.describing_function`, checked against exact
simulation in tests/model/test_df.py) of the compiled CLOC block or whole controller, with slopes
computed here by hand (``np.polyfit``, explicit differences); the core loop analysis
(:func:`cloc_cli.analysis.loop.loop_summary`); an exact time-domain integration of the periodic
response for the reset jump.
"""

from __future__ import annotations

import dataclasses
import math
import shutil
import textwrap

import numpy as np
import pytest
import scipy.linalg
import yaml

from cloc_cli.analysis.loop import loop_summary
from cloc_cli.errors import SpecError
from cloc_cli.io.formats.tune import cglp_controller, tuned_controller
from cloc_cli.io.specs import load_controller, load_tuning_spec
from cloc_cli.model.df import describing_function
from cloc_cli.tuning.cglp_design import design_cglp
from cloc_cli.tuning.model import (
    CONSTRAINT_OFFSET,
    build_model,
    evaluate,
    evaluate_loop,
    evaluate_numpy,
    harmonics_batch,
    loop_model,
    reset_jump_ratio,
    reset_response,
)
from cloc_cli.tuning.objective import LOCAL_STEP_DECADES, Objective
from cloc_cli.tuning.problem import LoopConstraints
from cloc_cli.tuning.run import loop_figures, tune_cloc

from ..conftest import CONFIGS

TABLE_I_A_RHO = {"cloc_pi_1": [0.21, -0.22, 0.1], "cloc_pi_2": [0.29, -0.26, 0.3]}
#: README / `make paper` (cloc bode of the Table I controllers on the Spyder model)
TABLE_I_THIRD_HARMONIC_DB = {"cloc_pi_1": -8.00, "cloc_pi_2": -7.55}


def problem(name="cloc_pi_1", **kw):
    return dataclasses.replace(load_tuning_spec(CONFIGS / "tuning" / f"{name}.yaml"), **kw)


def write(tmp_path, text, name="spec.yaml"):
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return path


def core_response(p, a_rho, f_hz):
    return describing_function(p.system(a_rho), 2 * np.pi * np.asarray(f_hz)).harmonic(1)


GAMMAS = np.array([[0.21, -0.22, 0.1], [-0.3, 0.2, -0.5], [0.7, -0.1, 0.4], [-0.9, 0.9, -0.9],
                   [0.0, 0.0, 0.0]])
WEIGHTS = ((80.0, 0.2), (150.0, 1.0), (400.0, 0.5))


def hand_slopes(p, obj, a_rho):
    """(J, gain slope, phase slope) of one combination, by hand from the core DF."""
    t_g, t_p = p.target_slopes
    c = obj.centre_hz
    if obj.how == "local":
        h = LOCAL_STEP_DECADES
        G = core_response(p, a_rho, [c * 10**-h, c * 10**h])
        sg = 20 * np.log10(abs(G[1] / G[0])) / (2 * h)
        sp = np.degrees(np.angle(G[1] / G[0])) / (2 * h)
        return math.sqrt(((sg - t_g) / abs(t_g)) ** 2 / 2 + ((sp - t_p) / t_p) ** 2 / 2), sg, sp
    f0, f1 = obj.region_hz
    f = np.logspace(math.log10(f0), math.log10(f1), obj.points)
    G = core_response(p, a_rho, f)
    x = np.log10(f)
    db = 20 * np.log10(np.abs(G))
    ph = np.degrees(np.unwrap(np.angle(G)))
    if obj.how == "least_squares":
        w = np.interp(x, np.log10([b[0] for b in WEIGHTS]), [b[1] for b in WEIGHTS]) \
            if obj.weights else np.ones_like(x)
        # np.polyfit weights multiply the residuals: sqrt of the least-squares weights
        sg = np.polyfit(x, db, 1, w=np.sqrt(w))[0]
        sp = np.polyfit(x, ph, 1, w=np.sqrt(w))[0]
        return math.sqrt(((sg - t_g) / abs(t_g)) ** 2 / 2 + ((sp - t_p) / t_p) ** 2 / 2), sg, sp
    sgk = np.diff(db) / np.diff(x)
    spk = np.diff(ph) / np.diff(x)
    xm = (x[1:] + x[:-1]) / 2
    w = np.interp(xm, np.log10([b[0] for b in WEIGHTS]), [b[1] for b in WEIGHTS]) \
        if obj.weights else np.ones_like(xm)
    e2 = (((sgk - t_g) / abs(t_g)) ** 2 + ((spk - t_p) / t_p) ** 2) / 2
    J = math.sqrt(np.sum(w * e2) / np.sum(w)) if obj.how == "rms" \
        else float(np.max(w / w.max() * np.sqrt(e2)))
    return J, np.sum(w * sgk) / np.sum(w), np.sum(w * spk) / np.sum(w)


@pytest.mark.parametrize("where, how, weights", [
    ("point", "local", None),
    ("window", "least_squares", None),
    ("window", "least_squares", WEIGHTS),
    ("band", "least_squares", None),
    ("window", "rms", None),
    ("band", "rms", WEIGHTS),
    ("window", "worst", None),
    ("band", "worst", WEIGHTS),
])
def test_each_objective_against_hand_computed_slopes(where, how, weights):
    p0 = problem()
    obj = Objective(where, how, 150.0, p0.band_hz, 0.5, 15, weights)
    p = dataclasses.replace(p0, objective=obj, points=15)
    model = build_model(p)
    fast = evaluate(model, GAMMAS)
    vec = evaluate_numpy(model, GAMMAS)
    assert fast.valid.all()
    for i, g in enumerate(GAMMAS):
        J, sg, sp = hand_slopes(p, obj, g)
        for res in (fast, vec):
            # local slopes: the fast model and the core DF differ by ~1e-11 in G; a 2e-3
            # decade difference amplifies that to ~1e-8 dB/dec
            assert res.gain_slope[i] == pytest.approx(sg, abs=1e-7)
            assert res.phase_slope[i] == pytest.approx(sp, abs=1e-6)
            assert res.objective[i] == pytest.approx(J, rel=1e-7, abs=1e-12)


def test_default_objective_is_least_squares_over_a_third_decade_at_crossover():
    p = problem()
    obj = p.slope_objective()
    assert (obj.where, obj.how, obj.centre_source) == ("window", "least_squares", "crossover")
    assert obj.centre_hz == 150.0  # crossover_hz of configs/controllers/cloc_pi_1.yaml
    assert obj.region_hz == pytest.approx((150 / 10 ** (1 / 6), 150 * 10 ** (1 / 6)))
    # without a controller the centre is the band centre
    q = load_tuning_spec(CONFIGS / "tuning" / "cloc_1_from_target.yaml")
    assert q.slope_objective().centre_source == "band centre"
    assert q.centre_hz == pytest.approx(math.sqrt(11.2415 * 1124.29))


def test_fast_harmonics_and_loop_figures_match_the_core_path():
    p = problem()
    f = np.array([20.0, 150.0, 900.0])
    resp = reset_response(p.system(np.zeros(3)), 2 * np.pi * f)
    G1, G3 = harmonics_batch(resp, GAMMAS)
    for i, g in enumerate(GAMMAS):
        hr = describing_function(p.system(g), 2 * np.pi * f, harmonics=(1, 3))
        np.testing.assert_allclose(G1[i], hr.harmonic(1), rtol=1e-9)
        np.testing.assert_allclose(G3[i], hr.harmonic(3), rtol=1e-9)
    lm = loop_model(p, margins=True)
    lf = evaluate_loop(lm, GAMMAS[:2])
    for i, g in enumerate(GAMMAS[:2]):
        s = loop_figures(p, g)
        assert s.crossover_hz == pytest.approx(150.0, rel=1e-9)
        # the fast model works in SI (per metre); the summary reports per the plant's unit (um)
        assert lf.kp[i] * p.loop.plant.output_scale == pytest.approx(s.kp, rel=1e-9)
        assert lf.phase_margin_deg[i] == pytest.approx(s.phase_margin_deg, abs=1e-8)
        assert lf.third_harmonic_db[i] == pytest.approx(s.third_harmonic_ratio_db, abs=1e-8)
        # the fast margins interpolate on a 400-point grid; the core refines by Brent
        assert lf.gain_margin_db[i] == pytest.approx(s.gain_margin_db, abs=0.05)
        if s.lower_gain_margin_db is not None:
            assert lf.lower_gain_margin_db[i] == pytest.approx(s.lower_gain_margin_db, abs=0.05)
    # Table I on the Spyder model: README table (PM 69.82 deg, |L3/L1| -8.00 dB)
    assert lf.phase_margin_deg[0] == pytest.approx(69.82, abs=0.01)
    assert lf.third_harmonic_db[0] == pytest.approx(-8.00, abs=0.01)


def test_reset_jump_ratio_matches_time_domain_integration():
    p = problem()
    a = np.array([0.21, -0.22, 0.1])
    sys = p.system(a)
    w = 2 * np.pi * 150.0
    n = sys.n_states
    # augmented [x; sin; cos], exact half-period map, iterate to the periodic response
    M = np.zeros((n + 2, n + 2))
    M[:n, :n], M[:n, n] = sys.A, sys.B
    M[n, n + 1], M[n + 1, n] = w, -w
    half = scipy.linalg.expm(M * np.pi / w)
    x, sign = np.zeros(n), 1.0
    for _ in range(400):
        z = half @ np.concatenate([x, [0.0, sign]])
        before = z[:n]
        x = sys.a_r * before
        sign = -sign
    jump = abs(sys.C @ (x - before))
    G1 = describing_function(sys, [w]).harmonic(1)[0]
    resp = reset_response(p.system(np.zeros(3)), np.array([w]))
    assert reset_jump_ratio(resp, a[None])[0, 0] == pytest.approx(jump / abs(G1), rel=1e-8)


@pytest.fixture(scope="module")
def tuned_default():
    return {name: tune_cloc(problem(name), step=0.1, workers=1)
            for name in ("cloc_pi_1", "cloc_pi_2")}


@pytest.mark.parametrize("name", ["cloc_pi_1", "cloc_pi_2"])
def test_default_objective_meets_slopes_at_crossover(tuned_default, name):
    res = tuned_default[name]
    p = res.problem
    t_g, t_p = p.target_slopes
    assert res.tuned.source == "family"
    # issue 13: local DF slopes at the 150 Hz crossover within 0.5 dB/dec and 3 deg/dec, checked
    # on the core DF of the compiled tuned block
    h = 1e-4
    G = core_response(p, res.tuned_a_rho, [150 * 10**-h, 150 * 10**h])
    assert 20 * np.log10(abs(G[1] / G[0])) / (2 * h) == pytest.approx(t_g, abs=0.5)
    assert np.degrees(np.angle(G[1] / G[0])) / (2 * h) == pytest.approx(t_p, abs=3.0)
    # the objective itself (least squares over the window) is met exactly
    assert res.tuned.objective < 1e-9
    # every family sample solves the two slope equations (core DF, by hand)
    fam = res.family.columns
    obj = p.slope_objective()
    for k in range(0, res.family.size, max(1, res.family.size // 5)):
        g = [fam[f"gamma_{i + 1}"][k] for i in range(3)]
        _, sg, sp = hand_slopes(p, obj, g)
        assert sg == pytest.approx(t_g, abs=1e-6) and sp == pytest.approx(t_p, abs=1e-6)
    # the choice is the family's smallest |L3/L1| at crossover (the default criterion),
    # confirmed for the tuned point by the core loop analysis
    assert res.tuned.measures["third_harmonic_db"] <= np.min(fam["third_harmonic_db"]) + 1e-9
    s = res.loops["tuned"]
    assert s.crossover_hz == pytest.approx(150.0, rel=1e-9)
    assert s.third_harmonic_ratio_db == pytest.approx(res.tuned.measures["third_harmonic_db"],
                                                      abs=1e-8)
    assert res.loops["reference"].third_harmonic_ratio_db == pytest.approx(
        TABLE_I_THIRD_HARMONIC_DB[name], abs=0.01)


def test_third_harmonic_against_table_i(tuned_default):
    # CLOC-1: the family holds points with less third harmonic than Table I's a_rho.
    one = tuned_default["cloc_pi_1"].loops
    assert one["tuned"].third_harmonic_ratio_db < one["reference"].third_harmonic_ratio_db
    # CLOC-2: 150 deg/dec needs more reset than Table I's a_rho (which gives 121.9 deg/dec at
    # 150 Hz): no point of the family comes down to Table I's -7.55 dB. The tool reports it;
    # the numbers are not bent.
    two = tuned_default["cloc_pi_2"]
    fam = two.family.columns["third_harmonic_db"]
    assert np.min(fam) > two.loops["reference"].third_harmonic_ratio_db + 1.0
    assert two.reference.measures["local_phase_slope_deg_per_dec"] == pytest.approx(121.87,
                                                                                    abs=0.01)


@pytest.mark.parametrize("criterion, column, sign", [
    ("validity_margin", "validity_margin", -1.0),
    ("peak_command", "peak_command_ratio", 1.0),
])
def test_second_criteria_choose_their_extreme(criterion, column, sign):
    res = tune_cloc(problem(criterion=criterion), step=0.2, workers=1, top=3)
    fam = res.family.columns[column]
    assert sign * res.tuned.measures[column] <= np.min(sign * fam) + 1e-9


def test_loop_constrained_tuning_of_cloc_pi_1():
    # PM >= 45 deg with the slope target: met (the family spans PM 52-78 deg on this loop)
    res = tune_cloc(problem(constraints=LoopConstraints(phase_margin_deg=45.0)),
                         step=0.1, workers=1)
    assert res.tuned.source == "family" and res.tuned.objective < 1e-9
    assert res.loops["tuned"].phase_margin_deg >= 45.0
    assert not any("constraints" in w or "meets" in w for w in res.warnings)
    # PM >= 85 deg cannot be had with the slope target: said, with the best PM on the family
    res = tune_cloc(problem(constraints=LoopConstraints(phase_margin_deg=85.0)),
                         step=0.1, workers=1)
    best_pm = float(np.max(res.family.columns["phase_margin_deg"]))
    assert 75.0 < best_pm < 85.0
    msg = [w for w in res.warnings if "no point of the slope family meets PM >= 85" in w]
    assert msg and f"PM at most {best_pm:.4g} deg" in msg[0]
    # then the tuned point is the best-objective point meeting PM >= 85, or the least violating
    assert res.tuned.source in ("grid", "refined")
    assert res.loops["tuned"].phase_margin_deg >= 85.0 - 1e-6 or \
        res.tuned.measures["constraint_violation"] > 0


def test_constrained_scores_rank_feasible_first():
    p = problem(constraints=LoopConstraints(phase_margin_deg=75.0))
    model = build_model(p)
    res = evaluate(model, GAMMAS[:3])
    lf = evaluate_loop(loop_model(p), GAMMAS[:3])
    for i in range(3):
        if lf.phase_margin_deg[i] >= 75.0:
            assert res.objective[i] == res.raw[i] < CONSTRAINT_OFFSET
        else:
            assert res.objective[i] == pytest.approx(
                CONSTRAINT_OFFSET + 75.0 - lf.phase_margin_deg[i])


TARGET_WITH_LOOP = """\
kind: cloc
name: target_loop
alpha: -0.5
beta: 0.9475
n: 3
band_hz: [11.2415, 1124.29]
loop:
  plant: {plant}
  crossover_hz: 150
  blocks:
    - {{type: pi, f_i_hz: 15}}
    - {{type: lowpass1, f_hz: 1500}}
"""


def test_target_spec_with_loop_writes_a_complete_controller(tmp_path, runner, cli_app):
    spec = write(tmp_path, TARGET_WITH_LOOP.format(plant=CONFIGS / "plant" / "spyder.yaml"))
    out = tmp_path / "out"
    res = runner.invoke(cli_app, ["tune", str(spec), "--step", "0.2", "--workers", "1",
                                  "--out", str(out)])
    assert res.exit_code == 0, res.output
    folder = out / "tune" / "target_loop"
    # CRONE lists the tuner computed are in summary.csv and tuned.yaml
    prob = load_tuning_spec(spec)
    summary = dict(line.split(",", 1) for line in
                   (folder / "summary.csv").read_text().splitlines()[1:])
    for i in range(3):
        assert float(summary[f"pole_{i + 1}_hz"]) == prob.poles_hz[i]
        assert float(summary[f"zero_{i + 1}_hz"]) == prob.zeros_hz[i]
    data = yaml.safe_load((folder / "tuned.yaml").read_text())
    assert data["controller"]["blocks"][0]["poles_hz"] == prob.poles_hz.tolist()
    assert data["controller"]["blocks"][0]["zeros_hz"] == prob.zeros_hz.tolist()
    assert [b["type"] for b in data["controller"]["blocks"]] == ["cloc", "pi", "lowpass1"]
    # a copy elsewhere still loads (absolute plant path) and crosses at 150 Hz
    other = tmp_path / "elsewhere" / "deeper"
    other.mkdir(parents=True)
    shutil.copy(folder / "tuned.yaml", other / "copy.yaml")
    ctrl = load_controller(other / "copy.yaml")
    s = loop_summary("t", ctrl.compile(), ctrl.plant, 1.0)
    assert s.crossover_hz == pytest.approx(150.0, rel=1e-9)
    assert "no loop in the tuning spec" not in res.output


def test_controller_spec_tuned_yaml_plant_is_absolute_and_copyable(tmp_path):
    p = problem()
    text = tuned_controller(p, [0.1, -0.1, 0.1])
    plant = yaml.safe_load(text)["plant"]
    assert plant == str((CONFIGS / "plant" / "spyder.yaml").resolve())
    path = write(tmp_path, text, "copied.yaml")
    assert load_controller(path).plant is not None


def test_filter_only_and_no_crossover_warnings(tmp_path):
    # no loop: the library says tuned.yaml is the filter alone
    q = load_tuning_spec(CONFIGS / "tuning" / "cloc_1_from_target.yaml")
    res = tune_cloc(q, step=0.5, workers=1, top=2)
    assert any("no loop in the tuning spec" in w for w in res.warnings)
    # a loop whose |L| rises through 0 dB (a differentiating plant, +20 dB/dec, against the
    # filter's -10 dB/dec) has no crossover: warned
    plant = write(tmp_path, """\
        plant:
          type: transfer_function
          num: [1.0, 0.0]
          den: [1.0e-7, 1.0]
        """, "diff.yaml")
    spec = write(tmp_path, TARGET_WITH_LOOP.format(plant=plant).split("  blocks:")[0])
    res = tune_cloc(load_tuning_spec(spec), step=0.5, workers=1, top=2)
    assert res.loops["tuned"].crossover_hz is None
    assert any("has no 0 dB crossover" in w for w in res.warnings)


@pytest.mark.parametrize("extra, message", [
    ("objective: {where: point, how: least_squares}\n", "expected how: local at a point"),
    ("objective: {where: somewhere}\n", "objective.where"),
    ("objective: {how: rms, weights: [[10, 0], [20, 0]]}\n", "expected weights that are "
     "positive somewhere"),
    ("objective: {how: local, weights: [[10, 1]]}\n", "expected no weights with local slopes"),
    ("objective: {how: rms, weights: [[100, 1], [50, 1]]}\n", "increasing positive f_hz"),
    ("constraints: {phase_margin_deg: 45}\n", "expected a loop to constrain"),
    ("choose: cheapest\n", "choose"),
])
def test_bad_objective_specs(tmp_path, extra, message):
    spec = write(tmp_path, "kind: cloc\nalpha: -0.5\nbeta: 0.9475\nn: 3\n"
                 "band_hz: [11.2415, 1124.29]\n" + extra)
    with pytest.raises(SpecError, match=message.replace("(", r"\(").replace("[", r"\[")):
        load_tuning_spec(spec)


def test_cglp_loop_mode_meets_phase_margin_with_least_third_harmonic(tmp_path):
    # a GFORE CgLp (the loop mode is the same for GSORE, configs/tuning/cglp_pi_loop.yaml, whose
    # core loop summary alone takes ~5 s)
    spec = write(tmp_path, f"""\
        kind: cglp
        name: cglp_loop
        order: 1
        f_r_hz: 80
        loop:
          plant: {CONFIGS / "plant" / "spyder.yaml"}
          crossover_hz: 150
          blocks:
            - {{type: pi, f_i_hz: 15}}
            - {{type: lowpass1, f_hz: 1500}}
        constraints:
          phase_margin_deg: 40
        """)
    d = design_cglp(load_tuning_spec(spec))
    assert d.mode == "loop" and not d.warnings
    # core loop analysis of the designed controller: crossover at 150 Hz, PM = 40 deg
    assert d.loop.crossover_hz == pytest.approx(150.0, rel=1e-9)
    assert d.loop.phase_margin_deg == pytest.approx(40.0, abs=1e-6)
    # the largest gamma giving it (least reset, least third harmonic at this f_r): a slightly
    # larger gamma gives less phase margin and less third harmonic (core DF of the whole
    # controller at the crossover, where PM = 180 deg + arg L_1 whatever K_p)
    prob = load_tuning_spec(spec)
    w_c = 2 * np.pi * 150.0
    P1, P3 = prob.loop.plant.frequency_response(np.array([w_c, 3 * w_c]))

    def at_crossover(design):
        hr = describing_function(prob.loop.controller(design.block()).shape(), [w_c],
                                 harmonics=(1, 3))
        L1, L3 = hr.harmonic(1)[0] * P1, hr.harmonic(3)[0] * P3
        return 180.0 + np.degrees(np.angle(L1)), 20 * np.log10(abs(L3) / abs(L1))

    pm, h3 = at_crossover(d)
    assert pm == pytest.approx(d.loop.phase_margin_deg, abs=1e-6)
    assert h3 == pytest.approx(d.loop.third_harmonic_ratio_db, abs=1e-6)
    pm_more, h3_more = at_crossover(dataclasses.replace(d, gamma=d.gamma + 0.02))
    assert pm_more < 40.0 and h3_more < h3
    # over an f_r range: the least |L3/L1| of the f_r grid's designs (each designed alone)
    ranged = spec.read_text().replace("f_r_hz: 80", "f_r_range_hz: [40, 150]")
    best = design_cglp(load_tuning_spec(write(tmp_path, ranged, "ranged.yaml")))
    alone = [design_cglp(load_tuning_spec(write(tmp_path, ranged.replace(
        "f_r_range_hz: [40, 150]", f"f_r_hz: {float(f)!r}"), "alone.yaml")))
        for f in np.logspace(np.log10(40), np.log10(150), 9)]
    # (above ~100 Hz no gamma reaches PM 40 deg: those f_r are said to fall short)
    met = [a for a in alone if not a.warnings]
    assert met and all(a.loop.phase_margin_deg == pytest.approx(40.0, abs=1e-6) for a in met)
    assert all("gives PM >= 40 deg: at most" in a.warnings[0] for a in alone if a.warnings)
    assert not best.warnings and best.loop.third_harmonic_ratio_db == pytest.approx(
        min(a.loop.third_harmonic_ratio_db for a in met), abs=1e-9)
    # tuned.yaml is a complete controller (CgLp, PI, kp auto at 150 Hz, absolute plant)
    path = write(tmp_path, cglp_controller(d, loop=prob.loop), "tuned.yaml")
    ctrl = load_controller(path)
    assert [b.type for b in ctrl.blocks] == ["cglp", "pi", "lowpass1"]
    assert ctrl.kp == "auto" and ctrl.crossover_hz == 150 and ctrl.plant is not None


def test_cglp_loop_mode_says_how_far_it_cannot(tmp_path):
    spec = write(tmp_path, f"""\
        kind: cglp
        order: 1
        f_r_hz: 80
        loop:
          plant: {CONFIGS / "plant" / "spyder.yaml"}
          crossover_hz: 150
          blocks: [{{type: pi, f_i_hz: 15}}]
        constraints:
          phase_margin_deg: 89
        """)
    d = design_cglp(load_tuning_spec(spec))
    assert d.warnings and "gives PM >= 89 deg: at most" in d.warnings[0]
    assert d.loop.phase_margin_deg < 89.0


def test_loops_the_fast_model_cannot_take_are_refused_or_set_aside(tmp_path):
    # a second reset element in a target spec's loop: refused at load, before any sweep
    spec = write(tmp_path, TARGET_WITH_LOOP.format(plant=CONFIGS / "plant" / "spyder.yaml")
                 .replace("{type: pi, f_i_hz: 15}", "{type: cglp, order: 1, f_r_hz: 50, "
                          "gamma: 0.2, f_f_hz: 1500}"))
    with pytest.raises(SpecError, match=r"loop\.blocks: expected linear blocks after the CLOC "
                       r"filter.*found 1 reset state\(s\) besides"):
        load_tuning_spec(spec)
    # a controller file whose CLOC filter is not first: tuned without its loop, and said why;
    # with constraints on that loop: refused
    ctrl = yaml.safe_load((CONFIGS / "controllers" / "cloc_pi_1.yaml").read_text())
    blocks = ctrl["controller"]["blocks"]
    ctrl["controller"]["blocks"] = [blocks[1], blocks[0], blocks[2]]
    ctrl["plant"] = str(CONFIGS / "plant" / "spyder.yaml")
    write(tmp_path, yaml.safe_dump(ctrl), "ctrl.yaml")
    p = load_tuning_spec(write(tmp_path, "kind: cloc\ncontroller: ctrl.yaml\n", "t.yaml"))
    assert p.loop is None and "the CLOC filter is block 1" in p.loop_note
    assert p.slope_objective().centre_hz == 150.0  # still the controller's crossover
    with pytest.raises(SpecError, match="constraints: expected a loop the fast tuning model"):
        load_tuning_spec(write(tmp_path, "kind: cloc\ncontroller: ctrl.yaml\nconstraints: "
                               "{phase_margin_deg: 40}\n", "t.yaml"))


def test_frf_plant_loop_must_cover_crossover_and_third_harmonic(tmp_path):
    # the Spyder model sampled 1 Hz - 1 kHz as an FRF (no extrapolation beyond it)
    f = np.logspace(0, 3, 120)
    s = 2j * np.pi * f
    G = 1.429e8 / (175.9 * s**2 + 7738 * s + 1.361e6)
    rows = "".join(f"{float(a)!r},{float(b.real)!r},{float(b.imag)!r}\n" for a, b in zip(f, G,
                                                                                       strict=True))
    write(tmp_path, "freq_hz,re,im\n" + rows, "frf.csv")
    plant = write(tmp_path, "plant: {type: frf, file: frf.csv, output_unit: um}\n", "frf.yaml")
    ok = load_tuning_spec(write(tmp_path, TARGET_WITH_LOOP.format(plant=plant)))
    assert ok.loop is not None  # 150 Hz and 450 Hz are inside the FRF
    with pytest.raises(SpecError, match=r"loop\.crossover_hz: expected a crossover inside"):
        load_tuning_spec(write(tmp_path, TARGET_WITH_LOOP.format(plant=plant)
                               .replace("crossover_hz: 150", "crossover_hz: 1500")))
    # |L3/L1| at 400 Hz needs the plant at 1200 Hz: refused for the default criterion, taken
    # for one that needs no third harmonic
    far = TARGET_WITH_LOOP.format(plant=plant).replace("crossover_hz: 150", "crossover_hz: 400")
    with pytest.raises(SpecError, match=r"choose: expected the plant known at 3 x the crossover"):
        load_tuning_spec(write(tmp_path, far))
    assert load_tuning_spec(write(tmp_path, far + "choose: validity_margin\n")).loop is not None
