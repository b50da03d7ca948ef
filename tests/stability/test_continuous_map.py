"""The reset-map certificate of the continuous-time loop (cloc_cli.stability.continuous_map).

Reference loop (issue #15): Clegg integrator on ``P(s) = (s + 1)/(s (s + 0.2))``, base linear
loop unstable (eigenvalues ``0.262 +- 1.145j``, ``-0.725``).
"""

from __future__ import annotations

import numpy as np
import pytest

from cloc_cli.io.specs import load_controller
from cloc_cli.model.closedloop import close_loop
from cloc_cli.model.plant import plant_from_tf
from cloc_cli.model.system import ResetSystem
from cloc_cli.stability import continuous_map as cm
from cloc_cli.stability.evidence import simulate_evidence

from ..conftest import PAPER_SPECS

PLANT = plant_from_tf([1.0, 1.0], [1.0, 0.2, 0.0])


def _loop(gamma):
    return close_loop(PLANT, ResetSystem([[0.0]], [1.0], [1.0], 0.0, [gamma], ("clegg",)))


@pytest.fixture(scope="module")
def full_reset():
    cl = _loop(0.0)
    ev = simulate_evidence(cl, 8, 8, seed=0, horizon=60.0)
    assert not cl.base_linear_stable and ev.all_decay
    return cl, ev, cm.continuous_certificate(cl, ev.reset_interval_range[1], seed=0)


def test_clegg_on_unstable_base_loop_is_certified(full_reset):
    cl, ev, cert = full_reset
    assert cert.attempted and cert.certified, cert.note
    assert cert.margin >= cm.VERIFY_MARGIN and 0 < cert.lambda_factor < 1
    assert cert.trajectory_max_ratio <= cert.lambda_factor * (1 + 1e-9)
    assert cert.delta <= cm.DELTA_TARGET * 1.0001
    # V shrinks by lambda per checkpoint and checkpoints are at most tau_max apart: the
    # certified decay rate of ||x|| is a lower bound of the simulated one
    assert ev.worst_decay_rate >= -np.log(cert.lambda_factor) / (2 * cert.tau_max)


def test_verification_rejects_perturbed_certificate(full_reset):
    cl, ev, cert = full_reset
    T = cm._scaling(cl.A)
    Ti = np.linalg.inv(T)
    A, J, c = T @ cl.A @ Ti, T @ np.diag(cl.a_r) @ Ti, cl.C_e @ Ti
    cells = cm._cells(A, J, c, cert.tau_max, cert.n_cells, {})
    # the certificate's own forms and multipliers (before, the LMI was solved a second time):
    # re-verified they give the certificate's margin exactly
    sol = cert
    assert cm.verify_continuous(A, J, c, cert.tau_max, cert.n_cells, cells, sol.P,
                                sol.U)[0] == cert.margin
    # no multipliers: the sign and crossing conditions are what makes V shrink
    bare = [None if u is None else ((None if u[0] is None else 0 * u[0], 0 * u[1])
                                    if isinstance(u, tuple) else 0 * u) for u in sol.U]
    assert cm.verify_continuous(A, J, c, cert.tau_max, cert.n_cells, cells, sol.P,
                                bare)[0] < cm.VERIFY_MARGIN
    # P_R bent along its weakest direction
    bent = {k: v.copy() for k, v in sol.P.items()}
    w, V = np.linalg.eigh(bent["R"])
    bent["R"] = bent["R"] - 0.9 * w[0] * np.outer(V[:, 0], V[:, 0]) + \
        0.5 * w[-1] * np.outer(V[:, 0], V[:, 0])
    assert cm.verify_continuous(A, J, c, cert.tau_max, cert.n_cells, cells, bent,
                                sol.U)[0] < cm.VERIFY_MARGIN


def test_diverging_loop_is_not_certified():
    cl = _loop(0.6)
    ev = simulate_evidence(cl, 4, 4, seed=0, horizon=60.0)
    assert ev.any_diverge
    cert = cm.continuous_certificate(cl, ev.reset_interval_range[1], seed=0)
    assert cert.attempted and not cert.certified


def test_fast_loop_is_not_attempted():
    # the paper's CgLp-PID: ||A|| tau_max needs far more cells than the limit; said, not tried
    ctrl = load_controller(PAPER_SPECS[1])
    cl = close_loop(ctrl.plant, ctrl.compile(ctrl.plant))
    cert = cm.continuous_certificate(cl, 7.5e-3)
    assert not cert.attempted and not cert.certified
    assert cert.n_cells > cm.MAX_CELLS and "cells" in cert.describe()
