"""CgLp corner correction: the relation between ``gamma`` and ``w_r / w_ralpha``.

A generalised reset lag keeps the high-frequency slope of its linear base but its DF gain there is
larger by a factor ``M(gamma)``; the CgLp's lead ``L(s)`` at ``w_r`` cancels the lag's gain above
the corner only if ``(w_r / w_ralpha)^order = M(gamma)`` (REFERENCE.md, "Decisions").

* GFORE (order 1): closed form ``M = sqrt(1 + theta^2)``,
  ``theta = 4 (1 - gamma) / (pi (1 + gamma))``
  (DF of ``1/s`` with reset ``gamma``: ``(1 + j theta) / (j w)``).
* GSORE (order 2): ``M(gamma) = |DF of 1/s^2 with A_R = gamma I| * w^2``, which is independent of
  ``w`` (the double integrator is scale invariant) and of the damping (the high-frequency limit of a
  SORE is the double integrator). Evaluated with the same DF formulas as everything else and
  inverted by bracketing root search (:func:`cloc_cli.model.roots.brent_root`). ``M`` falls
  from +inf at ``gamma -> -1`` to a minimum below 1 (about 0.80 near ``gamma = 0.3``) and
  returns to 1 at ``gamma = 1``, so for ``w_r > w_ralpha`` (``M > 1``) the root is unique and
  lies on the falling branch.

The GSORE inversion costs a root search of DF evaluations; both pure functions are cached, since
every compile of a CgLp block asks again.
"""

from __future__ import annotations

import functools

import numpy as np

from ..errors import SpecError
from .roots import brent_root
from .system import ResetSystem

#: Where the GSORE's ``M(gamma)`` is least on ``(0, 0.999)`` (about 0.804 there): the upper end
#: of the inversion's bracket. ``M`` does not depend on the corner, so this is one number:
#: ``scipy.optimize.minimize_scalar(lambda g: hf_gain_ratio(g, 2), bounds=(0.0, 0.999),
#: method="bounded").x`` (xatol 1e-5), which ``tests/model/test_cglp.py`` recomputes and
#: compares bit for bit (the bracket's end decides the root search's steps, so a different
#: float would move ``gamma`` within the search's tolerance); stored instead of searched so
#: that no run imports ``scipy.optimize`` (issue 23).
GSORE_M_ARGMIN = 0.29424188623043684


@functools.lru_cache(maxsize=1024)
def _hf_df(gamma, order: int) -> complex:
    """DF at ``w = 1`` of the high-frequency limit of the reset lag: ``1/s`` (order 1) or
    ``1/s^2`` (order 2) with every state reset by ``gamma`` (scale invariant, so ``w`` is
    immaterial)."""
    from .df import describing_function

    gamma = float(gamma)
    if not -1 < gamma <= 1:
        raise SpecError(f"expected gamma in (-1, 1]; found {gamma}")
    if order == 1:
        element = ResetSystem([[0.0]], [1.0], [1.0], 0.0, [gamma])
    elif order == 2:
        element = ResetSystem([[0.0, 0.0], [1.0, 0.0]], [1.0, 0.0], [0.0, 1.0], 0.0,
                              [gamma, gamma])
    else:
        raise SpecError(f"expected order 1 (FORE) or 2 (SORE); found {order}")
    return complex(describing_function(element, [1.0]).values[0, 0])


def hf_gain_ratio(gamma, order: int) -> float:
    """High-frequency DF gain of the reset lag over its linear base, ``M(gamma)``; GFORE by the
    closed form ``sqrt(1 + theta^2)``."""
    if order == 1 and -1 < float(gamma) <= 1:
        theta = 4 * (1 - gamma) / (np.pi * (1 + gamma))
        return float(np.hypot(1.0, theta))
    return float(abs(_hf_df(gamma, order)))


def hf_phase_lead_deg(gamma, order: int) -> float:
    """High-frequency DF phase lead of the reset lag over its linear base (deg)."""
    lead = np.degrees(np.angle(_hf_df(gamma, order))) + 90.0 * order
    return float(np.mod(lead + 180.0, 360.0) - 180.0)


@functools.lru_cache(maxsize=256)
def gamma_from_corner(omega_r: float, omega_ralpha: float, order: int) -> float:
    """``gamma`` for which ``(w_r / w_ralpha)^order = M(gamma)``.

    GFORE closed form: ``theta = sqrt((w_r/w_ralpha)^2 - 1)``,
    ``gamma = (4 - pi theta) / (4 + pi theta)``.
    """
    ratio = omega_r / omega_ralpha
    if not ratio >= 1:
        raise SpecError(f"expected w_r >= w_ralpha (the reset corner shifts upward); found "
                        f"w_r / w_ralpha = {ratio:.6g}")
    if order == 1:
        theta = np.sqrt(ratio**2 - 1)
        return float((4 - np.pi * theta) / (4 + np.pi * theta))
    target = ratio**order
    lo = -0.99
    f_lo = hf_gain_ratio(lo, order) - target
    if f_lo < 0:
        raise SpecError(f"w_r / w_ralpha = {ratio:.6g} needs gamma <= -1 (out of range)")
    if target == 1:
        return 1.0
    # bracket on the falling branch: M(hi) < 1 <= target, hi the minimiser of M
    return float(brent_root(lambda g: hf_gain_ratio(g, order) - target, lo, GSORE_M_ARGMIN,
                            xtol=1e-13))


def omega_ralpha_from_gamma(omega_r: float, gamma: float, order: int) -> float:
    """Reset-lag corner ``w_ralpha = w_r / M(gamma)^(1/order)``."""
    return float(omega_r / hf_gain_ratio(gamma, order) ** (1.0 / order))
