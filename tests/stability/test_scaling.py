"""The coordinates of the sampled certificate (cloc_cli.stability.sampled_loop): the joint
scaling where balancing leaves the reset map badly conditioned (the voice-coil CgLp-PID),
the earlier coordinates everywhere else (the paper loops keep their certificates bit for bit)."""

from __future__ import annotations

import numpy as np

from cloc_cli.io.specs import load_controller, load_experiment
from cloc_cli.stability import sampled as ss

from .. import _voicecoil as vc
from ..conftest import PAPER_SPECS


def _vc_cglp_pid():
    exp = load_experiment(vc.EXPERIMENT)
    ctrl = load_controller(vc.CGLP_PID)
    return ss.sampled_loop(exp.truth, ctrl.compile(ctrl.plant), exp.sample_time,
                           delay=exp.delay, discretisation=exp.discretisation)


def _cond_J(loop, T):
    return float(np.linalg.cond(T @ loop.J @ np.linalg.inv(T)))


def test_joint_scaling_conditions_the_voicecoil_reset_map():
    loop = _vc_cglp_pid()
    old = ss.lyapunov_scaling(loop.Phi, loop.J)
    new = ss.certificate_scaling(loop.Phi, loop.J)
    # measured: 7.3e4 in the balanced Lyapunov coordinates, 16.7 in the joint ones
    assert _cond_J(loop, old) > ss.JOINT_SCALING_COND
    assert _cond_J(loop, new) < 100
    np.testing.assert_array_equal(new, ss.joint_scaling(loop.Phi, loop.J))
    # the joint Stein equation X = I + 0.9 (A' X A + (J A)' X (J A)) / (2 r) holds, so in the
    # new coordinates (X = T' T there: z' z) A'A + (JA)'(JA) < 2 r / 0.9 I, r the spectral
    # radius of (A' (x) A' + (JA)' (x) (JA)') / 2 (similarity-invariant, so computed here)
    z = loop.transformed(new)
    A, JA = z.Phi, z.J @ z.Phi
    r = np.max(np.abs(np.linalg.eigvals(0.5 * (np.kron(A.T, A.T) + np.kron(JA.T, JA.T)))))
    top = np.linalg.eigvalsh(A.T @ A + JA.T @ JA).max()
    assert 0.5 * 2 * r / 0.9 < top < 2 * r / 0.9


def test_paper_loops_keep_their_coordinates():
    for spec in PAPER_SPECS[1:]:
        ctrl = load_controller(spec)
        loop = ss.sampled_loop(ctrl.plant, ctrl.compile(ctrl.plant), 1e-4)
        T = ss.lyapunov_scaling(loop.Phi, loop.J)
        assert _cond_J(loop, T) < ss.JOINT_SCALING_COND
        np.testing.assert_array_equal(ss.certificate_scaling(loop.Phi, loop.J), T)
