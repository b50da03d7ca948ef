"""Run every benchmark: ``python -m bench [NAME...]`` (``make bench``).

Each ``bench/bench_<topic>.py`` defines ``main() -> list[str]`` returning result lines and checks
its targets with :func:`bench._targets.target` (exit code 1 if any is missed). Results are ratios
against a baseline measured in the same run: these machines are noisy.
"""

from __future__ import annotations

import importlib
import pkgutil
import sys
import time
from pathlib import Path

from bench import _targets


def run(selected: list[str]) -> int:
    here = Path(__file__).parent
    names = sorted(m.name for m in pkgutil.iter_modules([str(here)])
                   if m.name.startswith("bench_"))
    if selected:
        names = [n for n in names if n in selected or n.removeprefix("bench_") in selected]
    for name in names:
        module = importlib.import_module(f"bench.{name}")
        print(f"== {name}", flush=True)
        t0 = time.perf_counter()
        for line in module.main():
            print(f"   {line}", flush=True)
        print(f"   ({time.perf_counter() - t0:.1f} s)", flush=True)
    return 1 if _targets.missed else 0


if __name__ == "__main__":
    sys.exit(run(sys.argv[1:]))
