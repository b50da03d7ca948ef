"""CgLp corner design: ``gamma`` from ``(w_r, w_ralpha)``, ``w_ralpha`` from ``gamma``,
``gamma`` for a phase lead, or ``(gamma, w_r)`` for a loop phase margin with the least third
harmonic; with a loop, every mode reports the loop and the constraints it misses.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
import scipy.optimize

from ..analysis.loop import LoopSummary, loop_summary
from ..errors import SpecError
from ..model import cglp as cglp_lib
from ..model.blocks import CgLp
from ..model.df import describing_function
from ..model.system import ResetSystem
from .problem import TWO_PI, CglpProblem, LoopConstraints

# ----------------------------------------------------------------------------- CgLp


@dataclass(frozen=True)
class CglpDesign:
    """A CgLp designed by :func:`design_cglp` (Hz, degrees).

    ``phase_lead_deg`` is the DF phase of the whole CgLp at ``at_hz`` (None without ``at_hz``);
    ``hf_gain_ratio`` is ``M(gamma) = (w_r / w_ralpha)^order``; ``hf_phase_lead_deg`` is the
    asymptotic phase lead of the reset lag over its linear base. With a loop, ``loop`` is the
    core-path summary of the whole loop (``K_p`` solved for the crossover) and ``warnings``
    name the constraints it misses."""

    name: str
    mode: str
    order: int
    f_r_hz: float
    f_ralpha_hz: float
    gamma: float
    f_f_hz: float
    damping: float
    at_hz: float | None
    phase_lead_deg: float | None
    hf_gain_ratio: float
    hf_phase_lead_deg: float
    loop: LoopSummary | None = None
    warnings: tuple[str, ...] = ()
    #: ``cglp.csv`` rows of the other candidates evaluated (loop mode: one per ``f_r``).
    candidates: tuple = ()

    def block(self) -> CgLp:
        return CgLp(type="cglp", order=self.order, f_r_hz=self.f_r_hz, gamma=self.gamma,
                    f_f_hz=self.f_f_hz, damping=self.damping)

    def system(self) -> ResetSystem:
        return self.block().compile()



def cglp_row(d: CglpDesign) -> dict:
    """The ``cglp.csv`` row of a design (columns :data:`CGLP_COLUMNS`)."""
    return dict(mode=d.mode, order=d.order, f_r_hz=d.f_r_hz, f_ralpha_hz=d.f_ralpha_hz,
                gamma=d.gamma, f_f_hz=d.f_f_hz, damping=d.damping, at_hz=d.at_hz,
                phase_lead_deg=d.phase_lead_deg, hf_gain_ratio=d.hf_gain_ratio,
                hf_phase_lead_deg=d.hf_phase_lead_deg, **_loop_row(d.loop), chosen=1)


def _loop_row(s: LoopSummary | None) -> dict:
    if s is None:
        return dict.fromkeys(CGLP_LOOP_COLUMNS)
    return dict(kp=s.kp, crossover_hz=s.crossover_hz, phase_margin_deg=s.phase_margin_deg,
                gain_margin_db=s.gain_margin_db, lower_gain_margin_db=s.lower_gain_margin_db,
                third_harmonic_db=s.third_harmonic_ratio_db)


CGLP_LOOP_COLUMNS = ("kp", "crossover_hz", "phase_margin_deg", "gain_margin_db",
                     "lower_gain_margin_db", "third_harmonic_db")
CGLP_COLUMNS = ("mode", "order", "f_r_hz", "f_ralpha_hz", "gamma", "f_f_hz", "damping", "at_hz",
                "phase_lead_deg", "hf_gain_ratio", "hf_phase_lead_deg", *CGLP_LOOP_COLUMNS,
                "chosen")


def cglp_phase_deg(order: int, f_r_hz: float, gamma: float, f_f_hz: float, damping: float,
                   f_hz: float) -> float:
    """DF phase (deg) of the CgLp with ``gamma`` (corner from the correction) at ``f_hz``."""
    blk = CgLp(type="cglp", order=order, f_r_hz=f_r_hz, gamma=float(gamma), f_f_hz=f_f_hz,
               damping=damping)
    G = describing_function(blk.compile(), [TWO_PI * f_hz]).harmonic(1)[0]
    return float(np.degrees(np.angle(G)))


def design_cglp(problem: CglpProblem) -> CglpDesign:
    """Design a CgLp by one of three modes.

    * ``corner`` (``f_ralpha_hz`` given): ``gamma`` from ``(w_r, w_ralpha)`` by the corner
      correction ``(w_r / w_ralpha)^order = M(gamma)`` (GFORE closed form
      ``gamma = (4 - pi theta)/(4 + pi theta)``, ``theta = sqrt((w_r/w_ralpha)^2 - 1)``; GSORE:
      ``M`` = high-frequency DF gain of the reset double integrator, inverted numerically).
    * ``gamma`` (``gamma`` given): ``w_ralpha = w_r / M(gamma)^(1/order)``.
    * ``phase_lead`` (``phase_lead_deg`` at ``at_hz``): the ``gamma`` (with its corrected
      ``w_ralpha``) for which the DF phase of the whole CgLp (reset lag, lead, roll-off) at
      ``at_hz`` equals the required lead. ``gamma`` is scanned on (-1, 1] and bracketed roots are
      refined by Brent's method; of several roots the largest ``gamma`` (least reset, smallest
      higher harmonics) is taken.
    * ``loop`` (``loop:`` and ``constraints.phase_margin_deg``, none of the above): see
      :func:`_design_cglp_loop`.

    With a loop every mode reports the loop's figures and warns on missed constraints.
    """
    s = problem.spec
    if s.f_f_hz is not None:
        f_f = s.f_f_hz
    else:
        f_f = 10.0 * (s.crossover_hz if s.crossover_hz is not None else problem.loop.crossover_hz)
    mode = problem.mode
    if mode == "loop":
        return _design_cglp_loop(problem, float(f_f))
    if mode == "corner":
        try:
            gamma = cglp_lib.gamma_from_corner(s.f_r_hz, s.f_ralpha_hz, s.order)
        except SpecError as err:
            raise err.located(file=problem.source, prefix="f_ralpha_hz") from None
    elif mode == "gamma":
        gamma = float(s.gamma)
    else:
        target = float(s.phase_lead_deg)

        def lead(g):
            return cglp_phase_deg(s.order, s.f_r_hz, g, f_f, s.damping, s.at_hz) - target

        grid = np.linspace(-0.98, 1.0, 100)
        vals = np.array([lead(g) for g in grid])
        roots = [k for k in range(grid.size - 1) if np.sign(vals[k]) != np.sign(vals[k + 1])]
        if not roots:
            k = int(np.argmax(vals))
            raise SpecError(f"expected a phase lead the CgLp can give at {s.at_hz} Hz; found "
                            f"{target} deg > the maximum {vals[k] + target:.4g} deg "
                            f"(gamma = {grid[k]:.3g})", file=problem.source,
                            key_path="phase_lead_deg")
        k = roots[-1]
        gamma = float(scipy.optimize.brentq(lead, grid[k], grid[k + 1], xtol=1e-12))
    f_ralpha = (s.f_ralpha_hz if mode == "corner"
                else cglp_lib.omega_ralpha_from_gamma(s.f_r_hz, gamma, s.order))
    at = s.at_hz
    phase = None if at is None else cglp_phase_deg(s.order, s.f_r_hz, gamma, f_f, s.damping, at)
    design = CglpDesign(problem.name, mode, s.order, float(s.f_r_hz), float(f_ralpha), gamma,
                        float(f_f), float(s.damping), at, phase,
                        cglp_lib.hf_gain_ratio(gamma, s.order),
                        cglp_lib.hf_phase_lead_deg(gamma, s.order))
    return _with_loop(problem, design)


def cglp_loop_summary(problem: CglpProblem, block: CgLp) -> LoopSummary:
    """Core-path loop summary of the problem's loop with ``block`` as its CgLp (``K_p`` solved
    for the crossover)."""
    ctrl = problem.loop.controller(block)
    shape = ctrl.shape()
    kp = ctrl.gain(shape=shape)
    return loop_summary(problem.name, shape.scaled(kp), problem.loop.plant, kp)


def _constraint_shortfalls(c: LoopConstraints, s: LoopSummary) -> list[str]:
    """What the core-path loop summary ``s`` misses of the constraints ``c``."""
    out = []
    if s.crossover_hz is None:
        return ["the loop has no 0 dB crossover"]
    if c.phase_margin_deg is not None and s.phase_margin_deg < c.phase_margin_deg - 1e-6:
        out.append(f"PM {s.phase_margin_deg:.4g} deg < {c.phase_margin_deg:g}")
    if c.gain_margin_db is not None and s.gain_margin_db is not None and \
            s.gain_margin_db < c.gain_margin_db:
        out.append(f"GM {s.gain_margin_db:.4g} dB < {c.gain_margin_db:g}")
    if c.lower_gain_margin_db is not None and s.lower_gain_margin_db is not None and \
            -s.lower_gain_margin_db < c.lower_gain_margin_db:
        out.append(f"gain-reduction margin {-s.lower_gain_margin_db:.4g} dB < "
                   f"{c.lower_gain_margin_db:g}")
    if c.third_harmonic_max_db is not None and s.third_harmonic_ratio_db is not None and \
            c.third_harmonic_range_hz is None and s.third_harmonic_ratio_db > \
            c.third_harmonic_max_db:
        out.append(f"|L3/L1| {s.third_harmonic_ratio_db:.4g} dB > {c.third_harmonic_max_db:g}")
    return out


def _with_loop(problem: CglpProblem, design: CglpDesign) -> CglpDesign:
    """Add the whole loop's figures (core path) and warn on missed constraints."""
    if problem.loop is None:
        return design
    s = cglp_loop_summary(problem, design.block())
    missed = _constraint_shortfalls(problem.constraints, s)
    warnings = [f"the designed loop misses the constraints: {'; '.join(missed)}"] if missed \
        else []
    return dataclasses.replace(design, loop=s, warnings=tuple(warnings))


#: Grid of the loop mode: reset factors scanned for each f_r before Brent's method.
_CGLP_GAMMAS = np.linspace(-0.95, 1.0, 40)
_CGLP_FR_POINTS = 9


def _design_cglp_loop(problem: CglpProblem, f_f: float) -> CglpDesign:
    """Loop mode: for each ``f_r`` (log grid over ``f_r_range_hz``) the largest ``gamma`` (the
    least reset) whose DF phase margin at the crossover equals the required one (Brent on a
    scanned bracket); of those, the one with the smallest ``|L3/L1|`` at the crossover that
    meets the other constraints (core loop summary). ``K_p`` is re-solved for the crossover
    at every candidate (the phase margin there does not depend on it)."""
    s = problem.spec
    lp = problem.loop
    c = problem.constraints
    w_c = TWO_PI * lp.crossover_hz
    P_c = complex(lp.plant.frequency_response(np.array([w_c]))[0])
    P3 = complex(lp.plant.frequency_response(np.array([3 * w_c]))[0])

    def block(f_r, g):
        return CgLp(type="cglp", order=s.order, f_r_hz=float(f_r), gamma=float(g),
                    f_f_hz=f_f, damping=s.damping)

    def figures(f_r, g):
        shape = lp.controller(block(f_r, g)).shape()
        G1, G3 = describing_function(shape, [w_c], harmonics=(1, 3)).values[0]
        pm = (math.degrees(np.angle(G1 * P_c)) + 180.0) % 360.0
        pm = pm - 360.0 if pm > 180.0 else pm
        ratio = abs(G3 * P3) / abs(G1 * P_c)
        return pm, 20 * math.log10(ratio) if ratio > 0 else -math.inf  # gamma = 1: linear

    lo, hi = problem.f_r_range_hz
    f_rs = np.logspace(math.log10(lo), math.log10(hi), _CGLP_FR_POINTS if hi > lo else 1)
    candidates = []
    best_pm = (-math.inf, None, None)
    for f_r in f_rs:
        pms = np.array([figures(f_r, g)[0] for g in _CGLP_GAMMAS])
        k = int(np.argmax(pms))
        if pms[k] > best_pm[0]:
            best_pm = (float(pms[k]), f_r, float(_CGLP_GAMMAS[k]))
        d = pms - c.phase_margin_deg
        roots = [i for i in range(d.size - 1) if d[i] >= 0 > d[i + 1]]
        if not roots:
            continue
        i = roots[-1]
        g = float(scipy.optimize.brentq(lambda x, f_r=f_r: figures(f_r, x)[0]
                                        - c.phase_margin_deg, _CGLP_GAMMAS[i],
                                        _CGLP_GAMMAS[i + 1], xtol=1e-12))
        candidates.append((figures(f_r, g)[1], float(f_r), g))
    warnings = []
    if not candidates:
        pm, f_r, g = best_pm
        warnings.append(f"no (gamma, f_r) with f_r in [{lo:g}, {hi:g}] Hz gives PM >= "
                        f"{c.phase_margin_deg:g} deg: at most {pm:.4g} deg (f_r = {f_r:.4g} Hz, "
                        f"gamma = {g:.3g}), short by {c.phase_margin_deg - pm:.3g} deg")
        candidates = [(figures(f_r, g)[1], float(f_r), g)]
    chosen = None
    for _h3, f_r, g in sorted(candidates):
        summ = cglp_loop_summary(problem, block(f_r, g))
        if not _constraint_shortfalls(dataclasses.replace(c, phase_margin_deg=None), summ):
            chosen = (f_r, g, summ)
            break
    if chosen is None:
        _h3, f_r, g = min(candidates)
        summ = cglp_loop_summary(problem, block(f_r, g))
        warnings.append("no candidate meets the other constraints: "
                        + "; ".join(_constraint_shortfalls(c, summ)))
        chosen = (f_r, g, summ)
    f_r, g, summ = chosen

    def design(f_r, g, summ, warnings=()):
        return CglpDesign(problem.name, "loop", s.order, f_r,
                          cglp_lib.omega_ralpha_from_gamma(f_r, g, s.order), g, f_f,
                          float(s.damping), lp.crossover_hz,
                          cglp_phase_deg(s.order, f_r, g, f_f, s.damping, lp.crossover_hz),
                          cglp_lib.hf_gain_ratio(g, s.order),
                          cglp_lib.hf_phase_lead_deg(g, s.order), summ, tuple(warnings))

    others = []
    for _h3, f_c, g_c in sorted(candidates, key=lambda c: c[1]):
        if f_c == f_r and g_c == g:
            continue
        row = cglp_row(design(f_c, g_c, cglp_loop_summary(problem, block(f_c, g_c))))
        row["chosen"] = 0
        others.append(row)
    if hi > lo and (math.isclose(f_r, lo, rel_tol=1e-9) or math.isclose(f_r, hi, rel_tol=1e-9)):
        side = "lower" if math.isclose(f_r, lo, rel_tol=1e-9) else "upper"
        warnings.append(f"the chosen f_r = {f_r:.6g} Hz sits on the {side} bound of the range "
                        f"[{lo:g}, {hi:g}] Hz (f_r_range_hz): the optimum may lie outside it; "
                        "widen the range to see (cglp.csv lists every candidate)")
    if g <= _CGLP_GAMMAS[0] + 1e-9:
        warnings.append(f"the chosen gamma = {g:.4g} sits on the lower bound "
                        f"{_CGLP_GAMMAS[0]:g} of the scan")
    return dataclasses.replace(design(f_r, g, summ, warnings), candidates=tuple(others))


@dataclass(frozen=True)
class CglpCurves:
    """DF of the designed CgLp and its linear base on a grid (Hz)."""

    freq_hz: np.ndarray
    df: np.ndarray
    linear: np.ndarray
    design: CglpDesign


def cglp_curves(design: CglpDesign, points: int = 400) -> CglpCurves:
    f0 = min(design.f_ralpha_hz, design.at_hz or design.f_r_hz) / 30
    f1 = max(design.f_f_hz, design.at_hz or 0) * 3
    freq = np.logspace(math.log10(f0), math.log10(f1), points)
    sys = design.system()
    df = describing_function(sys, TWO_PI * freq).harmonic(1)
    return CglpCurves(freq, df, sys.frequency_response(TWO_PI * freq), design)
