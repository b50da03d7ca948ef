"""``cloc --help`` start-up (issue 9 item 9), warm (second and later runs: files cached, numba
cache on disk), measured in the same run against two baselines:

* **eager**: the same help after importing what the package root and the command modules
  imported at module level before the fix (python-control and scipy via the model and the
  analysis, the tuning numba kernel, the simulation modules, matplotlib) -- the "before" of
  the change, re-measured here;
* **python**: a bare interpreter that imports typer (the floor of any typer CLI).

Targets: ``--help`` at least 3x faster than eager, and at most 4x the bare-typer floor (the
0.5 s goal of the issue on this machine's ~0.1 s floor).

Time to answer (issue 23 goal 1), in the same run:

* a controller spec with a bad value (``crossover_hz: -150``) refused by ``cloc bode`` in at
  most 3x ``python -c "import yaml, pydantic"``;
* ``cloc bode`` of the five paper controllers with ``--plant`` and figures in at most 3x
  ``python -c "import numpy, scipy.linalg"`` plus the figures' own cost, measured alone (a
  process that has the result already times importing matplotlib and rendering them).
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from bench._targets import target

ROOT = Path(__file__).resolve().parents[1]
HELP = "from cloc_cli.cli import main; main()"
EAGER = ("import matplotlib, cloc_cli.analysis.loop, cloc_cli.analysis.bode, cloc_cli.io.specs, "
         "cloc_cli.tuning.run, cloc_cli.tuning.kernel, cloc_cli.simulation.runs, "
         "cloc_cli.simulation.table2; " + HELP)
FLOOR = "import typer"
REPEATS = 5
TARGET_SPEEDUP = 3.0
TARGET_FLOOR_RATIO = 4.0
TARGET_BAD_SPEC_RATIO = 3.0
TARGET_BODE_RATIO = 3.0
PAPER = [str(ROOT / "configs" / "controllers" / f"{n}.yaml")
         for n in ("pid", "cglp_pid", "cglp_pi", "cloc_pi_1", "cloc_pi_2")]
PLANT = str(ROOT / "configs" / "plant" / "spyder.yaml")
#: The figures alone: the result is computed first (untimed), then matplotlib's import and
#: the rendering of every figure ``cloc bode`` writes are timed in the same process.
FIGURES_ALONE = f"""
import sys, time, tempfile
from cloc_cli.api.bode import bode
r = bode({PAPER!r}, plant={PLANT!r})
arts = r.artifacts()
t0 = time.perf_counter()
import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt
for name, a in arts.items():
    if a.kind == "png":
        fig = a.payload()
        fig.savefig(tempfile.mktemp(suffix=".png"), dpi=a.dpi)
        plt.close(fig)
print(time.perf_counter() - t0)
"""


def _verdict(ok: bool) -> str:
    return "met" if ok else "MISSED"


def _best(code: str, *args: str, repeats: int = REPEATS, ok: tuple = (0,)) -> float:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    cmd = [sys.executable, "-c", code, *args]
    subprocess.run(cmd, env=env, capture_output=True, check=False, timeout=300)  # warm caches
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = subprocess.run(cmd, env=env, capture_output=True, check=False, timeout=300)
        best = min(best, time.perf_counter() - t0)
        if out.returncode not in ok:
            raise RuntimeError(out.stderr.decode()[-2000:])
    return best


def _figures_alone(repeats: int = 2) -> float:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    best = float("inf")
    for _ in range(repeats):
        out = subprocess.run([sys.executable, "-c", FIGURES_ALONE], env=env,
                             capture_output=True, check=True, timeout=600)
        best = min(best, float(out.stdout.decode().split()[-1]))
    return best


def time_to_answer() -> list[str]:
    """Issue 23 goal 1: a bad spec's refusal and a paper bode run against their floors."""
    lines = []
    with tempfile.TemporaryDirectory() as tmp:
        bad = Path(tmp) / "bad.yaml"
        bad.write_text((ROOT / "configs" / "controllers" / "cloc_pi_1.yaml").read_text()
                       .replace("crossover_hz: 150", "crossover_hz: -150")
                       .replace("plant: ../plant/spyder.yaml", f"plant: {PLANT}"))
        t_bad = _best(HELP, "bode", str(bad), "--out", tmp, ok=(2,))
        t_yp = _best("import yaml, pydantic")
        t_bode = _best(HELP, "bode", *PAPER, "--plant", PLANT, "--out", tmp, repeats=3)
        t_nofig = _best(HELP, "bode", *PAPER, "--plant", PLANT, "--no-figures", "--out", tmp,
                        repeats=3)
        t_np = _best("import numpy, scipy.linalg")
        t_fig = _figures_alone()
    bad_ratio = t_bad / t_yp
    # the figures' share measured alone; the rest (imports, specs, DF, CSVs) against the floor.
    # On a loaded machine the two figure timings can differ by more than the rest: the
    # --no-figures run is the same rest measured directly.
    bode_ratio = max(t_bode - t_fig, t_nofig) / t_np
    bad_ok, bode_ok = bad_ratio <= TARGET_BAD_SPEC_RATIO, bode_ratio <= TARGET_BODE_RATIO
    lines += [
        f"bad spec refused by cloc bode:            {t_bad:.3f} s",
        f"python -c 'import yaml, pydantic':        {t_yp:.3f} s",
        f"bad spec / yaml+pydantic: {bad_ratio:.2f} (target <= {TARGET_BAD_SPEC_RATIO:.0f}: "
        f"{_verdict(bad_ok)})",
        f"cloc bode, 5 paper loops, figures:        {t_bode:.3f} s",
        f"  the figures alone (measured):           {t_fig:.3f} s",
        f"cloc bode, 5 paper loops, --no-figures:   {t_nofig:.3f} s",
        f"python -c 'import numpy, scipy.linalg':   {t_np:.3f} s",
        f"max(bode - figures, bode --no-figures) / numpy+scipy.linalg: {bode_ratio:.2f} "
        f"(target <= {TARGET_BODE_RATIO:.0f}: {_verdict(bode_ok)})",
    ]
    target(lines, bad_ok,
           f"bad spec refused in {bad_ratio:.2f}x yaml+pydantic (> {TARGET_BAD_SPEC_RATIO})")
    target(lines, bode_ok,
           f"cloc bode takes {bode_ratio:.2f}x numpy+scipy.linalg plus figures "
           f"(> {TARGET_BODE_RATIO})")
    return lines


def main() -> list[str]:
    t_help = _best(HELP, "--help")
    t_eager = _best(EAGER, "--help")
    t_floor = _best(FLOOR)
    speedup = t_eager / t_help
    floor_ratio = t_help / t_floor
    lines = [
        f"cloc --help (warm, best of {REPEATS}):           {t_help:.3f} s",
        f"eager imports + help (the state before):  {t_eager:.3f} s",
        f"bare python + typer (floor):              {t_floor:.3f} s",
        f"speed-up vs eager: {speedup:.1f}x (target >= {TARGET_SPEEDUP:.0f}x: "
        f"{_verdict(speedup >= TARGET_SPEEDUP)})",
        f"help / floor: {floor_ratio:.2f} (target <= {TARGET_FLOOR_RATIO:.0f}: "
        f"{_verdict(floor_ratio <= TARGET_FLOOR_RATIO)})",
    ]
    target(lines, speedup >= TARGET_SPEEDUP, f"--help speed-up {speedup:.1f}x < {TARGET_SPEEDUP}x")
    target(lines, floor_ratio <= TARGET_FLOOR_RATIO,
           f"--help takes {floor_ratio:.2f}x the typer floor (> {TARGET_FLOOR_RATIO})")
    return lines + time_to_answer()
