"""A bracketing root finder without ``scipy.optimize`` (issue 23: time to answer).

``import scipy.optimize`` costs about 0.2 s of CPU (it pulls in scipy.sparse, scipy.special and
scipy.fft), as much as a whole ``cloc bode`` of one loop; cloc needs from it only Brent's
bracketing root search (the CgLp corner correction, the crossover and phase-crossing
refinements). :func:`brent_root` is Brent's method (Brent 1973, ch. 4: inverse quadratic
interpolation or a secant step, accepted only while it shrinks the bracket fast enough, else
bisection) in the variant ``scipy.optimize.brentq`` implements: the same steps, the same
tolerance ``(xtol + rtol |x|) / 2`` and the same stopping rule, so it returns the same float
for the same function (``tests/model/test_roots.py`` checks that bit for bit, with the number
of evaluations, on the refinements cloc does and on test functions). That keeps every number
cloc derives from a root (a GSORE's ``gamma``, crossovers, margins) byte-identical to what the
scipy call gave.
"""

from __future__ import annotations

import math
from collections.abc import Callable

#: scipy's smallest relative tolerance for ``brentq`` (4 machine epsilons), its default.
RTOL_MIN = 4 * 2.220446049250313e-16


def _div(p: float, q: float) -> float:
    """``p / q`` in IEEE arithmetic (``inf`` or ``nan`` for ``q == 0``, where Python raises)."""
    if q != 0:
        return p / q
    if p == 0 or math.isnan(p):
        return math.nan
    return math.copysign(math.inf, p) * math.copysign(1.0, q)


def brent_root(f: Callable[[float], float], a: float, b: float, xtol: float = 2e-12,
               rtol: float = RTOL_MIN, maxiter: int = 100) -> float:
    """A root of ``f`` in the bracket ``[a, b]`` (``f(a)`` and ``f(b)`` of opposite signs).

    Parameters
    ----------
    f : callable
        ``f(x) -> float``.
    a, b : float
        The bracket's ends (either order).
    xtol, rtol : float
        The result is within ``xtol + rtol |x|`` of a sign change of ``f`` (``xtol > 0``,
        ``rtol >= RTOL_MIN``).
    maxiter : int
        Most iterations.

    Returns
    -------
    float
        ``scipy.optimize.brentq(f, a, b, xtol=xtol, rtol=rtol, maxiter=maxiter)``'s result.

    Raises
    ------
    ValueError
        When ``f(a)`` and ``f(b)`` have the same sign, or ``f`` returns NaN (scipy's
        messages).
    RuntimeError
        When ``maxiter`` iterations did not converge.
    """
    if not xtol > 0:
        raise ValueError(f"xtol too small ({xtol:g} <= 0)")
    if not rtol >= RTOL_MIN:
        raise ValueError(f"rtol too small ({rtol:g} < {RTOL_MIN:g})")

    def value(x: float) -> float:
        fx = float(f(x))
        if math.isnan(fx):
            raise ValueError(f"The function value at x={x} is NaN; solver cannot continue.")
        return fx

    # x: the latest estimate; x_old, f_old: the one before; c, fc: the end of the bracket
    # opposite x (f changes sign between x and c); step, step_old: the last two steps taken
    x_old, x = float(a), float(b)
    f_old, fx = value(x_old), value(x)
    if f_old == 0:
        return x_old
    if fx == 0:
        return x
    if math.copysign(1.0, f_old) == math.copysign(1.0, fx):
        raise ValueError("f(a) and f(b) must have different signs")
    c = fc = 0.0
    step = step_old = 0.0
    for _ in range(maxiter):
        if f_old != 0 and fx != 0 and math.copysign(1.0, f_old) != math.copysign(1.0, fx):
            c, fc = x_old, f_old  # the sign change is between x and the previous estimate
            step = step_old = x - x_old
        if abs(fc) < abs(fx):  # keep x the end with the smaller |f|
            x_old, x, c = x, c, x
            f_old, fx, fc = fx, fc, fx
        tol = (xtol + rtol * abs(x)) / 2
        half = (c - x) / 2
        if fx == 0 or abs(half) < tol:
            return x
        bisect = True
        if abs(step_old) > tol and abs(fx) < abs(f_old):
            if x_old == c:  # two points: secant
                trial = _div(-fx * (x - x_old), fx - f_old)
            else:  # three points: inverse quadratic interpolation
                slope_old = _div(f_old - fx, x_old - x)
                slope_c = _div(fc - fx, c - x)
                trial = _div(-fx * (fc * slope_c - f_old * slope_old),
                             slope_c * slope_old * (fc - f_old))
            limit = 3 * abs(half) - tol
            if abs(step_old) < limit:
                limit = abs(step_old)
            if 2 * abs(trial) < limit:
                step_old, step = step, trial
                bisect = False
        if bisect:
            step_old = step = half
        x_old, f_old = x, fx
        if abs(step) > tol:
            x += step
        else:
            x += tol if half > 0 else -tol
        fx = value(x)
    raise RuntimeError(f"Failed to converge after {maxiter} iterations, value is {x}.")
