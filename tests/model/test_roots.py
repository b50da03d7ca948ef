"""``cloc_cli.model.roots.brent_root`` is ``scipy.optimize.brentq`` to the bit (issue 23: the
numbers derived from a root stay byte-identical without importing scipy.optimize)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.optimize

from cloc_cli.model.roots import RTOL_MIN, brent_root

from ..conftest import CONFIGS

FUNCTIONS = {
    "cubic": lambda x: x**3 - 2 * x - 5,
    "sin": math.sin,
    "exp": lambda x: math.exp(x) - 3,
    "flat fifth power": lambda x: (x - 0.3) ** 5,
    "steep atan": lambda x: math.atan(50 * (x - 0.1)),
    "x - cos x": lambda x: x - math.cos(x),
    "tiny values": lambda x: math.tanh(x - 1e-3) * 1e-300,
    "step": lambda x: 1.0 if x > 0.2 else -1.0,
    "huge values": lambda x: 1e300 * (x - 0.1) ** 3,
    "subnormal step": lambda x: math.copysign(1e-320, x - 0.15),
}


def _counted(f):
    calls = []

    def g(x):
        calls.append(x)
        return f(x)

    return g, calls


def _outcome(solver, f, a, b, **kw):
    g, calls = _counted(f)
    try:
        return solver(g, a, b, **kw), calls
    except (ValueError, RuntimeError) as err:
        return type(err).__name__, calls


@pytest.mark.parametrize("name", sorted(FUNCTIONS))
def test_same_float_and_same_evaluations_as_scipy(name):
    """Random brackets and tolerances: the same result and the same points evaluated, in
    order (so the same steps), as scipy's brentq; sign errors and non-convergence alike."""
    f = FUNCTIONS[name]
    rng = np.random.default_rng(sum(map(ord, name)))
    for _ in range(200):
        a, b = rng.uniform(-3, 0.05), rng.uniform(0.25, 4)
        if rng.random() < 0.5:
            a, b = b, a
        kw = dict(xtol=10 ** rng.uniform(-15, -2), rtol=max(10 ** rng.uniform(-15.9, -3),
                                                            RTOL_MIN),
                  maxiter=int(rng.integers(3, 100)))
        ours = _outcome(brent_root, f, a, b, **kw)
        theirs = _outcome(scipy.optimize.brentq, f, a, b, **kw)
        assert ours == theirs, (a, b, kw)


@pytest.mark.parametrize("fa,fb", [(0.0, 1.0), (1.0, 0.0), (0.0, 0.0), (-0.0, -1.0),
                                   (1e-200, 1e-200), (math.inf, -1.0), (2.0, 3.0)])
def test_edge_values_as_scipy(fa, fb):
    f = lambda x: fa if x < 0.5 else fb  # noqa: E731
    assert _outcome(brent_root, f, 0.0, 1.0) == _outcome(scipy.optimize.brentq, f, 0.0, 1.0)


def test_nan_and_bad_tolerances_refused():
    with pytest.raises(ValueError, match="NaN"):
        brent_root(lambda x: math.nan if x > 0.5 else -1.0, 0.0, 1.0)
    with pytest.raises(ValueError, match="xtol"):
        brent_root(math.sin, -1, 1, xtol=0.0)
    with pytest.raises(ValueError, match="rtol"):
        brent_root(math.sin, -1, 1, rtol=1e-17)


def test_the_loop_refinements_are_scipys():
    """The crossover and phase-crossing refinements of the five paper loops (the functions
    cloc_cli.analysis.loop refines) give scipy's brentq's floats."""
    from cloc_cli.analysis import loop
    from cloc_cli.io.specs import load_controller, load_plant

    plant = load_plant(CONFIGS / "plant" / "spyder.yaml")
    seen = []
    real = loop._refine_root

    def spy(fun, lo, hi):
        ours = real(fun, lo, hi)
        try:
            theirs = float(np.exp(scipy.optimize.brentq(lambda u: fun(np.exp(u)), np.log(lo),
                                                        np.log(hi), xtol=1e-13, rtol=1e-13)))
        except ValueError:
            theirs = "ValueError"
        seen.append((ours, theirs))
        return ours

    loop._refine_root = spy
    try:
        for name in ("cglp_pi", "cloc_pi_2"):
            c = load_controller(CONFIGS / "controllers" / f"{name}.yaml")
            kp = c.kp_choice(plant, c.shape(), None).value
            loop.loop_summary(name, c.shape().scaled(kp), plant, kp)
    finally:
        loop._refine_root = real
    assert len(seen) >= 4
    assert all(o == t for o, t in seen), seen
