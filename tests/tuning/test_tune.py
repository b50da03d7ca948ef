"""Tests of ``cloc tune``: the batched objective, the sweep engines, resume, refinement, tuned
filters, CgLp design modes and bad specs.

Reference values come from the core DF (:func:`cloc_cli.model.df.describing_function`, itself
checked
against exact simulation in test_df.py) applied to the compiled CLOC block, one combination at a
time; or from closed forms stated in REFERENCE.md.
"""

from __future__ import annotations

import dataclasses
import math
import textwrap

import numpy as np
import pytest

from cloc_cli.analysis.periodic import simulated_harmonics
from cloc_cli.errors import SpecError
from cloc_cli.io.checkpoints import ChunkStore
from cloc_cli.io.formats.tune import best_columns, tuned_controller
from cloc_cli.io.specs import load_controller, load_tuning_spec
from cloc_cli.model.df import describing_function
from cloc_cli.tuning.cglp_design import design_cglp
from cloc_cli.tuning.kernel import filter_response_batch
from cloc_cli.tuning.model import build_model, evaluate, evaluate_numpy, evaluate_reference
from cloc_cli.tuning.objective import Objective
from cloc_cli.tuning.problem import ClocProblem
from cloc_cli.tuning.refine import refine
from cloc_cli.tuning.run import landscape_slices, tune_cloc
from cloc_cli.tuning.sweep import grid_values, sweep

from ..conftest import CONFIGS

# the Table I filters, as the shipped tuning specs define them from the paper controllers
SPECS = {"cloc1": "cloc_pi_1.yaml", "cloc2": "cloc_pi_2.yaml"}
TABLE_I = {  # paper, Table I: what the specs must reproduce
    "cloc1": dict(poles=[16.5, 76.6, 355.5], zeros=[35.55, 165.0, 766.0], a_rho=[0.21, -0.22, 0.1]),
    "cloc2": dict(poles=[27.0, 85.4, 270.0], zeros=[48.0, 151.8, 480.3], a_rho=[0.29, -0.26, 0.3]),
}


def problem(key="cloc1", **kw) -> ClocProblem:
    return dataclasses.replace(load_tuning_spec(CONFIGS / "tuning" / SPECS[key]), **kw)


def band_rms(p: ClocProblem) -> ClocProblem:
    """The problem with the objective of earlier versions: RMS of the interval slopes over the
    band (uniform weights)."""
    return dataclasses.replace(p, objective=Objective("band", "rms", p.centre_hz,
                                                      p.objective_band_hz, points=p.points))


def test_grid_values_matlab_range():
    assert np.array_equal(grid_values(1.0), [-1.0, 0.0, 1.0])
    assert grid_values(0.01).size == 201
    assert grid_values(0.3)[-1] == pytest.approx(0.8)
    assert grid_values(2.0).tolist() == [-1.0, 1.0]


@pytest.mark.parametrize("key", ["cloc1", "cloc2"])
def test_batched_objective_equals_one_at_a_time_reference(key):
    p = problem(key)
    model = build_model(p)
    rng = np.random.default_rng(7)
    gammas = np.vstack([rng.uniform(-1, 1, size=(12, 3)), p.reference_a_rho, [1, 1, 1],
                        [-1, -1, -1], [0, 0, 0]])
    ref = evaluate_reference(p, gammas)
    fast = evaluate(model, gammas)
    vec = evaluate_numpy(model, gammas)
    assert ref.valid.all() and fast.valid.all() and vec.valid.all()
    for res in (fast, vec):
        np.testing.assert_allclose(res.objective, ref.objective, rtol=1e-9, atol=0)
        np.testing.assert_allclose(res.gain_slope, ref.gain_slope, rtol=0, atol=1e-8)
        np.testing.assert_allclose(res.phase_slope, ref.phase_slope, rtol=0, atol=1e-8)


def test_linear_filter_matches_crone_frequency_response():
    # with A_rho = I the filter is linear: the precomputed model must give its plain FRF
    p = problem()
    model = build_model(p)
    G, ok = filter_response_batch(model.E, model.u, model.P, model.Q, np.ones((1, 3)))
    frf = p.system(np.ones(3)).frequency_response(model.omega)
    assert ok.all()
    np.testing.assert_allclose(G[0], frf, rtol=1e-10)


def small_sweep(**kw):
    model = build_model(problem(), points=9)
    return sweep(model, 0.1, top=4, chunk_size=2048, **kw)


def assert_same_sweep(a, b):
    for key in ("gammas", "objective", "gain_slope", "phase_slope", "landscape"):
        np.testing.assert_array_equal(getattr(a, key), getattr(b, key), err_msg=key)


def test_workers_and_dask_give_identical_results():
    from distributed import LocalCluster

    one = small_sweep(workers=1)
    two = small_sweep(workers=2)
    assert one.chunks == 5 and one.combinations == 21**3
    assert_same_sweep(one, two)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                      dashboard_address=None) as cluster:
        dsk = small_sweep(scheduler=cluster.scheduler_address)
    assert_same_sweep(one, dsk)
    # the grid optimum is the landscape minimum
    assert one.objective[0] == pytest.approx(float(np.nanmin(one.landscape)), rel=1e-6)


def test_resume_after_interrupt_is_identical(tmp_path):
    full = small_sweep()
    calls = []

    def stop_after_two(done, total):
        calls.append(done)
        if done >= 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        small_sweep(checkpoints=ChunkStore(tmp_path), progress=stop_after_two)
    assert len(list(tmp_path.glob("chunk_*.npz"))) == 2
    resumed = small_sweep(checkpoints=ChunkStore(tmp_path))
    assert resumed.resumed_chunks == 2
    assert_same_sweep(full, resumed)
    # a different sweep in the same folder does not reuse those chunks
    other = sweep(build_model(problem(), points=7), 0.1, top=4, chunk_size=2048,
                       checkpoints=ChunkStore(tmp_path))
    assert other.resumed_chunks == 0


@pytest.mark.parametrize("key", ["cloc1", "cloc2"])
def test_refined_never_worse_and_slopes_within_reported_tolerance(key):
    p = band_rms(problem(key))
    res = tune_cloc(p, step=0.1, points=15, top=3)
    assert res.chosen is None and res.tuned is res.best[0]  # rms: no family
    # refine() keeps a seed it cannot improve, so "never worse" holds by construction; what can
    # fail is that the optimiser really improves on the 0.1 grid (measured 0.7 % / 2.5 %)
    assert res.best_refined.objective < 0.999 * res.best_grid.objective
    assert res.best[0].source == "refined"
    for a, b in zip(res.best[:-1], res.best[1:], strict=True):
        assert a.objective <= b.objective
    # independent check with the core DF of the compiled tuned block at the band frequencies
    g = res.tuned_a_rho
    hr = describing_function(p.system(g), res.model.omega)
    assert hr.valid.all()
    G = hr.harmonic(1)
    h = res.model.log10_step
    sg = np.diff(20 * np.log10(np.abs(G))) / h
    sp = np.degrees(np.angle(G[1:] / G[:-1])) / h
    t_g, t_p = p.target_slopes
    J = math.sqrt((np.sum(((sg - t_g) / abs(t_g)) ** 2)
                   + np.sum(((sp - t_p) / t_p) ** 2)) / (2 * sg.size))
    assert J == pytest.approx(res.best[0].objective, rel=1e-9)
    # band-average slopes deviate by at most sqrt(2) J (relative), as documented
    assert abs(np.mean(sg) - t_g) / abs(t_g) <= math.sqrt(2) * J
    assert abs(np.mean(sp) - t_p) / t_p <= math.sqrt(2) * J
    assert np.mean(sg) == pytest.approx(res.best[0].gain_slope, abs=1e-9)
    # the tuned filter is better than Table I's a_rho under this objective (see docs/tune.md)
    assert res.best[0].objective < res.reference.objective


def test_refinement_from_a_coarse_grid_improves_on_it():
    model = build_model(band_rms(problem()))
    ref = refine(model, [[0.5, 0.5, 0.5]])
    seed = evaluate(model, [[0.5, 0.5, 0.5]]).objective[0]
    assert ref.points[0].objective < 0.9 * seed
    assert np.all(np.abs(ref.points[0].gammas) <= 1)


def write(tmp_path, text, name="spec.yaml"):
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return path


BASE = """\
kind: cloc
alpha: -0.5
beta: 0.9475
n: 3
"""


@pytest.mark.parametrize("extra, cli, message", [
    ("band_hz: []\n", [], "expected a band [f_l, f_h] with 2 entries; found 0 entries"),
    ("band_hz: [100, 100]\n", [], "expected f_l < f_h; found [100.0, 100.0]"),
    ("band_hz: [1000, 10]\n", [], "expected f_l < f_h"),
    ("centre_hz: 150\ndecades: 0\n", [], "expected centre_hz > 0 and decades > 0"),
    ("band_hz: [10, 1000]\nn: 0\n", [], "n: expected N, the number of pole/zero pairs"),
    ("band_hz: [10, 1000]\nstep: 0\n", [], "step: expected a grid step delta in (0, 2]"),
    ("band_hz: [10, 1000]\n", ["--step", "2.5"], "--step: expected a grid step delta in (0, 2]"),
    ("band_hz: [10, 1000]\n", ["--step", "-0.1"], "expected a grid step delta in (0, 2]"),
    ("band_hz: [10, 1000]\nbeta: -0.2\n", [], "beta: expected beta > 0"),
    ("band_hz: [10, 1000]\nbeta: 0\n", [], "beta: expected beta > 0"),
    ("band_hz: [10, 1000]\n", ["--points", "2"], "--points: expected an integer number"),
    ("band_hz: [10, 1000]\nbogus: 1\n", [], "unknown key 'bogus'"),
])
def test_bad_specs_exit_2(tmp_path, runner, cli_app, extra, cli, message):
    # keys in ``extra`` override those of BASE
    lines = {}
    for line in (BASE + extra).splitlines():
        lines[line.split(":")[0]] = line
    spec = write(tmp_path, "\n".join(lines.values()) + "\n")
    result = runner.invoke(cli_app, ["tune", str(spec), "--out", str(tmp_path / "out"), *cli])
    assert result.exit_code == 2, result.output
    assert message in result.output
    assert not (tmp_path / "out").exists()


def test_large_run_needs_yes(tmp_path, runner, cli_app):
    spec = write(tmp_path, BASE.replace("n: 3", "n: 5") + "band_hz: [10, 1000]\n")
    result = runner.invoke(cli_app, ["tune", str(spec), "--step", "0.01", "--out",
                                     str(tmp_path / "out")])
    assert result.exit_code == 2
    assert "very large run" in result.output and "--yes" in result.output
    assert "328,080,401,001 combinations" in result.output  # 201^5
    assert not (tmp_path / "out").exists()


def test_cli_end_to_end_resume_byte_identical_and_tuned_yaml_loads(tmp_path, runner, cli_app):
    spec = CONFIGS / "tuning" / "cloc_pi_1.yaml"
    args = ["tune", str(spec), "--step", "0.04", "--points", "9", "--top", "3",
            "--workers", "1"]
    a = tmp_path / "a"
    res = runner.invoke(cli_app, [*args, "--out", str(a)])
    assert res.exit_code == 0, res.output
    folder = a / "tune" / "cloc_pi_1"
    names = sorted(p.name for p in folder.iterdir())
    assert names == ["best.csv", "df_vs_target.png", "family.csv", "landscape.npz",
                     "landscape.png", "summary.csv", "tuned.yaml"]
    # interrupted run: two chunks checkpointed by the library, then the CLI resumes
    b = tmp_path / "b"
    prob = load_tuning_spec(spec)
    model = build_model(prob, 9)

    def stop(done, total):
        if done >= 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        sweep(model, 0.04, top=3, checkpoints=ChunkStore(b / "tune" / "cloc_pi_1" / "checkpoint"),
                   progress=stop)
    res = runner.invoke(cli_app, [*args, "--out", str(b)])
    assert res.exit_code == 0, res.output
    assert "resumed 2 of 5 chunks" in res.output
    for name in ("best.csv", "summary.csv", "family.csv", "landscape.npz", "tuned.yaml"):
        assert (folder / name).read_bytes() == (b / "tune" / "cloc_pi_1" / name).read_bytes()
    assert not (b / "tune" / "cloc_pi_1" / "checkpoint").exists()
    lines = (folder / "best.csv").read_text().splitlines()
    assert lines[0] == ",".join(best_columns(3, loop=True))
    assert lines[0].startswith("gamma_1,gamma_2,gamma_3,gain_slope_db_per_dec,"
                               "phase_slope_deg_per_dec,objective,source,local_gain_slope")
    # the family choice first, then the top 3, then Table I's a_rho
    assert ",family," in lines[1] and ",reference," in lines[-1] and len(lines) == 6
    assert "inf" not in (folder / "best.csv").read_text()
    # tuned.yaml is a controller spec loadable from the output folder (absolute plant path)
    ctrl = load_controller(folder / "tuned.yaml")
    block = ctrl.blocks[0]
    assert block.type == "cloc"
    assert block.a_rho == pytest.approx([float(v) for v in lines[1].split(",")[:3]], abs=0)
    assert ctrl.plant is not None and ctrl.kp == "auto"
    ctrl.compile()
    with np.load(folder / "landscape.npz") as z:
        assert z["objective"].shape == (51, 51, 51)
        assert z["slice_1_2"].shape == (51, 51)


def test_spec_from_target_reproduces_table_i_lists(tmp_path):
    prob = load_tuning_spec(CONFIGS / "tuning" / "cloc_1_from_target.yaml")
    # REFERENCE.md: the CRONE formula on this band reproduces Table I to < 3e-4 relative
    np.testing.assert_allclose(prob.poles_hz, TABLE_I["cloc1"]["poles"], rtol=3e-4)
    np.testing.assert_allclose(prob.zeros_hz, TABLE_I["cloc1"]["zeros"], rtol=3e-4)
    np.testing.assert_allclose(prob.nonreset_hz, 11242.9, rtol=1e-12)
    assert prob.target_slopes == pytest.approx((-10.0, 125.0), abs=0.05)  # REFERENCE.md
    text = tuned_controller(prob, [0.1, -0.2, 0.3])
    path = write(tmp_path, text, "tuned.yaml")
    ctrl = load_controller(path)
    assert ctrl.blocks[0].a_rho == [0.1, -0.2, 0.3]
    np.testing.assert_allclose(ctrl.blocks[0].poles_zeros_hz()[0], prob.poles_hz, rtol=1e-12)


def test_table_i_controller_spec_is_the_reference(tmp_path):
    prob = load_tuning_spec(CONFIGS / "tuning" / "cloc_pi_2.yaml")
    assert prob.reference_a_rho.tolist() == TABLE_I["cloc2"]["a_rho"]
    assert prob.poles_hz.tolist() == TABLE_I["cloc2"]["poles"]
    with pytest.raises(SpecError, match="expected the filter from the controller file only"):
        load_tuning_spec(write(tmp_path, f"kind: cloc\ncontroller: "
                                    f"{CONFIGS / 'controllers' / 'cloc_pi_2.yaml'}\nn: 3\n"))


# ----------------------------------------------------------------------------- CgLp


def cglp_problem(tmp_path, text):
    return load_tuning_spec(write(tmp_path, "kind: cglp\n" + textwrap.dedent(text)))


def test_cglp_corner_mode_gfore_closed_form(tmp_path):
    # REFERENCE.md: w_r / w_ralpha = sqrt(1 + theta^2), theta = 4 (1 - g) / (pi (1 + g));
    # at gamma = 0: theta = 4/pi, ratio = 1.6190 (the Clegg |G_1| w = 1.61899)
    ratio = math.hypot(1, 4 / math.pi)
    d = design_cglp(cglp_problem(tmp_path, f"""\
        order: 1
        f_r_hz: 150
        f_ralpha_hz: {150 / ratio!r}
        f_f_hz: 1500
        """))
    assert d.mode == "corner" and d.gamma == pytest.approx(0.0, abs=1e-12)
    assert d.hf_phase_lead_deg == pytest.approx(51.85, abs=0.01)  # REFERENCE.md


def test_cglp_gamma_mode_inverts_corner_mode(tmp_path):
    for order in (1, 2):
        d = design_cglp(cglp_problem(tmp_path, f"""\
            order: {order}
            f_r_hz: 78.9
            gamma: -0.2
            f_f_hz: 1500
            """))
        back = design_cglp(cglp_problem(tmp_path, f"""\
            order: {order}
            f_r_hz: 78.9
            f_ralpha_hz: {d.f_ralpha_hz!r}
            f_f_hz: 1500
            """))
        assert back.gamma == pytest.approx(-0.2, abs=1e-9)
        assert d.hf_gain_ratio == pytest.approx((78.9 / d.f_ralpha_hz) ** order, rel=1e-12)


def test_cglp_phase_lead_mode_gives_requested_lead(tmp_path):
    d = design_cglp(load_tuning_spec(CONFIGS / "tuning" / "cglp_fore_lead.yaml"))
    assert d.mode == "phase_lead"
    # independent check: the exact time-domain steady state of the designed CgLp (not the DF
    # formula the design inverted); both are exact, to ~1e-9 relative
    G = simulated_harmonics(d.system(), 2 * math.pi * 150, (1,))[0]
    assert math.degrees(np.angle(G)) == pytest.approx(40.0, abs=1e-6)
    assert -1 < d.gamma < 1
    with pytest.raises(SpecError, match="expected a phase lead the CgLp can give"):
        design_cglp(cglp_problem(tmp_path, """\
            order: 1
            f_r_hz: 5000
            phase_lead_deg: 80
            at_hz: 150
            f_f_hz: 50000
            """))


def test_cglp_cli_writes_loadable_controller(tmp_path, runner, cli_app):
    spec = CONFIGS / "tuning" / "cglp_pi_gsore.yaml"
    res = runner.invoke(cli_app, ["tune", str(spec), "--out", str(tmp_path)])
    assert res.exit_code == 0, res.output
    folder = tmp_path / "tune" / "cglp_pi_gsore"
    ctrl = load_controller(folder / "tuned.yaml")
    f_ralpha, gamma = ctrl.blocks[0].resolved()
    # same corner as Table I's w_ralpha = 68.6138 Hz, through the core GSORE correction
    assert f_ralpha == pytest.approx(68.6138, rel=1e-9)
    assert (folder / "cglp.csv").exists() and (folder / "cglp_df.png").exists()


def test_cglp_spec_needs_exactly_one_mode(tmp_path):
    with pytest.raises(SpecError, match="expected exactly one of f_ralpha_hz, gamma or "
                       "phase_lead_deg; found f_ralpha_hz, gamma"):
        cglp_problem(tmp_path, "order: 1\nf_r_hz: 100\nf_ralpha_hz: 50\ngamma: 0.1\n"
                     "f_f_hz: 1000\n")


def test_landscape_slices_cut_from_the_sweep_equal_evaluated_slices():
    """Slices through the grid optimum taken from the stored landscape (float32) equal slices
    evaluated afresh, to float32 precision (6e-8 relative; 1e-6 allowed)."""
    res = tune_cloc(load_tuning_spec(CONFIGS / "tuning" / "cloc_pi_1.yaml"), step=0.1,
                         points=11, top=3)
    centre = res.best_grid.gammas
    cut = landscape_slices(res.model, res.sweep.values, centre, res.sweep.landscape)
    fresh = landscape_slices(res.model, res.sweep.values, centre)
    assert [(s.i, s.j) for s in cut] == [(0, 1), (0, 2), (1, 2)]
    for a, b in zip(cut, fresh, strict=True):
        np.testing.assert_allclose(a.objective, b.objective, rtol=1e-6)
