"""Campaigns: seeded plant samples, controller variant grids, rank statistics by hand, and
sample 0 equal to `cloc table2` on the testbed."""

from __future__ import annotations

import numpy as np
import pytest

from cloc_cli.errors import SpecError
from cloc_cli.io.specs import load_campaign, load_controller, load_experiment
from cloc_cli.simulation.campaign import (
    RUN_FIELDS,
    STATUS_CODES,
    Campaign,
    CampaignController,
    CampaignRuns,
    PerturbationsSpec,
    VariantGridSpec,
    controller_variants,
    draw_samples,
    evaluate_task,
    rank_statistics,
    sample_plant,
)
from cloc_cli.simulation.table2 import TABLE2_COLUMNS, table2

from ..conftest import CONFIGS

TESTBED = CONFIGS / "experiments" / "spyder.yaml"


def _spec(tmp_path, body: str, name: str = "c.yaml"):
    path = tmp_path / name
    path.write_text(f"experiment: {TESTBED}\n" + body)
    return path


def test_samples_are_seeded_and_prefix_stable():
    exp = load_experiment(TESTBED)
    spec = PerturbationsSpec.model_validate({
        "mass": {"distribution": "uniform", "low": 0.8, "high": 1.2},
        "delay_samples": {"distribution": "uniform", "low": 0, "high": 1},
        "extra_resonance": {"probability": 0.5,
                            "frequency_hz": {"distribution": "loguniform", "low": 300,
                                             "high": 3000},
                            "damping": {"distribution": "fixed", "value": 0.01},
                            "relative_gain": {"distribution": "uniform", "low": -0.2,
                                              "high": 0.2}}})
    a = draw_samples(spec, 12, 7, exp)
    b = draw_samples(spec, 5, 7, exp)
    assert [repr(s) for s in a[:5]] == [repr(s) for s in b]  # prefix-stable (NaN-safe)
    assert a[0].values["mass"] != a[0].values["mass"]  # NaN: sample 0 is the nominal plant
    assert a[0].delay_samples == exp.delay and a[0].noise_seed == exp.seed
    masses = [s.values["mass"] for s in a[1:]]
    assert all(0.8 <= m <= 1.2 for m in masses) and len(set(masses)) == 11
    assert repr(draw_samples(spec, 12, 8, exp)[1]) != repr(a[1])
    modes = [s.extra_mode for s in a[1:]]
    assert any(m is None for m in modes) and any(m is not None for m in modes)


def test_perturbed_surrogate_scales_its_physics():
    """Mass x 1.21 lowers the first mode by 1.1 (k1, k2 kept): sqrt(k/m)."""
    exp = load_experiment(TESTBED)
    spec = PerturbationsSpec.model_validate({"mass": {"distribution": "fixed", "value": 1.21}})
    s1 = draw_samples(spec, 2, 0, exp)[1]
    p0 = exp.truth
    p1 = sample_plant(p0, s1)
    f0 = np.sort(np.abs(np.linalg.eigvals(p0.system.A)))[0]
    f1 = np.sort(np.abs(np.linalg.eigvals(p1.system.A)))[0]
    assert f0 / f1 == pytest.approx(1.1, rel=2e-3)  # c changes the mode only slightly
    assert p1.frequency_response([1e-3])[0] == pytest.approx(p0.frequency_response([1e-3])[0],
                                                             rel=1e-6)  # static gain kept


def test_physical_perturbations_need_a_two_mass_truth(tmp_path):
    spec = _spec(tmp_path, "samples: 2\nperturbations:\n  mass: {distribution: fixed, value: 2}\n")
    exact = tmp_path / "exact.yaml"
    exact.write_text((CONFIGS / "experiments" / "spyder_exact.yaml").read_text().replace(
        "references: ../references.yaml", f"references: {CONFIGS / 'references.yaml'}")
        + f"plant: {{model: {CONFIGS / 'plant' / 'spyder.yaml'}}}\n")
    spec.write_text(spec.read_text().replace(str(TESTBED), str(exact)))
    with pytest.raises(SpecError, match="two_mass truth plant"):
        load_campaign(spec, [CONFIGS / "controllers" / "pid.yaml"])


def test_variant_grid_of_cloc_pi_1():
    """6 reset orders x 2 w~_p x 2 low-passes = 24 variants; each keeps Table I's poles and
    a_rho paired, sets w~_p = factor x f_h and the low-pass corner."""
    c = load_controller(CONFIGS / "controllers" / "cloc_pi_1.yaml")
    grid = VariantGridSpec(controller="x", nonreset_poles_factor=[10, 1.5], reset_order="all",
                           lowpass_hz=[1500, 500])
    out = controller_variants(c, grid)
    assert len(out) == 24 and len({lab for lab, _, _ in out}) == 24
    label, v, setting = next(o for o in out if o[2]["reset_order"] == (1, 0, 2)
                             and o[2]["nonreset_poles_factor"] == 1.5
                             and o[2]["lowpass_hz"] == 500)
    assert label == "CLOC-PI 1 [wp 1.5 fh, order 1-0-2, lp 500 Hz]"
    cloc, pi, lp = v.blocks
    assert cloc.poles_hz == [76.6, 16.5, 355.5] and cloc.a_rho == [-0.22, 0.21, 0.1]
    assert cloc.nonreset_poles_hz == pytest.approx([1.5 * 1124.29] * 3)
    assert lp.f_hz == 500 and pi.f_i_hz == 15
    # the verbatim point of the grid compiles to the verbatim controller
    verb = next(o[1] for o in out if o[2] == {"nonreset_poles_factor": 10,
                                              "reset_order": (0, 1, 2), "lowpass_hz": 1500})
    a, b = verb.compile(), c.compile()
    np.testing.assert_allclose(a.A, b.A, rtol=1e-12)
    np.testing.assert_allclose(a.C, b.C, rtol=1e-9)
    with pytest.raises(SpecError, match="cloc block"):
        controller_variants(load_controller(CONFIGS / "controllers" / "pid.yaml"),
                            VariantGridSpec(controller="x", reset_order="all"))
    with pytest.raises(SpecError, match="permutation"):
        controller_variants(c, VariantGridSpec(controller="x", reset_order=[[0, 0, 1]]))


def _fake_result(values: np.ndarray) -> CampaignRuns:
    """A result whose Table II is ``values`` (controllers x samples x 7), NaN = diverged."""
    labels = ["PID", "CgLp-PID (GFORE)", "CLOC-PI 2"]
    n, S, _ = values.shape
    runs = np.full((n, S, 4, len(RUN_FIELDS)), np.nan)
    rms, mx = RUN_FIELDS.index("rms_error_nm"), RUN_FIELDS.index("max_error_nm")
    for j, (ref, col) in enumerate([(0, rms), (0, mx), (1, rms), (1, mx), (2, rms), (2, mx),
                                    (3, mx)]):
        runs[:, :, ref, col] = values[:, :, j]
    status = np.where(np.isfinite(runs[..., rms]) | np.isfinite(runs[..., mx]), 0,
                      STATUS_CODES.index("diverged")).astype(np.int8)
    ctrls = tuple(CampaignController(lab, None, True, lab) for lab in labels)
    camp = Campaign("t", None, ctrls, tuple(range(S)), 1, 0)
    return CampaignRuns(camp, runs, status, np.zeros((n, 8)))


def test_rank_statistics_by_hand():
    """Paper order (ref 1 RMS): PID 154.97 > CgLp-PID 144.23 > CLOC-PI 2 125.03.
    Sample 0: simulated 30 > 20 > 10 (same order): tau = +1, CLOC-PI 2 first.
    Sample 1: 10 < 20 < 30 (reversed): tau = -1, PID first.
    Sample 2: CLOC-PI 2 diverged (worst), PID 20, CgLp-PID 20 (tie for first): tau-b of
    (20, 20, inf) vs (154.97, 144.23, 125.03) = -2/sqrt(6); each tied controller gets 1/2."""
    v = np.full((3, 3, 7), 100.0)
    v[:, :, 0] = [[30, 10, 20], [20, 20, 20], [10, 30, np.nan]]
    for j in range(1, 7):
        v[:, :, j] = v[:, :, 0] + j
    stats = rank_statistics(_fake_result(v))
    np.testing.assert_allclose(stats.p_first[:, 0], [(0 + 1 + 0.5) / 3, 0.5 / 3, 1 / 3])
    np.testing.assert_allclose(stats.tau[:, 0], [1.0, -1.0, -2 / np.sqrt(6)], rtol=1e-12)
    assert np.all(np.isnan(stats.tau[:, 1]))  # the paper's ref 1 max column is all 500
    np.testing.assert_allclose(stats.mean_rank[:, 0], [(3 + 1 + 1.5) / 3, (2 + 2 + 1.5) / 3,
                                                       (1 + 3 + 3) / 3])


def test_sample_zero_is_cloc_table2(tmp_path):
    """The nominal sample of a campaign is exactly the testbed's Table II."""
    path = _spec(tmp_path, f"controllers: [{CONFIGS / 'controllers' / 'pid.yaml'}]\n"
                 "samples: 1\n")
    camp = load_campaign(path)
    runs, status, design = evaluate_task(camp, 0)
    exp = load_experiment(TESTBED)
    c = load_controller(CONFIGS / "controllers" / "pid.yaml", plant=exp.model)
    t = table2([("PID", "PID", c.compile(exp.model), exp.model)], exp)
    rms = RUN_FIELDS.index("rms_error_nm")
    assert runs[0, rms] == t.simulated[0, TABLE2_COLUMNS.index("ref1_rms_nm")]
    assert runs[3, RUN_FIELDS.index("max_error_nm")] == t.simulated[0, 6]
    # kp designed on the model, reported as cloc bode does: command per the model's output unit
    assert design[0] == pytest.approx(c.gain(exp.model) * 1e-6, rel=1e-12)


# ------------------------------------------------------------------ issue 22 (items 5, 8-10, 17)

C8 = """name: C8
plant: {plant}
controller:
  kp: auto
  crossover_hz: 150
  blocks:
    - type: cloc
      poles_hz: [10, 20, 40, 80, 160, 320, 640, 1280]
      zeros_hz: [15, 30, 60, 120, 240, 480, 960, 1920]
      a_rho: [0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1]
      alpha: -0.5
      beta: 0.9
      nonreset_poles_hz: [9000, 9000, 9000, 9000, 9000, 9000, 9000, 9000]
    - type: pi
      f_i_hz: 15
"""


def test_reset_order_all_is_counted_before_it_is_built(tmp_path, monkeypatch):
    """8 reset lags: 8! = 40,320 orders. The old code built every permutation (103 s) before
    comparing with limit_variants; now the count refuses first and nothing is built."""
    from cloc_cli.simulation.campaign import build as build_module
    from cloc_cli.simulation.campaign import variant_count

    ctrl = tmp_path / "c8.yaml"
    ctrl.write_text(C8.format(plant=CONFIGS / "plant" / "spyder.yaml"))
    c8 = load_controller(ctrl)
    assert variant_count(c8, VariantGridSpec(controller="x", reset_order="all",
                                             lowpass_hz=[1, 2])) == 2 * 40320

    def never(*args, **kwargs):
        raise AssertionError("variants built before they were counted")

    monkeypatch.setattr(build_module, "controller_variants", never)
    spec = _spec(tmp_path, f"controllers: [{CONFIGS / 'controllers' / 'pid.yaml'}]\nsamples: 1\n"
                 f"variants:\n  - controller: {ctrl}\n    reset_order: all\n")
    with pytest.raises(SpecError, match=r"variants: .*limit_variants = 2000.*40,321"):
        load_campaign(spec)


@pytest.mark.parametrize("body,key,fragment", [
    ("mass: {distribution: fixed, value: 0}", "perturbations.mass", "factor in (0, "),
    ("mass: {distribution: uniform, low: -1, high: 1}", "perturbations.mass", "from -1"),
    ("gain: {distribution: normal, mean: 1, std: 0.1}", "perturbations.gain", "unbounded"),
    ("stiffness: {distribution: normal, mean: 1, std: 0.01, low: 5, high: 6}",
     "perturbations.stiffness", "holding"),
    ("delay_samples: {distribution: fixed, value: -3}", "perturbations.delay_samples",
     "command delay"),
    ("extra_resonance: {frequency_hz: {distribution: fixed, value: 500}, damping: "
     "{distribution: fixed, value: 0.01}, relative_gain: {distribution: fixed, value: 1e300}}",
     "perturbations.extra_resonance.relative_gain", "rigid-body"),
])
def test_perturbations_are_physical_with_their_key(tmp_path, body, key, fragment):
    """Mass 0: ZeroDivisionError; negative mass: every run diverged (exit 0); a truncated
    normal outside its mass drew inf (an empty samples.csv cell, the plant never moved);
    delay -3 named `computation_delay_samples`; relative gain 1e300: LinAlgError from a pool
    worker. Each is now one SpecError with the campaign's key path, before any work."""
    spec = _spec(tmp_path, f"controllers: [{CONFIGS / 'controllers' / 'pid.yaml'}]\nsamples: 2\n"
                 f"perturbations:\n  {body}\n")
    with pytest.raises(SpecError) as info:
        load_campaign(spec)
    assert info.value.key_path == key, str(info.value)
    assert fragment in str(info.value) and "\n" not in str(info.value)


def test_non_finite_sample_plant_names_the_perturbation():
    from cloc_cli.simulation.campaign import PlantSample, check_sample_plants
    from cloc_cli.simulation.testbed import ExtraMode

    exp = load_experiment(TESTBED)
    values = {k: float("nan") for k in ("mass", "stiffness", "damping", "gain",
                                        "second_mode_stiffness", "amplifier_bandwidth",
                                        "delay_samples", "extra_mode_hz", "extra_mode_damping",
                                        "extra_mode_relative_gain")}
    bad = PlantSample(1, 0, values, 0.0, ExtraMode(500.0, 0.01, 1e300))
    with pytest.raises(SpecError) as info:
        check_sample_plants(exp, [bad])
    assert info.value.key_path == "perturbations.extra_resonance"


def test_variant_with_a_non_finite_design_names_its_grid(tmp_path):
    """A low-pass corner of 1e-300 Hz: LinAlgError from the design (in a pool worker for large
    grids); now one SpecError naming variants[0]."""
    from cloc_cli.simulation.campaign import clear_caches, run_campaign

    spec = _spec(tmp_path, f"controllers: [{CONFIGS / 'controllers' / 'pid.yaml'}]\nsamples: 1\n"
                 f"variants:\n  - controller: {CONFIGS / 'controllers' / 'pid.yaml'}\n"
                 "    lowpass_hz: [1e-300]\n")
    camp = load_campaign(spec)
    clear_caches()
    with pytest.raises(SpecError) as info:
        run_campaign(camp, workers=1)
    assert info.value.key_path == "variants[0]", str(info.value)
    assert "finite" in str(info.value)


# ------------------------------------------------------------------ issue 20 item 4


def _table2_of(specs, exp):
    entries = []
    for spec in specs:
        c = load_controller(spec, plant=exp.model)
        entries.append((c.name, c.name, c.compile(exp.model), exp.model))
    return table2(entries, exp)


def test_any_controllers_on_any_experiment_rank_like_table2(tmp_path):
    """The campaign takes a controller list and an experiment (the library arguments of
    `--controller`/`--experiment`); on the nominal plant its Table II and its Kendall tau per
    column equal `cloc table2`'s, diverged runs included (the two used different rules: table2
    dropped the diverged CLOC-PI rows, the campaign ranked them worst)."""
    from cloc_cli.api.campaign import PAPER_SPECS, campaign
    from cloc_cli.simulation import ranking

    exp = load_experiment(TESTBED)
    res = campaign(None, controllers=list(PAPER_SPECS), experiment=TESTBED, samples=1,
                   workers=1)
    t = _table2_of(PAPER_SPECS, exp)
    assert np.isnan(t.simulated).any()  # the verbatim CLOC-PI loops diverge on the testbed
    np.testing.assert_array_equal(res.runs.table2()[:, 0, :], t.simulated)
    np.testing.assert_array_equal(res.stats.tau[0], t.kendall_tau)
    expected = [ranking.kendall_tau(t.simulated[:, j], t.paper[:, j]) for j in range(7)]
    np.testing.assert_array_equal(t.kendall_tau, expected)
    nominal = {r["column"]: r for r in res.rows("kendall_tau_nominal.csv")}
    assert nominal["ref1_max_nm"]["kendall_tau"] is None  # the paper's column is all 500
    assert nominal["ref1_rms_nm"]["n_compared"] == 5  # diverged rows compared, as worst
    vs = [r for r in res.rows("vs_paper.csv") if r["column"] == "ref1_rms_nm"]
    assert [r["paper_row"] for r in vs] == list(t.controllers)
    assert [r["paper_rank"] for r in vs] == [5.0, 4.0, 3.0, 2.0, 1.0]


def test_campaign_on_the_voice_coil_stage(tmp_path):
    """A user's stage (not the Spyder; transfer-function truth, so only drive gain and delay
    are perturbed) with its own controllers: runs, ranks among them, no paper row to compare
    with (tau undefined and said so), sample 0 is its Table II."""
    from cloc_cli.api.campaign import campaign

    from .._voicecoil import CONTROLLERS, EXPERIMENT

    spec = tmp_path / "vc.yaml"
    spec.write_text(f"name: vc\nexperiment: {EXPERIMENT}\nsamples: 3\nseed: 2\nperturbations:\n"
                    "  gain: {distribution: uniform, low: 0.8, high: 1.2}\n"
                    "  delay_samples: {distribution: uniform, low: 0.5, high: 1.5}\n")
    res = campaign(spec, controllers=list(CONTROLLERS), workers=1)
    assert res.runs.runs.shape[:2] == (3, 3)
    exp = load_experiment(EXPERIMENT)
    t = _table2_of(CONTROLLERS, exp)
    np.testing.assert_array_equal(res.runs.table2()[:, 0, :], t.simulated)
    np.testing.assert_allclose(res.stats.p_first.sum(axis=0), 1.0, rtol=1e-12)
    assert np.all(np.isnan(res.stats.tau))
    assert all(r["samples_defined"] == 0 for r in res.rows("kendall_tau.csv"))
    assert all(r["paper_row"] is None for r in res.rows("vs_paper.csv"))
    gains = [r["gain"] for r in res.rows("samples.csv")]
    assert np.isnan(gains[0]) and all(0.8 <= g <= 1.2 for g in gains[1:])


def test_the_pool_inherits_the_feedforward_computed_before_it_forks():
    # each worker computed the filtered feedforward of the design model again (40 ms of its
    # first chunk on the paper campaign, issue 23 goal 5): it is computed once, before the fork,
    # and equals the direct computation bit for bit
    from cloc_cli.simulation.campaign import evaluate as ev
    from cloc_cli.simulation.feedforward import plant_key
    from cloc_cli.simulation.runs import feedforward_signal
    from cloc_cli.simulation.table2 import TABLE2_REFERENCES

    camp = load_campaign(CONFIGS / "campaigns" / "table2_robustness.yaml", samples=2)
    ev.clear_caches()
    ev._prepare(camp)
    refs, ff = ev._references(camp)
    models = {plant_key(ev._model(camp, e)): ev._model(camp, e) for e in camp.controllers}
    assert set(ff) == {(key, k) for key in models for k in TABLE2_REFERENCES}
    for (key, k), value in ff.items():
        assert np.array_equal(value, feedforward_signal(models[key], camp.experiment, refs[k]))
    ev.clear_caches()


def _child_blas_loads() -> tuple[int, list[int]]:
    """In a forked worker: libraries loaded by the BLAS controls, and the thread counts
    inside ``single_blas_thread``."""
    import ctypes

    from cloc_cli.simulation import _blas

    loads = []
    real = ctypes.CDLL
    ctypes.CDLL = lambda *a, **k: loads.append(a) or real(*a, **k)
    try:
        controls = _blas._openblas_controls()
        with _blas.single_blas_thread():
            inside = [get() for get, _ in controls]
    finally:
        ctypes.CDLL = real
    return len(loads), inside


def test_a_forked_worker_keeps_the_parents_blas_controls():
    # the controls were cached per process id, so every forked worker loaded the OpenBLAS
    # libraries again (13 ms of its first chunk): the parent's functions stay valid after fork
    import multiprocessing as mp

    from cloc_cli.simulation import _blas

    if "fork" not in mp.get_all_start_methods():
        pytest.skip("no fork on this platform")
    if not _blas._openblas_controls():
        pytest.skip("numpy without a bundled OpenBLAS")
    with mp.get_context("fork").Pool(1) as pool:
        loads, inside = pool.apply(_child_blas_loads)
    assert loads == 0 and inside and all(n == 1 for n in inside)


def test_a_feedforward_that_fails_before_the_fork_is_left_to_the_task(monkeypatch):
    # the task reports a failing feedforward as it did (a SpecError naming the controller or
    # the sample, or the library's own error): the pre-fork computation only skips it
    from cloc_cli.simulation import runs
    from cloc_cli.simulation.campaign import evaluate as ev

    def broken(*args, **kwargs):
        raise RuntimeError("feedforward")

    monkeypatch.setattr(runs, "feedforward_signal", broken)
    camp = load_campaign(CONFIGS / "campaigns" / "table2_robustness.yaml", samples=2)
    ev.clear_caches()
    ev._prepare(camp)
    assert ev._references(camp)[1] == {}
    ev.clear_caches()
