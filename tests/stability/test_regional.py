"""Tests of the regional certificate with a command limit (cloc_cli.stability.regional).

Reference loop: the Clegg integrator on ``(s + 1)/(s (s + 0.2))`` at 100 Hz of test_sampled.py
(unstable base linear loop, certified sampled loop with ``gamma = 0.3``), with the command
limited to ``[-1, 1]``.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from cloc_cli.errors import AnalysisError
from cloc_cli.model.plant import plant_from_tf
from cloc_cli.model.system import ResetSystem
from cloc_cli.simulation.discrete import discretise_loop
from cloc_cli.simulation.loop import LoopOptions, StepState, reference_step
from cloc_cli.stability import regional as rg
from cloc_cli.stability import sampled as ss
from cloc_cli.stability import sampled_verdict as sv

from .test_sampled import (
    assert_certified_clegg,
    assert_trajectory_check_rejects_a_smaller_lambda,
)

PLANT = plant_from_tf([1.0, 1.0], [1.0, 0.2, 0.0])
SAMPLE_TIME = 0.01
LIMITS = (-1.0, 1.0)


def clegg(gamma: float) -> ResetSystem:
    return ResetSystem([[0.0]], [1.0], [1.0], 0.0, [gamma], ("clegg",))


@pytest.mark.parametrize("delay,method", [(0, "tustin"), (1, "zoh"), (0.2, "tustin")])
def test_saturated_runs_are_the_simulation_with_its_command_limit(delay, method):
    # the applied command clip(k_u x) enters through b_u exactly as reference_step applies it
    # (plant update and command history), with the limit active on many samples
    dl = discretise_loop(PLANT, clegg(0.3), SAMPLE_TIME, delay, method)
    loop = ss.SampledLoop.from_discrete(dl, method)
    np.testing.assert_allclose(loop.Phi - np.outer(loop.b_u, loop.k_u),
                               _phi_without_command(dl), atol=1e-15)
    rng = np.random.default_rng(3)
    x0 = 5.0 * rng.standard_normal(loop.n)
    n_p, n_c = dl.c_p.size, dl.c_c.size
    state = StepState(x0[:n_p].copy(), x0[n_p:n_p + n_c].copy(),
                      history=[float(x0[-1])] if dl.history else [])
    opts = LoopOptions(saturation=LIMITS, max_error=1e12, max_command=1e15, max_state=1e30)
    K, clipped = 400, 0
    for _ in range(K):
        (_, _, _, u, _, v), _ = reference_step(dl, opts, state, 0.0, 0.0, 0.0, ordered=False)
        clipped += u != v
    x_ref = np.concatenate([state.xp, state.xc] + ([[state.history[-1]]] if dl.history else []))
    runs = ss.simulate_sampled(loop, x0[None, :], K, u_limits=LIMITS)
    assert clipped > 20 and runs.max_clip > 0
    expected = np.log(np.linalg.norm(x_ref) / np.linalg.norm(x0))
    assert runs.log_norm_final[0] == pytest.approx(expected, abs=1e-9)


def _phi_without_command(dl):
    """Phi with the command row removed, from DiscreteLoop.base_linear_matrix with zero gains."""
    zero = dataclasses.replace(dl, c_c=np.zeros_like(dl.c_c), d_c=0.0)
    return zero.base_linear_matrix()


@pytest.fixture(scope="module")
def analysed():
    # the sampled verdict computes and checks the region when the loop carries command limits
    loop = ss.sampled_loop(PLANT, clegg(0.3), SAMPLE_TIME, u_limits=LIMITS)
    return loop, sv.analyse_sampled(loop, seed=0, n_runs=24)


@pytest.fixture(scope="module")
def certified(analysed):
    loop, res = analysed
    cert = res.certificate
    assert cert.certified, cert.note
    zl = loop.transformed(cert.T)
    region = rg.linear_region(zl, cert.P, cert.N, LIMITS, cert.lambda_factor, T=cert.T)
    return cert, zl, region


def test_sampled_verdict_reports_the_verified_region(analysed, certified):
    _, res = analysed
    _, _, region = certified
    assert res.verdict == sv.VERDICT_SAMPLED
    assert res.region.level == region.level and res.region_check.passed
    text = res.describe(timing=False)
    # in the plant's own units (review 2026-12-18: the text said V and um for every plant; this
    # plant is plant_from_tf's default, command in "command", output in m)
    assert "with the command limit +-1 command: every state with V_T <=" in text
    assert f"|e| <= {region.error_extent:.4g} m," in text
    # a stage in nm driven in A (the voice-coil's units): the same region in those units
    vc = dataclasses.replace(res, loop=dataclasses.replace(res.loop, command_unit="A",
                                                           output_unit="nm"))
    text = vc.describe(timing=False)
    assert "with the command limit +-1 A:" in text and "A at the checkpoint" in text
    assert f"|e| <= {region.error_extent / 1e-9:.4g} nm," in text


def test_the_sampled_loop_keeps_its_plants_units():
    plant = plant_from_tf([1.0e9], [1.0, 0.0, 0.0], output_unit="nm", input_unit="A")
    loop = ss.sampled_loop(plant, clegg(0.3), SAMPLE_TIME, u_limits=(-3.0, 3.0))
    moved = loop.transformed(np.diag(np.arange(1.0, loop.n + 1)))
    assert (loop.command_unit, loop.output_unit) == (moved.command_unit, moved.output_unit) \
        == ("A", "nm")
    assert moved.u_limits == (-3.0, 3.0)


def test_clegg_03_is_certified_as_the_unsaturated_loop(analysed):
    # the reference loop with gamma 0.3 (tests/stability/test_sampled.py checks gamma 0): the
    # command limit does not enter the certificate, only the region computed from it
    _, res = analysed
    assert_certified_clegg(res.certificate)
    assert_trajectory_check_rejects_a_smaller_lambda(res.certificate, 0.3)


def test_diverging_loop_gets_no_region():
    loop = ss.sampled_loop(PLANT, clegg(0.6), SAMPLE_TIME, u_limits=LIMITS)
    res = sv.analyse_sampled(loop, seed=0, n_runs=12)
    assert res.verdict == sv.VERDICT_SAMPLED_UNSTABLE
    assert res.region is None and "command limit" not in res.describe()


def test_linear_region_is_verified_and_tight(certified):
    cert, zl, region = certified
    check = rg.verify_region(zl, cert.P, cert.N, region, LIMITS, classes=cert.classes)
    assert check.passed, check
    assert check.clipped == 0.0 and check.level_ratio == pytest.approx(1.0, rel=1e-9)
    # tight: the maximiser of the worst command map on the boundary reaches |u| = u0 exactly
    best = 0.0
    for x in rg.boundary_states(zl, cert.P, cert.N, region.level, 0, 0):
        for _, M in rg.command_maps(zl, cert.N)["T"]:
            best = max(best, abs(zl.k_u @ M @ x))
    assert best <= 1.0 * (1 + 1e-9)
    # the extents are those of the ellipsoid: |e| and |u| at the checkpoint within the limit
    assert 0 < region.command_extent <= 1.0 * (1 + 1e-9)
    assert region.error_extent > 0 and np.all(region.state_extent > 0)


def test_perturbed_region_is_rejected(certified):
    cert, zl, region = certified
    bigger = dataclasses.replace(region, level=region.level * 1.05)
    check = rg.verify_region(zl, cert.P, cert.N, bigger, LIMITS, classes=cert.classes)
    assert not check.passed
    assert check.level_ratio == pytest.approx(1.05, rel=1e-9)
    # a faster decrease than the certificate's is refused by the trajectories
    fast = dataclasses.replace(region, lambda_factor=0.5)
    assert not rg.verify_region(zl, cert.P, cert.N, fast, LIMITS, classes=cert.classes).passed


def test_region_scales_with_the_square_of_the_limit(certified):
    cert, zl, region = certified
    wide = rg.linear_region(zl, cert.P, cert.N, (-2.0, 3.0), cert.lambda_factor)
    assert wide.level == pytest.approx(4.0 * region.level, rel=1e-12)
    assert wide.u_limit == 2.0
    with pytest.raises(AnalysisError, match="lo < 0 < hi"):
        rg.linear_region(zl, cert.P, cert.N, (0.5, 1.0), cert.lambda_factor)


def test_states_far_outside_the_region_saturate(certified):
    # the region is not vacuous: 30 times its boundary the limit acts on every run
    cert, zl, region = certified
    x0 = 30.0 * rg.boundary_states(zl, cert.P, cert.N, region.level, 8, 1)
    runs = ss.simulate_sampled(zl, x0, 2000, u_limits=LIMITS)
    assert runs.max_clip > 1.0


def test_linear_region_is_not_needlessly_small(certified):
    # the lower bound of "tight": a level 1e-6 larger is rejected by the independent check, and
    # an optimiser (SLSQP, not the closed form of the level) finds a state with V = 1.001 c from
    # which the worst command map, rebuilt here from its label with matrix powers, exceeds the
    # limit: the region cannot be scaled up by 1.001 under its own sector condition
    import scipy.optimize

    cert, zl, region = certified
    grown = dataclasses.replace(region, level=region.level * (1 + 1e-6))
    check = rg.verify_region(zl, cert.P, cert.N, grown, LIMITS, classes=cert.classes,
                             n_random=0)
    assert not check.passed and check.level_ratio > 1 + rg.LEVEL_TOL
    label, kind = region.worst[:-len(" (V_R)")], region.worst[-2:-1]
    mp = np.linalg.matrix_power
    if label.startswith("R: Phi^"):
        M = mp(zl.Phi, int(label[len("R: Phi^"):].split()[0])) @ zl.J @ zl.Phi
    elif label.startswith("T: Phi^"):
        M = mp(zl.Phi, int(label[len("T: Phi^"):]))
    else:
        M = {"R: I": np.eye(zl.n), "T: J": zl.J}[label]
    g = zl.k_u @ M
    P = (cert.P[kind] + cert.P[kind].T) / 2
    level = 1.001 * region.level
    x_start = np.linalg.solve(P, g)
    x_start *= 0.5 * np.sqrt(level / (x_start @ P @ x_start))
    opt = scipy.optimize.minimize(lambda x: -g @ x, x_start, method="SLSQP",
                                  constraints=[{"type": "ineq",
                                                "fun": lambda x: level - x @ P @ x}],
                                  options={"ftol": 1e-14, "maxiter": 500})
    assert opt.x @ P @ opt.x <= level * (1 + 1e-9)
    assert -opt.fun > region.u_limit * (1 + 4e-4)      # sqrt(1.001) = 1 + 5.0e-4
