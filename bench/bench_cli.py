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
  ``python -c "import numpy, scipy.linalg"`` plus the figures' own cost, measured alone: two
  processes compute the result the same way, one then imports matplotlib and renders every
  figure, and the figures' cost is the difference of the two processes' CPU (so it holds what
  the figures cost at the process's end too: freeing matplotlib's objects at exit is about
  0.09 s CPU, which a clock read inside the process before its exit did not count);
* the same ``cloc bode`` with ``--no-figures`` in at most 3x that floor.

Three ratios, each printed with its target and checked on its own.

Each is printed as a wall-time and a CPU-time ratio (user + sys of the process) of the same
run; the targets are judged on CPU time. On a quiet machine the two agree (the commands are
single-threaded); on this shared 2-core machine under load, wall time mostly measures the
scheduler (ratios of 2.6x and 4.7x were measured for the same code in two runs).
"""

from __future__ import annotations

import os
import resource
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
#: The figures alone: the result is computed first, then (with the argument ``figures``)
#: matplotlib is imported and every figure ``cloc bode`` writes rendered; the figures' cost is
#: this process's CPU with the argument less its CPU without (:func:`_figures_alone`). Both
#: start as the CLI does (``import cloc_cli.cli``): without its one BLAS thread, OpenBLAS's
#: spinning threads made the two processes 6-11 s CPU at load 4 and their difference noise.
FIGURES_ALONE = f"""
import sys, tempfile
import cloc_cli.cli  # the CLI's process settings (one BLAS thread, the Agg backend), in both runs
from cloc_cli.api.bode import bode
r = bode({PAPER!r}, plant={PLANT!r})
arts = r.artifacts()
if sys.argv[1:] == ["figures"]:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    for name, a in arts.items():
        if a.kind == "png":
            fig = a.payload()
            fig.savefig(tempfile.mktemp(suffix=".png"), dpi=a.dpi)
            plt.close(fig)
"""


def _verdict(ok: bool) -> str:
    return "met" if ok else "MISSED"


def _env() -> dict:
    """The children's environment: this tree first on the path, and bytecode caching on (an
    inherited ``PYTHONDONTWRITEBYTECODE`` would make every run compile cloc_cli from source
    while the floors' packages load their cached bytecode: the warm-up run writes it, as a
    user's first run does). The children run in the tree's root: ``python -c`` puts the working
    folder first on the path, so another folder's cloc_cli would be timed instead."""
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    # like for like: the CLI runs numpy with one BLAS thread (cloc_cli/cli/__init__.py), so the
    # floors do too (with OpenBLAS's default threads `import numpy, scipy.linalg` took 0.39 s
    # CPU at load 4 against 0.31-0.33 s, making the ratios look 1.2x better; review)
    for name in ("GOTO_NUM_THREADS", "OMP_NUM_THREADS"):
        env.pop(name, None)
    env["OPENBLAS_NUM_THREADS"] = "1"
    return env


def _best(code: str, *args: str, repeats: int = REPEATS, ok: tuple = (0,)) -> float:
    env = _env()
    cmd = [sys.executable, "-c", code, *args]
    subprocess.run(cmd, env=env, cwd=ROOT, capture_output=True, check=False, timeout=300)  # warm
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = subprocess.run(cmd, env=env, cwd=ROOT, capture_output=True, check=False, timeout=300)
        best = min(best, time.perf_counter() - t0)
        if out.returncode not in ok:
            raise RuntimeError(out.stderr.decode()[-2000:])
    return best


def _best_wall_cpu(code: str, *args: str, repeats: int = REPEATS, ok: tuple = (0,)
                   ) -> tuple[float, float]:
    """Best wall time and best CPU time (user + sys of the child process) of ``repeats`` runs
    after one warm-up run."""
    env = _env()
    cmd = [sys.executable, "-c", code, *args]
    subprocess.run(cmd, env=env, cwd=ROOT, capture_output=True, check=False, timeout=600)  # warm
    wall = cpu = float("inf")
    for _ in range(repeats):
        r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        out = subprocess.run(cmd, env=env, cwd=ROOT, capture_output=True, check=False, timeout=600)
        wall = min(wall, time.perf_counter() - t0)
        r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu = min(cpu, r1.ru_utime - r0.ru_utime + r1.ru_stime - r0.ru_stime)
        if out.returncode not in ok:
            raise RuntimeError(out.stderr.decode()[-2000:])
    return wall, cpu


def _figures_alone(repeats: int = 3) -> tuple[float, float]:
    """Wall and CPU time of importing matplotlib and rendering every figure: the best
    process that does it less the best process that computes the same result without it."""
    with_figures = _best_wall_cpu(FIGURES_ALONE, "figures", repeats=repeats)
    without = _best_wall_cpu(FIGURES_ALONE, repeats=repeats)
    return with_figures[0] - without[0], with_figures[1] - without[1]


def time_to_answer() -> list[str]:
    """Issue 23 goal 1: a bad spec's refusal and a paper bode run against their floors, as
    wall-time and CPU-time ratios of the same run; the targets are judged on CPU time."""
    lines = []
    with tempfile.TemporaryDirectory() as tmp:
        bad = Path(tmp) / "bad.yaml"
        bad.write_text((ROOT / "configs" / "controllers" / "cloc_pi_1.yaml").read_text()
                       .replace("crossover_hz: 150", "crossover_hz: -150")
                       .replace("plant: ../plant/spyder.yaml", f"plant: {PLANT}"))
        out = str(Path(tmp) / "out")
        t_bad = _best_wall_cpu(HELP, "bode", str(bad), "--out", out, ok=(2,))
        t_yp = _best_wall_cpu("import yaml, pydantic")
        t_bode = _best_wall_cpu(HELP, "bode", *PAPER, "--plant", PLANT, "--out", out,
                                repeats=3)
        t_nofig = _best_wall_cpu(HELP, "bode", *PAPER, "--plant", PLANT, "--no-figures",
                                 "--out", out, repeats=3)
        t_np = _best_wall_cpu("import numpy, scipy.linalg")
        t_fig = _figures_alone()
    # ratios per measure (0: wall, 1: CPU), each against its own target: the refusal against
    # yaml+pydantic; bode with figures less the figures' own cost (measured alone) and bode
    # --no-figures against numpy+scipy.linalg (on a loaded machine the two figure timings can
    # differ by more than the rest, so both are checked)
    ratios = [
        ("bad spec refused / yaml+pydantic", [t_bad[i] / t_yp[i] for i in (0, 1)],
         TARGET_BAD_SPEC_RATIO),
        ("(bode with figures - figures alone) / numpy+scipy.linalg",
         [(t_bode[i] - t_fig[i]) / t_np[i] for i in (0, 1)], TARGET_BODE_RATIO),
        ("bode --no-figures / numpy+scipy.linalg", [t_nofig[i] / t_np[i] for i in (0, 1)],
         TARGET_BODE_RATIO),
    ]

    def row(label: str, t: tuple[float, float]) -> str:
        return f"{label:42s}{t[0]:8.3f} s wall {t[1]:8.3f} s CPU"

    lines += [
        "time to answer (best of the runs; CPU = user + sys of the process; targets judged "
        f"on CPU time, which a loaded machine inflates less; load average "
        f"{os.getloadavg()[0]:.1f})",
        row("bad spec refused by cloc bode:", t_bad),
        row("python -c 'import yaml, pydantic':", t_yp),
        row("cloc bode, 5 paper loops, figures:", t_bode),
        row("  the figures alone (measured):", t_fig),
        row("cloc bode, 5 paper loops, --no-figures:", t_nofig),
        row("python -c 'import numpy, scipy.linalg':", t_np),
        f"bode with figures: {t_bode[1]:.3f} s CPU against its budget "
        f"{TARGET_BODE_RATIO:.0f} x {t_np[1]:.3f} + {t_fig[1]:.3f} (figures) = "
        f"{TARGET_BODE_RATIO * t_np[1] + t_fig[1]:.3f} s CPU",
    ]
    for label, r, goal in ratios:
        ok = r[1] <= goal
        lines.append(f"{label}: {r[0]:.2f} wall, {r[1]:.2f} CPU (target <= {goal:.0f} "
                     f"CPU: {_verdict(ok)})")
        target(lines, ok, f"{label} = {r[1]:.2f} CPU (> {goal:.0f})")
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
