"""Issue 23 goal 1: a bad spec is refused before the heavy imports. The time itself is a ratio in
bench/bench_cli.py (``time_to_answer``); here, what a refusal imports, counted in one
subprocess (a fresh interpreter: in-process, other tests have imported everything already)."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from .._reliability import CONFIGS, ROOT, cloc_env

#: Modules a refused spec must not have imported: the computation's dependencies, the CLI's
#: table/progress library (only drawn after a result), and the library's computation layers.
#: numpy is not listed: the controller blocks' schema (``cloc_cli.model.blocks``) imports it.
HEAVY = ("scipy", "control", "matplotlib", "numba", "cvxpy", "dask", "rich",
         "cloc_cli.analysis", "cloc_cli.simulation", "cloc_cli.tuning", "cloc_cli.plotting")

_CODE = """
import json, sys
from cloc_cli.cli import app
found = []
for args in json.loads(sys.argv[1]):
    try:
        app(args, prog_name="cloc")
    except SystemExit as exit:
        found.append([exit.code, sorted(m for m in json.loads(sys.argv[2]) if m in sys.modules)])
print(json.dumps(found))
"""


def test_bad_specs_are_refused_before_heavy_imports(tmp_path):
    """A controller spec with a bad value (``crossover_hz: -150``) and a transfer-function plant
    spec with a bad value, each refused by ``cloc bode`` with exit code 2 before scipy,
    python-control, matplotlib, numba, rich or the computation modules are imported. On the
    old code the CLI imported rich at start-up, and reading any plant spec imported the
    simulation testbed (scipy.optimize) before validating it; a bad own plant spec of a
    controller was refused after the model (scipy) was imported."""
    bad = tmp_path / "bad.yaml"
    bad.write_text((CONFIGS / "controllers" / "cloc_pi_1.yaml").read_text()
                   .replace("crossover_hz: 150", "crossover_hz: -150")
                   .replace("plant: ../plant/spyder.yaml",
                            f"plant: {CONFIGS / 'plant' / 'spyder.yaml'}"))
    assert "crossover_hz: -150" in bad.read_text()
    bad_plant = tmp_path / "bad_plant.yaml"
    bad_plant.write_text((CONFIGS / "plant" / "spyder.yaml").read_text()
                         .replace("den: [175.9, 7738, 1.361e+6]", "den: [175.9, .nan, 1.361e+6]"))
    assert ".nan" in bad_plant.read_text()
    out_dir = tmp_path / "out"
    runs = [["bode", str(bad), "--out", str(out_dir)],
            ["bode", str(CONFIGS / "controllers" / "pid.yaml"), "--plant", str(bad_plant),
             "--out", str(out_dir)],
            ["bode", str(_bad_own_plant(tmp_path)), "--out", str(out_dir)]]
    out = subprocess.run([sys.executable, "-c", _CODE, json.dumps(runs), json.dumps(HEAVY)],
                         capture_output=True, text=True, env=cloc_env(), cwd=ROOT, timeout=120)
    assert out.returncode == 0, out.stderr
    (code1, loaded1), (code2, loaded2), (code3, loaded3) = json.loads(
        out.stdout.strip().splitlines()[-1])
    assert "controller.crossover_hz" in out.stderr and "plant.den" in out.stderr, out.stderr
    assert "own_plant.yaml: plant.den" in out.stderr, out.stderr
    assert (code1, code2, code3) == (2, 2, 2), out.stderr
    assert loaded1 == [], f"refusing a bad controller spec imported {loaded1}"
    assert loaded2 == [], f"refusing a bad --plant spec imported {loaded2}"
    assert loaded3 == [], f"refusing a bad own plant spec imported {loaded3}"
    assert not out_dir.exists()  # nothing written


def _bad_own_plant(tmp_path):
    """A controller spec (cloc_pi_1) whose own plant spec has a NaN denominator coefficient."""
    plant = tmp_path / "own_plant.yaml"
    plant.write_text((CONFIGS / "plant" / "spyder.yaml").read_text()
                     .replace("den: [175.9, 7738, 1.361e+6]", "den: [175.9, .nan, 1.361e+6]"))
    ctrl = tmp_path / "ctrl.yaml"
    ctrl.write_text((CONFIGS / "controllers" / "cloc_pi_1.yaml").read_text()
                    .replace("plant: ../plant/spyder.yaml", "plant: own_plant.yaml"))
    assert "plant: own_plant.yaml" in ctrl.read_text() and ".nan" in plant.read_text()
    return ctrl


def test_check_specs_refuses_as_loading_does(tmp_path):
    """``check_specs`` (what ``cloc bode`` runs before its imports) raises the error loading
    raises, for a bad controller value, a bad own plant, a missing own plant, and a bad
    ``--plant``; it reads a controller's own plant where loading does (also when
    ``resolve_kp`` re-solves K_p on a given plant); good specs pass."""
    from cloc_cli.errors import SpecError
    from cloc_cli.io.specs import check_specs, load_controller, load_plant

    ctrl = _bad_own_plant(tmp_path)
    bad_value = tmp_path / "bad_value.yaml"
    bad_value.write_text((CONFIGS / "controllers" / "pid.yaml").read_text()
                         .replace("crossover_hz: 150", "crossover_hz: -150"))
    missing = tmp_path / "missing.yaml"
    missing.write_text(ctrl.read_text().replace("own_plant.yaml", "nowhere.yaml"))
    good_plant = CONFIGS / "plant" / "spyder.yaml"
    for spec in (ctrl, bad_value, missing):
        with pytest.raises(SpecError) as loading:
            load_controller(spec)
        with pytest.raises(SpecError) as checking:
            check_specs([spec])
        assert str(checking.value) == str(loading.value)
    with pytest.raises(SpecError) as loading:
        load_plant(tmp_path / "own_plant.yaml")
    with pytest.raises(SpecError) as checking:
        check_specs([CONFIGS / "controllers" / "pid.yaml"], tmp_path / "own_plant.yaml")
    assert str(checking.value) == str(loading.value) and "plant.den" in str(loading.value)
    # the design plant is read also when K_p is re-solved on the given plant (it gives the
    # unit of a numeric kp): a bad one is refused alike by both
    with pytest.raises(SpecError) as loading:
        load_controller(ctrl, plant=load_plant(good_plant), resolve_kp=True)
    with pytest.raises(SpecError) as checking:
        check_specs([ctrl], good_plant, resolve_kp=True)
    assert str(checking.value) == str(loading.value)
    check_specs([CONFIGS / "controllers" / f"{n}.yaml" for n in ("pid", "cloc_pi_2")],
                good_plant)


#: What ``cloc bode --no-figures`` of the paper loops must not import: python-control and
#: scipy.signal (the model does its linear algebra with numpy/scipy.linalg), matplotlib (only
#: for figures), numba (the DF kernel is for large batches), and the layers above analysis.
NOT_FOR_CSVS = ("control", "scipy.signal", "matplotlib", "numba", "cvxpy", "dask",
                "cloc_cli.simulation", "cloc_cli.steady", "cloc_cli.stability", "cloc_cli.tuning",
                "cloc_cli.plotting")


def test_paper_bode_without_figures_imports_only_what_it_computes_with(tmp_path):
    """``cloc bode`` of the five paper controllers with ``--no-figures``, in a fresh
    interpreter: the CSVs are written and none of :data:`NOT_FOR_CSVS` is imported. On the
    old code the plant spec imported the simulation testbed."""
    paper = [str(CONFIGS / "controllers" / f"{n}.yaml")
             for n in ("pid", "cglp_pid", "cglp_pi", "cloc_pi_1", "cloc_pi_2")]
    runs = [["bode", *paper, "--plant", str(CONFIGS / "plant" / "spyder.yaml"), "--no-figures",
             "--out", str(tmp_path)]]
    out = subprocess.run([sys.executable, "-c", _CODE, json.dumps(runs),
                          json.dumps(NOT_FOR_CSVS)],
                         capture_output=True, text=True, env=cloc_env(), cwd=ROOT, timeout=300)
    assert out.returncode == 0, out.stderr
    [(code, loaded)] = json.loads(out.stdout.strip().splitlines()[-1])
    assert code in (0, None), out.stderr
    assert loaded == [], f"cloc bode --no-figures imported {loaded}"
    written = sorted(p.name for p in (tmp_path / "bode").iterdir())
    assert written == sorted(["summary.csv", "PID.csv", "CgLp-PID_GFORE.csv",
                              "CgLp-PI_GSORE.csv", "CLOC-PI_1.csv", "CLOC-PI_2.csv"]), written
