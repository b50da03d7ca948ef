"""Cost of one realisability-constrained CLOC design (issue 20): the CLOC-1 design of
configs/tuning/cloc_pi_1_design.yaml on the +-10 V testbed (64 structures x 6,859 A_rho on the
fast DF model, then closed-loop Table II runs on 17 plants for up to 48 DF-front candidates) on 2
workers: wall time against the 10-minute target, and the closed-loop simulations spent.
"""

from __future__ import annotations

import time
from pathlib import Path

from bench._targets import target
from cloc_cli.api.tune import tune

ROOT = Path(__file__).resolve().parents[1]
SPEC = ROOT / "configs" / "tuning" / "cloc_pi_1_design.yaml"
TARGET_S = 600.0


def main() -> list[str]:
    lines = []
    t0 = time.perf_counter()
    report = tune(SPEC, workers=2)
    wall = time.perf_counter() - t0
    d = report.design
    simulated = sum(c.simulated for c in d.candidates)
    lines.append(f"CLOC-1 design: {wall:.1f} s on 2 workers (target < {TARGET_S:.0f} s); "
                 f"{d.df_evaluations:,} DF evaluations, {len(d.candidates)} DF candidates, "
                 f"{simulated} simulated, {d.simulations} closed-loop simulations "
                 f"({d.simulations / max(wall, 1e-9):.1f} per s)")
    c = d.chosen
    if c is not None:
        lines.append(f"chosen: phase slope {c.phase_slope:.4g} deg/dec, PM {c.phase_margin:.4g} "
                     f"deg, peak |u| {c.peak_command:.4g} V, realisable {c.realisable}")
    target(lines, wall <= TARGET_S, f"CLOC-1 design took {wall:.0f} s > {TARGET_S:.0f} s")
    return lines
