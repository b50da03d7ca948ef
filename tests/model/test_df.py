"""DF/HOSIDF against analytic values, exact time-domain simulation and python-control."""

from __future__ import annotations

import control
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cloc_cli.analysis.periodic import simulated_harmonics
from cloc_cli.io.specs import load_controller
from cloc_cli.model import _df_plan as df
from cloc_cli.model.blocks import GFORE, GSORE, CgLp
from cloc_cli.model.df import describing_function, periodic_validity
from cloc_cli.model.system import ResetSystem, series

from ..conftest import CONFIGS
from ._df_loop import describing_function_loop

HARMONICS = np.arange(1, 12)
CLEGG = ResetSystem([[0.0]], [1.0], [1.0], 0.0, [0.0])
# the raw element, with a feed-through added to exercise D != 0
CASCADE3_D = ResetSystem([[-103.67, 0, 0], [481.29, -481.29, 0], [0, 2233.7, -2233.7]],
                         [103.67, 0, 0], [0, 0, 1], 0.3, [0.21, -0.22, 0.1])


def test_clegg_anchor_values():
    # REFERENCE.md / Guo 2009: G_1 = (4/pi - j)/w, |G_1| w = 1.61899, phase -38.146 deg;
    # G_n = 4/(n pi w) at phase 0 for odd n >= 3; 0 for even n.
    omega = np.array([0.5, 3.0, 1234.5])
    r = describing_function(CLEGG, omega, HARMONICS)
    g1 = r.harmonic(1)
    np.testing.assert_allclose(g1 * omega, 4 / np.pi - 1j, rtol=1e-12)
    np.testing.assert_allclose(np.abs(g1) * omega, 1.61899, rtol=1e-5)
    np.testing.assert_allclose(np.degrees(np.angle(g1)), -38.146, atol=1e-3)
    for n in HARMONICS[1:]:
        expected = 4 / (n * np.pi * omega) if n % 2 else 0.0
        np.testing.assert_allclose(r.harmonic(n), expected, rtol=1e-12, atol=1e-15)


ELEMENTS = {
    "clegg": (CLEGG, 10.0),
    "gfore_gamma0.3": (GFORE(type="gfore", f_ralpha_hz=20.0, gamma=0.3).compile(), 2 * np.pi * 35),
    # critically damped SORE: defective A (repeated pole) exercises the expm fallback
    "gsore_gamma-0.2": (GSORE(type="gsore", f_ralpha_hz=50.0, gamma=-0.2).compile(),
                        2 * np.pi * 80),
    "cascade3_partial_D": (CASCADE3_D, 2 * np.pi * 150),
    "cglp_sore_chain": (CgLp(type="cglp", order=2, f_r_hz=78.9, f_ralpha_hz=68.6138,
                             f_f_hz=1500.0).compile(), 2 * np.pi * 150),
}


@pytest.mark.parametrize("name", list(ELEMENTS))
def test_df_hosidf_equal_fourier_coefficients_of_exact_simulation(name):
    """Harmonics 1..11 from the formulas equal the Fourier coefficients of the exact periodic
    response (matrix exponentials between crossings, exact Fourier integrals). Both paths are
    exact; 1e-9 relative to |G_1| allows for the rounding of expm and the convergence tolerance."""
    system, omega = ELEMENTS[name]
    formula = describing_function(system, [omega], HARMONICS).values[0]
    simulated = simulated_harmonics(system, omega, HARMONICS)
    scale = abs(formula[0])
    np.testing.assert_allclose(formula, simulated, rtol=0, atol=1e-9 * scale)
    assert abs(formula[2]) > 1e-3 * scale  # a real third harmonic: the test can fail


def test_full_controller_with_integrator_matches_simulation():
    """CLOC-PI 1 as one compiled reset system (PI integrator after the reset filter)."""
    system = load_controller(CONFIGS / "controllers" / "cloc_pi_1.yaml").compile()
    omega = 2 * np.pi * 60.0
    formula = describing_function(system, [omega], (1, 3, 5)).values[0]
    simulated = simulated_harmonics(system, omega, (1, 3, 5))
    np.testing.assert_allclose(formula, simulated, rtol=0, atol=1e-9 * abs(formula[0]))


@pytest.mark.parametrize("spec", ["cglp_pid", "cglp_pi", "cloc_pi_1", "cloc_pi_2"])
def test_reduced_full_and_loop_paths_agree(spec):
    system = load_controller(CONFIGS / "controllers" / f"{spec}.yaml").compile()
    omega = 2 * np.pi * np.logspace(0, 4, 37)
    reduced = describing_function(system, omega, HARMONICS).values
    full = describing_function(system, omega, HARMONICS, method="full").values
    loop = describing_function_loop(system, omega, HARMONICS)
    scale = np.abs(loop[:, :1])
    assert np.max(np.abs(reduced - loop) / scale) < 1e-9
    assert np.max(np.abs(full - loop) / scale) < 1e-9


def test_linear_system_gives_python_control_frf_and_no_harmonics():
    """A_R = I: the full formula path reduces to C (jwI - A)^-1 B + D; harmonics vanish."""
    linear = CASCADE3_D.with_a_r([1.0, 1.0, 1.0])
    omega = 2 * np.pi * np.logspace(0, 4, 50)
    frf = control.frequency_response(linear.base_linear(), omega)
    expected = np.asarray(frf.complex).reshape(-1)
    for method in ("full", "reduced"):
        r = describing_function(linear, omega, HARMONICS, method=method)
        np.testing.assert_allclose(r.harmonic(1), expected, rtol=1e-9)
        assert np.max(np.abs(r.values[:, 1:])) < 1e-12 * np.max(np.abs(expected))


def test_phase_lead_of_generalised_reset_matches_closed_form():
    # REFERENCE.md: asymptotic lead atan(4 (1 - gamma) / (pi (1 + gamma))); 51.85 deg at gamma 0
    for gamma in (-0.5, 0.0, 0.4, 0.9):
        sys = ResetSystem([[-1.0]], [1.0], [1.0], 0.0, [gamma])
        g = describing_function(sys, [1e5]).harmonic(1)[0]
        lead = np.degrees(np.angle(g)) + 90.0
        expected = np.degrees(np.arctan(4 * (1 - gamma) / (np.pi * (1 + gamma))))
        assert lead == pytest.approx(expected, abs=0.01)


def test_invalid_frequencies_are_flagged_not_silent():
    """An unstable reset-relevant mode that reset cannot tame: rho(A_R e^{pi A/w}) > 1."""
    unstable = ResetSystem([[50.0]], [1.0], [1.0], 0.0, [0.9])
    omega = np.array([1.0, 1e4])
    r = describing_function(unstable, omega)
    assert not r.valid[0] and np.isnan(r.values[0, 0])
    assert r.valid[1] and np.isfinite(r.values[1, 0])
    valid, rho = periodic_validity(unstable, omega)
    np.testing.assert_array_equal(valid, r.valid)
    assert rho[0] > 1 > rho[1]


def test_series_reset_first_equals_df_times_linear_frf():
    """Controller DF = DF(reset part) x FRF(linear part) when the reset element comes first."""
    reset = GFORE(type="gfore", f_ralpha_hz=30.0, gamma=0.2).compile()
    lin = ResetSystem([[-2000.0]], [2000.0], [1.0 - 2000 / 500.0], 2000 / 500.0, [1.0])
    omega = 2 * np.pi * np.logspace(0, 3, 20)
    whole = describing_function(series(reset, lin), omega, (1, 3, 5))
    parts = describing_function(reset, omega, (1, 3, 5))
    frf = lin.frequency_response(np.multiply.outer(omega, (1, 3, 5)))
    np.testing.assert_allclose(whole.values, parts.values * frf, rtol=1e-10)


@settings(max_examples=40, deadline=None)
@given(
    poles=st.lists(st.floats(0.5, 500.0), min_size=1, max_size=3),
    gammas=st.lists(st.floats(-0.9, 1.0), min_size=3, max_size=3),
    feed=st.floats(-1.0, 1.0),
    w=st.floats(0.3, 3000.0),
)
def test_vectorised_equals_per_frequency_reference(poles, gammas, feed, w):
    """Property: the vectorised reduced path equals the textbook per-frequency loop on random
    stable lag chains with random partial reset. Always a valid DF point: the chain is lower
    triangular, so rho(A_R e^{pi A/w}) = max |gamma_i| e^{-pi p_i/w} <= e^{-pi 0.5/3000} < 1."""
    chain = [ResetSystem([[-p]], [p], [1.0], 0.0, [g])
             for p, g in zip(poles, gammas, strict=False)]
    system = series(*chain)
    system = ResetSystem(system.A, system.B, system.C, feed, system.a_r)
    fast = describing_function(system, [w], (1, 3, 5))
    ref = describing_function_loop(system, [w], (1, 3, 5))[0]
    assert fast.valid[0]
    np.testing.assert_allclose(fast.values[0], ref, rtol=0, atol=1e-9 * max(abs(ref[0]), 1e-12))


@pytest.mark.parametrize("spec", ["pid", "cglp_pid", "cglp_pi", "cloc_pi_1", "cloc_pi_2"])
def test_numba_kernel_equals_the_numpy_path(spec):
    """Issue 23 item 4: the DF kernel (:mod:`cloc_cli.model._df_kernel`) against the plain numpy
    path, on the paper loops and the voice-coil CLOC-PI, both methods, including frequencies
    where the DF fails (values NaN there on both)."""
    from .. import _voicecoil as vc

    omega = 2 * np.pi * np.logspace(-2, 4.5, 700)
    harmonics = (1, 2, 3, 5, 11)
    for system in (load_controller(CONFIGS / "controllers" / f"{spec}.yaml").compile(),
                   load_controller(vc.CLOC_PI).compile()):
        for method in ("reduced", "full"):
            ref = describing_function(system, omega, harmonics, method, engine="numpy")
            fast = describing_function(system, omega, harmonics, method, engine="numba")
            assert np.array_equal(ref.valid, fast.valid)
            ok = ref.valid
            scale = np.abs(ref.values[ok, :1])
            assert np.max(np.abs(fast.values[ok] - ref.values[ok]) / scale) < 1e-9
            assert np.all(np.isnan(fast.values[~ok]))
            assert np.all(fast.values[ok][:, 1] == 0)  # even harmonic exactly zero


def test_auto_engine_takes_the_kernel_for_large_batches(monkeypatch):
    import cloc_cli.model._df_kernel as kernel

    system = load_controller(CONFIGS / "controllers" / "cloc_pi_1.yaml").compile()
    calls = []
    real = kernel.harmonic_values
    monkeypatch.setattr(kernel, "harmonic_values", lambda *a: calls.append(1) or real(*a))
    describing_function(system, 2 * np.pi * np.logspace(0, 4, 100), (1, 3))
    assert not calls
    describing_function(system, 2 * np.pi * np.logspace(0, 4, 10_000), (1, 3))
    assert calls


# -- issue 23: the per-system plan and the search path ------------------------------------------

def test_plan_cache_gives_each_system_its_own_values():
    """Systems created and dropped in turn (ids are reused) get their own cached plan: the
    values equal those of a fresh copy of the same matrices, to the bit."""
    rng = np.random.default_rng(7)
    omega = np.array([3.0, 40.0, 900.0])
    for _ in range(30):
        n = int(rng.integers(1, 4))
        A = -np.diag(rng.uniform(1, 50, n)) + np.tril(rng.normal(size=(n, n)), -1)
        args = (A, rng.normal(size=n), rng.normal(size=n), float(rng.normal()),
                rng.uniform(-0.5, 0.9, n))
        first = describing_function(ResetSystem(*args), omega, (1, 3)).values
        again = describing_function(ResetSystem(*args), omega, (1, 3)).values
        np.testing.assert_array_equal(first, again)
        # against a computation without any cached plan (review finding: the two calls above
        # share one cache key, so a stale entry passed them alike)
        with df._PLANS_LOCK:
            saved = dict(df._PLANS)
            df._PLANS.clear()
        try:
            fresh = describing_function(ResetSystem(*args), omega, (1, 3)).values
        finally:
            with df._PLANS_LOCK:
                df._PLANS.update(saved)
        np.testing.assert_array_equal(first, fresh)


def test_expm_taylor_matches_scipy_on_defective_blocks():
    """The search path's batched exponentials (scaled Taylor series; the 2x2 closed form)
    against scipy's expm:
    the GSORE of the paper's CgLp-PI (a double pole) on the loop summary's grid, critically
    damped SOREs and cascades of three equal lags from 1 Hz to 20 kHz, to 1e-12 of
    ``max(1, ||expm||_1)`` (the DF uses ``E`` in ``I + E`` and ``I + A_R E``: where ``E``
    underflows towards 0 its own relative error, which repeated squaring raises to ~1e-10
    near e^-600, does not reach a value)."""
    import scipy.linalg

    from cloc_cli.analysis.loop import summary_grid
    from cloc_cli.model.df import _expm_2x2, _expm_taylor, _plan

    system = load_controller(CONFIGS / "controllers" / "cglp_pi.yaml").compile()
    plan = _plan(system, "reduced")
    assert plan.eig is None  # defective: the case the search path exists for
    mats = [plan.A11]
    for w in np.geomspace(2 * np.pi, 2 * np.pi * 2e4, 9):  # SOREs and cascades of equal lags
        mats.append(np.array([[0.0, w], [-w, -2 * w]]))  # critically damped, as compiled
        mats.append(np.array([[-w, 0, 0], [w, -w, 0], [0, w, -w]]))
    tol = [1e-12] * len(mats)
    for w in (2 * np.pi * 50, 2 * np.pi * 2e3):  # nearly equal poles (distinct, close)
        mats.append(np.array([[0.0, w], [-w * (1 + 1e-9), -2 * w]]))
        # scipy's own error here is ~3e-10 in the (2, 1) entry (against the exact
        # c e^b expm1(a - b) / (a - b) of a triangular 2x2): the agreement is judged at 1e-9
        mats.append(np.array([[-w, 0.0], [w, -w * (1 + 1e-7)]]))
        tol += [1e-12, 1e-9]
    tau = np.pi / summary_grid()[::7]
    for A, rtol in zip(mats, tol, strict=True):
        ref = scipy.linalg.expm(tau.reshape(-1, 1, 1) * A)
        scale = np.maximum(np.abs(ref).sum(axis=1).max(axis=1), 1.0)
        for fun in (_expm_taylor, _expm_2x2) if A.shape[0] == 2 else (_expm_taylor,):
            err = np.abs(fun(A, tau) - ref).sum(axis=1).max(axis=1)
            assert np.all(err <= rtol * scale), (fun.__name__, float(np.max(err / scale)))


def test_search_path_only_differs_for_defective_blocks():
    """``search=True`` gives the exact values to the bit for a diagonalisable reset block and
    values within 1e-12 relative for the defective GSORE."""
    from cloc_cli.analysis.loop import summary_grid
    from cloc_cli.model.df import search_path_differs

    omega = summary_grid()
    for name, defective in (("cloc_pi_2", False), ("cglp_pid", False), ("cglp_pi", True)):
        system = load_controller(CONFIGS / "controllers" / f"{name}.yaml").compile()
        assert search_path_differs(system) is defective
        exact = describing_function(system, omega).values
        fast = describing_function(system, omega, search=True).values
        if defective:
            np.testing.assert_allclose(fast, exact, rtol=1e-12, atol=0)
        else:
            np.testing.assert_array_equal(fast, exact)


def test_exact_of_a_search_response_is_the_exact_path_with_its_method_and_products():
    """Review finding (2026-12-18): ``open_loop(..., search=True)`` lost the ``search`` flag
    (its ``exact()`` returned the search values) and ``exact()`` forgot ``method``. Equalities
    to the bit: the exact path is what ``exact()`` recomputes."""
    from cloc_cli.analysis.loop import open_loop
    from cloc_cli.io.specs import load_plant

    system = load_controller(CONFIGS / "controllers" / "cglp_pi.yaml").compile()
    plant = load_plant(CONFIGS / "plant" / "spyder.yaml")
    omega = 2 * np.pi * np.logspace(0, 4, 200)
    for method in ("reduced", "full"):
        fast = describing_function(system, omega, (1, 3), method=method, search=True)
        assert fast.search
        np.testing.assert_array_equal(
            fast.exact().values, describing_function(system, omega, (1, 3), method=method).values)
    fast = open_loop(system, plant, omega, (1, 3), search=True)
    assert fast.search and not np.array_equal(fast.values, open_loop(system, plant, omega,
                                                                     (1, 3)).values)
    np.testing.assert_array_equal(fast.exact().values,
                                  open_loop(system, plant, omega, (1, 3)).values)
    scaled = fast.scaled(1e-6, "V/um")
    assert scaled.search
    np.testing.assert_array_equal(scaled.exact().values,
                                  open_loop(system, plant, omega, (1, 3)).values * 1e-6)


def test_search_path_stays_close_where_the_exponential_is_near_identity(tmp_path):
    """Review finding (2026-12-18): a 20 kHz critically damped lowpass with a GSORE (a
    defective 4-state reset-relevant block) gave search values 2e-6 (100 MHz) to 3e-5 (1 GHz)
    relative from the exact ones, where ``expm(pi A / w)`` is near I and the DF's cancellations
    magnify the batched forms' last bits; with scipy's expm below ``BATCHED_MIN_NORM`` it was
    5.1e-9 at worst measured, which the 1e-7 bound below keeps 20 times clear of."""
    from cloc_cli.model.df import search_path_differs

    (tmp_path / "c.yaml").write_text("""
name: stiff lowpass and GSORE
controller:
  kp: 1.0
  blocks:
    - {type: lowpass2, f_hz: 20000, damping: 1.0}
    - {type: gsore, f_ralpha_hz: 2, damping: 1.0, gamma: -0.5}
    - {type: lead_lag, f_d_hz: 26.67, f_t_hz: 240}
""")
    system = load_controller(tmp_path / "c.yaml").compile()
    assert search_path_differs(system)
    omega = 2 * np.pi * np.logspace(-3, 9, 1201)
    exact = describing_function(system, omega).values[:, 0]
    fast = describing_function(system, omega, search=True).values[:, 0]
    ok = np.isfinite(exact)
    assert ok.sum() > 1000
    assert np.max(np.abs(fast[ok] - exact[ok]) / np.abs(exact[ok])) <= 1e-7


def test_an_undamped_mode_at_the_input_frequency_gives_an_invalid_row_on_both_engines():
    """``Lambda = A^2 + w^2 I`` is singular where ``w`` equals an undamped mode of the reset
    block: that row is NaN and invalid on both engines (before, the kernel raised
    ZeroDivisionError and numpy LinAlgError for the whole grid); the other rows are those of
    the grid without it, to the kernel's 1e-9 relative against numpy (tests above)."""
    w0 = 10.0
    system = ResetSystem([[0.0, w0], [-w0, 0.0]], [1.0, 0.0], [1.0, 0.0], 0.0, [0.5, 0.5],
                         ("a", "b"))
    omega = np.array([5.0, w0, 20.0])
    clear = describing_function(system, omega[[0, 2]], (1, 3), engine="numpy").values
    for engine in ("numpy", "numba"):
        resp = describing_function(system, omega, (1, 3), engine=engine)
        assert resp.valid.tolist() == [True, False, True]
        assert np.all(np.isnan(resp.values[1]))
        np.testing.assert_allclose(resp.values[[0, 2]], clear, rtol=1e-9, atol=0)


def test_search_reference_gives_the_exact_references_branches():
    """The branch reference on the search path (a defective reset block: the GSORE) puts every
    reported phase on the branch the exact reference gives, to the bit, on the requested grid
    and on another; a reference value half a turn from its target is not trusted."""
    from cloc_cli.analysis.bode import branch_grid
    from cloc_cli.model.df import BRANCH_MARGIN, _base_linear_at, _branch_parts, _turns_clear

    system = load_controller(CONFIGS / "controllers" / "cglp_pi.yaml").compile()
    h = (1, 3, 5)
    fast_ref = describing_function(system, branch_grid(), h, search=True)
    exact_ref = describing_function(system, branch_grid(), h)
    assert fast_ref.search and not exact_ref.search
    assert fast_ref.exact() is fast_ref.exact() and not fast_ref.exact().search
    for omega in (2 * np.pi * np.logspace(0, 4, 600), 2 * np.pi * np.geomspace(0.3, 9e3, 77)):
        resp = describing_function(system, omega, h)
        np.testing.assert_array_equal(resp.on_branch_of(fast_ref).phase_deg,
                                      resp.on_branch_of(exact_ref).phase_deg)
    # a target whose reset part sits half a turn from the reference's: the guard refuses
    resp = describing_function(system, omega, h)
    bls = _base_linear_at(system, omega, resp.harmonics)
    ref = _branch_parts(fast_ref, resp.harmonics)
    assert _turns_clear(omega, resp.harmonics, resp.values, bls, ref, fast_ref)
    turned = resp.values.copy()
    wrapped = np.angle(resp.values[5, 0] / bls[5, 0])
    part = np.interp(np.log(omega[5]), np.log(ref[1][0]), ref[1][1])
    shift = np.radians(part) - wrapped - np.pi * (1 - 0.5 * BRANCH_MARGIN)
    turned[5, 0] = resp.values[5, 0] * np.exp(1j * shift)
    assert not _turns_clear(omega, resp.harmonics, turned, bls, ref, fast_ref)
