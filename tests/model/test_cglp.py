"""The CgLp corner correction without scipy.optimize (issue 23): the stored minimiser of the
GSORE's ``M(gamma)`` is scipy's, and ``gamma_from_corner`` is what the scipy searches gave."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
import scipy.optimize

from cloc_cli.model import cglp

ROOT = Path(__file__).resolve().parents[2]


def test_stored_argmin_is_scipys_minimize_scalar():
    """The bracket end is the float scipy's bounded minimisation returns (bit for bit): a
    change of the DF numerics that moves it fails here, and the constant is then recomputed."""
    x = scipy.optimize.minimize_scalar(lambda g: cglp.hf_gain_ratio(g, 2), bounds=(0.0, 0.999),
                                       method="bounded").x
    assert float(x) == cglp.GSORE_M_ARGMIN


@pytest.mark.parametrize("f_r,f_ralpha", [(78.9, 68.6138), (150.0, 50.0), (100.0, 99.9),
                                          (10.0, 1.2)])
def test_gsore_gamma_is_the_scipy_searchs(f_r, f_ralpha):
    """The inversion the code did before (minimize_scalar for the bracket end, then brentq)
    gives the same float."""
    target = (f_r / f_ralpha) ** 2
    hi = float(scipy.optimize.minimize_scalar(lambda g: cglp.hf_gain_ratio(g, 2),
                                              bounds=(0.0, 0.999), method="bounded").x)
    old = float(scipy.optimize.brentq(lambda g: cglp.hf_gain_ratio(g, 2) - target, -0.99, hi,
                                      xtol=1e-13))
    assert cglp.gamma_from_corner(f_r, f_ralpha, 2) == old


def test_a_gsore_bode_does_not_import_scipy_optimize():
    """The CgLp-PI (GSORE) loop's bode result (gamma from its corners, crossover and margins
    refined) without ``scipy.optimize`` in the process (it costs about 0.2 s of CPU to
    import): fails on the code that imported it for brentq/minimize_scalar."""
    code = ("import sys\n"
            "from cloc_cli.api.bode import bode\n"
            "r = bode(['configs/controllers/cglp_pi.yaml'], plant='configs/plant/spyder.yaml')\n"
            "assert r.data[0].summary.gain_margin_db is not None\n"
            "bad = sorted(m for m in sys.modules if m.startswith('scipy.optimize'))\n"
            "assert not bad, bad\n")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
