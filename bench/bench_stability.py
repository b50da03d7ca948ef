"""Benchmarks of the sampled reset-map certificate (`cloc stability --sampled`).

* The LMI assembled for Clarabel directly against the same LMI through cvxpy (compile + solve),
  on the issue's Clegg loop at 100 Hz (N = 344 samples, 690 transitions): a ratio of the same
  run.
* Per paper loop at 10 kHz (Tustin): the feasibility solve and the margin improvement, with the
  estimate given before solving, the ratio to the Clegg solve of the same run, the tail length
  N, the LMI size, the verified margin and the outcome; the four together against 5 minutes.
"""

from __future__ import annotations

import time
from pathlib import Path

from bench._targets import target

ROOT = Path(__file__).resolve().parents[1]
PAPER = ("cglp_pid", "cglp_pi", "cloc_pi_1", "cloc_pi_2")


def main() -> list[str]:
    from cloc_cli.io.specs import load_controller
    from cloc_cli.model.plant import plant_from_tf
    from cloc_cli.model.system import ResetSystem
    from cloc_cli.stability import sampled as ss

    lines = []
    clegg = ResetSystem([[0.0]], [1.0], [1.0], 0.0, [0.0], ("clegg",))
    loop = ss.sampled_loop(plant_from_tf([1.0, 1.0], [1.0, 0.2, 0.0]), clegg, 0.01)
    zl = loop.transformed(ss.lyapunov_scaling(loop.Phi))
    trs = ss._transitions(zl, 344, {})
    t0 = time.perf_counter()
    direct = ss._solve_lmi(trs, zl.n)
    t_direct = time.perf_counter() - t0
    t0 = time.perf_counter()
    ref = ss._solve_lmi_cvxpy(trs, zl.n)
    t_cvxpy = time.perf_counter() - t0
    ratio = t_cvxpy / t_direct
    lines.append(f"Clegg at 100 Hz, N = 344, {len(trs)} transitions: direct Clarabel "
                 f"{t_direct:.2f} s (t = {direct.t:.6g}), cvxpy {t_cvxpy:.2f} s "
                 f"(t = {ref.t:.6g}): {ratio:.1f}x")
    target(lines, ratio >= 2.0, "direct Clarabel assembly at least 2x faster than cvxpy")
    # both stop at Clarabel's interior-point tolerances on a problem whose P reaches 1e6: their
    # margins agree to 0.2 % here (1e-4 on the small problem of the tests)
    target(lines, abs(direct.t - ref.t) <= 1e-2 * abs(ref.t),
           "direct and cvxpy margins agree within 1 %")
    total = 0.0
    for name in PAPER:
        ctrl = load_controller(ROOT / "configs" / "controllers" / f"{name}.yaml")
        sl = ss.sampled_loop(ctrl.plant, ctrl.compile(ctrl.plant), 1e-4)
        t0 = time.perf_counter()
        cert = ss.sampled_certificate(sl, seed=0, max_refinements=0)
        wall = time.perf_counter() - t0
        total += wall
        lines.append(f"{ctrl.name} at 10 kHz: N = {cert.N}, {cert.n_transitions} transitions, "
                     f"{cert.n_sign_rows} sign rows, {cert.size.get('variables')} variables; "
                     f"estimate {cert.estimate_seconds:.0f} s per solve, {cert.n_solves} solves "
                     f"{cert.solve_seconds:.1f} s ({cert.solve_seconds / t_direct:.1f}x the "
                     f"Clegg solve), whole certificate {wall:.1f} s; {cert.status}, certified "
                     f"{cert.certified}, margin {cert.margin:.3g}")
        target(lines, cert.certified and cert.margin >= 100 * ss.VERIFY_MARGIN,
               f"{ctrl.name} certified with margin >= 100x the threshold")
    lines.append(f"four sampled certificates together: {total:.0f} s")
    target(lines, total <= 300, "the paper's sampled certificates in under 5 minutes")
    return lines


if __name__ == "__main__":
    for line in main():
        print(line)
