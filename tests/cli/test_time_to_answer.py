"""Issue 23 goal 1: a bad spec is refused before the heavy imports. The time itself is a ratio in
bench/bench_cli.py (``time_to_answer``); here, what a refusal imports, counted in one
subprocess (a fresh interpreter: in-process, other tests have imported everything already)."""

from __future__ import annotations

import json
import subprocess
import sys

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
    simulation testbed (scipy.optimize) before validating it."""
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
             "--out", str(out_dir)]]
    out = subprocess.run([sys.executable, "-c", _CODE, json.dumps(runs), json.dumps(HEAVY)],
                         capture_output=True, text=True, env=cloc_env(), cwd=ROOT, timeout=120)
    assert out.returncode == 0, out.stderr
    (code1, loaded1), (code2, loaded2) = json.loads(out.stdout.strip().splitlines()[-1])
    assert "controller.crossover_hz" in out.stderr and "plant.den" in out.stderr, out.stderr
    assert (code1, code2) == (2, 2), out.stderr
    assert loaded1 == [], f"refusing a bad controller spec imported {loaded1}"
    assert loaded2 == [], f"refusing a bad plant spec imported {loaded2}"
    assert not out_dir.exists()  # nothing written
