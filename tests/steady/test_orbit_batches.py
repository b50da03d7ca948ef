"""The exact path's batched evaluations (issue 23 goal 2) against the per-segment code they
replace: the orbit's numbers on all segments at once (:mod:`cloc_cli.steady.segments`), the
batched zero scan (:func:`cloc_cli.steady.events._suspects`) and the dense Newton Jacobian
(:func:`cloc_cli.steady.newton._residual`), on CLOC-PI 2 (hundreds of resets per period)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

from cloc_cli.io.specs import load_controller, load_plant
from cloc_cli.model.closedloop import close_loop
from cloc_cli.steady import newton
from cloc_cli.steady.events import _suspects, _zeros_along, _zeros_inside
from cloc_cli.steady.flow import Flow
from cloc_cli.steady.hosisf import hosisf
from cloc_cli.steady.newton import _ends, _residual
from cloc_cli.steady.orbit import _orbit_quantities, periodic_orbit

from ..conftest import CONFIGS

TWO_PI = 2 * np.pi


@pytest.fixture(scope="module")
def cloc_pi_2():
    plant = load_plant(CONFIGS / "plant" / "spyder.yaml")
    system = load_controller(CONFIGS / "controllers" / "cloc_pi_2.yaml",
                             plant=plant).compile(plant)
    return close_loop(plant, system)


@pytest.fixture(scope="module")
def orbit_5hz(cloc_pi_2):
    orbit = periodic_orbit(cloc_pi_2, TWO_PI * 5.0, (1, 3, 5))
    assert orbit.converged and orbit.reset_times.size > 200  # a chattering orbit
    return orbit


def test_batched_orbit_numbers_equal_the_per_segment_loop(cloc_pi_2, orbit_5hz):
    """Harmonics of e and u, RMS and both peaks of the 242-reset orbit: the batch equals the
    per-segment loop to rounding (1e-12 of each quantity's scale; 1e-10 for the command's
    harmonics, whose modal terms cancel to 1e-4 of their sum)."""
    F = Flow(cloc_pi_2, orbit_5hz.omega, "reference", 1.0)
    times = orbit_5hz.reset_times
    X = orbit_5hz.states / F.d[None, :]
    args = (F, times, X, _ends(times, F.period), np.array([1, 3, 5]), 1024)
    loop = _orbit_quantities(*args, batch=False)
    batch = _orbit_quantities(*args)
    for a, b, rel in zip(loop, batch, (1e-12, 1e-10, 1e-12, 1e-12, 1e-12), strict=True):
        a, b = np.asarray(a), np.asarray(b)
        assert np.all(np.abs(a - b) <= rel * np.max(np.abs(a)))


@pytest.mark.parametrize("batch", [True, False])
def test_half_orbit_numbers_equal_the_whole_orbit(cloc_pi_2, orbit_5hz, batch):
    """The numbers of a half-wave symmetric orbit from its first half (``mirrored``: the
    second half is the mirror image) equal those of both halves evaluated: harmonics to 1e-12
    of the largest (the even order is zero), RMS and peaks to 1e-12; on the 242-reset orbit
    (121 segments evaluated instead of 242)."""
    F = Flow(cloc_pi_2, orbit_5hz.omega, "reference", 1.0)
    T = F.period
    times = orbit_5hz.reset_times
    X = orbit_5hz.states / F.d[None, :]
    m = times.size // 2
    assert np.allclose(times[m:], times[:m] + T / 2, rtol=0, atol=1e-12 * T)
    assert np.allclose(X[m:], -X[:m], rtol=1e-12, atol=1e-12 * np.max(np.abs(X)))
    harmonics = np.array([1, 2, 3, 5])
    whole = _orbit_quantities(F, times, X, _ends(times, T), harmonics, 1024, batch=batch)
    half = _orbit_quantities(F, times[:m], X[:m], _ends(times[:m], T / 2), harmonics, 1024,
                             batch=batch, mirrored=True)
    # no even harmonic in a mirrored orbit (exactly zero from the half, rounding otherwise)
    assert abs(half[0][1]) <= 1e-12 * np.max(np.abs(half[0]))
    assert abs(half[1][1]) <= 1e-10 * np.max(np.abs(half[1]))  # u: 1e-10 (above)
    for a, b, rel in zip(whole, half, (1e-12, 1e-10, 1e-12, 1e-12, 1e-12), strict=True):
        a, b = np.asarray(a), np.asarray(b)
        assert np.all(np.abs(a - b) <= rel * np.max(np.abs(a)))
    # the half's numbers alone are not the orbit's (the test can fail)
    plain = _orbit_quantities(F, times[:m], X[:m], _ends(times[:m], T / 2), harmonics, 1024,
                              batch=batch)
    assert abs(plain[2] - whole[2]) > 1e-6 * whole[2] or \
        np.max(np.abs(plain[0] - whole[0])) > 1e-6 * np.max(np.abs(whole[0]))


def test_batched_peaks_find_a_maximum_between_grid_points(cloc_pi_2, orbit_5hz):
    """The refined peak is at least the largest grid value and within 1e-12 of the per-segment
    bounded search (the grid alone may be up to 1.9 % low)."""
    F = Flow(cloc_pi_2, orbit_5hz.omega, "reference", 1.0)
    times = orbit_5hz.reset_times
    X = orbit_5hz.states / F.d[None, :]
    args = (F, times, X, _ends(times, F.period), np.array([1]), 1024)
    coarse = _orbit_quantities(*args[:-1], 16, batch=False)
    fine = _orbit_quantities(*args[:-1], 16)
    assert fine[3] == pytest.approx(coarse[3], rel=1e-12)
    assert fine[4] == pytest.approx(coarse[4], rel=1e-12)


@pytest.mark.parametrize("f_hz", [5.0, 150.0])
def test_batched_zero_scan_equals_the_segment_scan(cloc_pi_2, f_hz):
    """On the HOSISF-like two-reset guess (which has zeros inside its segments) and on the
    converged orbit (none), the batched scan returns what a scan of every segment returns."""
    w = TWO_PI * f_hz
    F = Flow(cloc_pi_2, w, "reference", 1.0)
    T = F.period
    orbit = periodic_orbit(cloc_pi_2, w, (1,))
    cases = [(orbit.reset_times, orbit.states / F.d[None, :])]
    guess = np.array([0.1, 0.6]) * T
    cases.append((guess, newton._fixed_time_states(F, guess, T)))
    for times, X in cases:
        ends = _ends(times, T)
        every, fine = [], True
        for i in range(times.size):  # every segment, as before the batch
            zeros, ok = _zeros_along(F, F.z(X[i], times[i]), ends[i] - times[i], 1024)
            if not ok:
                every, fine = [], False
                break
            every += [times[i] + u for u in zeros]
        assert _zeros_inside(F, times, X, T, 1024) == (every, fine)
        # the batch names at least every segment that holds a zero
        named = set(_suspects(F, times, X, ends - times, 1024).tolist())
        holding = {int(np.searchsorted(times, z, side="right") - 1) for z in every}
        assert holding <= named
    assert _zeros_inside(F, *cases[0], T, 1024) == ([], True)  # the orbit is consistent


def test_the_zero_scan_finds_the_zeros_of_the_two_reset_orbit(cloc_pi_2):
    """At 150 Hz the half-wave symmetric orbit with one reset per half period (Newton from the
    HOSISF's reset instant) has zeros of e inside its segment (CLOC-PI 2 resets 10 times per
    period there): the batch names that segment and the zeros are zeros of e."""
    w = TWO_PI * 150.0
    F = Flow(cloc_pi_2, w, "reference", 1.0)
    plant = load_plant(CONFIGS / "plant" / "spyder.yaml")
    system = load_controller(CONFIGS / "controllers" / "cloc_pi_2.yaml",
                             plant=plant).compile(plant)
    hs = hosisf(system, plant, np.array([w]), "reference", 99)
    P = F.period / 2
    times = np.array([np.radians(hs.reset_phase_deg[0]) / w])
    X = newton._fixed_time_states(F, times, P, True)
    times, X, _, _, ok, _ = newton._newton(F, times, X, P, flip=True)
    assert ok
    found, fine = _zeros_inside(F, times, X, P, 1024)
    assert fine and len(found) >= 2
    assert _suspects(F, times, X, _ends(times, P) - times, 1024).tolist() == [0]
    z0 = F.z(X[0], times[0])
    e = F.signal(z0, np.array(found) - times[0])
    assert np.max(np.abs(e)) < 1e-9 * np.max(np.abs(F.signal(z0, np.linspace(0, P, 200))))


@pytest.mark.parametrize("m", [1, 2, 5])
@pytest.mark.parametrize("flip", [False, True])
def test_dense_jacobian_equals_the_sparse_one_and_finite_differences(cloc_pi_2, m, flip):
    F = Flow(cloc_pi_2, TWO_PI * 150.0, "reference", 1.0)
    rng = np.random.default_rng(m)
    P = F.period / 2 if flip else F.period
    times = np.sort(rng.random(m)) * 0.9 * P
    X = rng.standard_normal((m, F.n))
    res, J = _residual(F, times, X, P, flip=flip)
    assert isinstance(J, np.ndarray)
    old = newton.DENSE_SIZE
    try:
        newton.DENSE_SIZE = 0
        res_s, J_s = _residual(F, times, X, P, flip=flip)
    finally:
        newton.DENSE_SIZE = old
    assert np.array_equal(res, res_s) and np.array_equal(J, J_s.toarray())
    u = np.concatenate([X.ravel(), times])
    fd = np.zeros_like(J)
    for k in range(u.size):
        d = 1e-6 * max(abs(u[k]), 1e-3) if k < m * F.n else 1e-9 * F.period
        up, um = u.copy(), u.copy()
        up[k] += d
        um[k] -= d
        r_p = _residual(F, up[m * F.n:], up[: m * F.n].reshape(m, F.n), P, False, flip)[0]
        r_m = _residual(F, um[m * F.n:], um[: m * F.n].reshape(m, F.n), P, False, flip)[0]
        fd[:, k] = (r_p - r_m) / (2 * d)
    assert np.max(np.abs(fd - J)) <= 1e-5 * np.max(np.abs(J))


def test_modal_sum_kernel_equals_numpy_and_the_complex_sum(cloc_pi_2):
    """The numba modal sum (real exponentials, one cosine and sine per conjugate pair) against
    its numpy twin and the plain complex sum ``Re sum c exp(lam s)``, with offsets that reach
    the -700 floor of the fastest mode."""
    from cloc_cli.steady.flow import _exp
    from cloc_cli.steady.segments import _modal_sum, _modal_sum_numpy, _pairs

    F = Flow(cloc_pi_2, TWO_PI * 5.0, "reference", 1.0)
    assert _pairs(F) is not None and _pairs(F)[1].size >= 2  # pairs and real modes both
    rng = np.random.default_rng(3)
    P, N = 500, F.lam.size
    coef = rng.standard_normal((P, N)) + 1j * rng.standard_normal((P, N))
    s = np.concatenate([rng.random(P - 2) * F.period, [0.0, F.period]])  # e^-41000 s: floored
    kernel, twin = _modal_sum(F, coef, s), _modal_sum_numpy(F, coef, s)
    plain = np.einsum("pl,pl->p", _exp(np.multiply.outer(s, F.lam)), coef).real
    scale = np.einsum("pl,pl->p", np.abs(_exp(np.multiply.outer(s, F.lam))), np.abs(coef))
    assert np.all(np.abs(kernel - twin) <= 1e-13 * scale)
    assert np.all(np.abs(kernel - plain) <= 1e-13 * scale)


# ------------------------------------------------ the kernels of issue 23 goal 2, second pass

@pytest.mark.parametrize("f_hz", [5.0, 150.0])
@pytest.mark.parametrize("flip", [False, True])
def test_condensed_newton_step_solves_the_full_system(cloc_pi_2, orbit_5hz, f_hz, flip):
    """The kernels' residuals equal :func:`_residual`'s (to rounding) and their (condensed)
    Newton step solves :func:`_residual`'s full system to 1e-8 of the residual. Where that
    system is well conditioned (150 Hz, and the 242-reset orbit perturbed) the step equals
    LAPACK's / SuperLU's solve to 1e-6 of its size (6e-8 measured on the 2662 unknowns of
    the whole orbit); random guesses at 5 Hz have segments over which the unstable base loop
    grows 1e16 times, and there only the residual is meaningful."""
    w = TWO_PI * f_hz
    F = Flow(cloc_pi_2, w, "reference", 1.0)
    P = F.period / 2 if flip else F.period
    rng = np.random.default_rng(7)
    cases = []
    for m in (1, 2, 5):
        cases.append((np.sort(rng.random(m)) * 0.9 * P, rng.standard_normal((m, F.n))))
    if f_hz == 5.0:
        t = orbit_5hz.reset_times
        # the half of the symmetric orbit: its first m / 2 instants (a comparison with
        # t[0] + P decides the mirror of t[0] by the rounding of T / 2)
        t = t[: t.size // 2] if flip else t
        cases.append((t, orbit_5hz.states[: t.size] / F.d[None, :] *
                      (1 + 1e-4 * rng.standard_normal((t.size, F.n)))))
    for j, (times, X) in enumerate(cases):
        res, J = _residual(F, times, X, P, flip=flip)
        res_k, step = newton._kernel_step(F, times, X, P, flip)
        # rounding of the terms (states of the size of X) that cancel in the residuals
        assert np.max(np.abs(res_k - res)) <= 1e-12 * max(np.max(np.abs(res)),
                                                          np.max(np.abs(X)))
        assert np.max(np.abs(J @ step + res)) <= 1e-8 * np.max(np.abs(res))
        if f_hz == 150.0 or j == 3:
            full = newton._solve(J, -res)
            assert np.max(np.abs(step - full)) <= 1e-6 * np.max(np.abs(full))


def test_newton_kernel_converges_where_the_python_loop_does(cloc_pi_2, orbit_5hz,
                                                              monkeypatch):
    """Newton in one kernel and the plain loop (:func:`_residual` and LAPACK, the path of an
    ill-conditioned eigenbasis) from the same perturbed guess: both converge, to the same
    instants (1e-12 of the period) and states (1e-9 of their size)."""
    F = Flow(cloc_pi_2, orbit_5hz.omega, "reference", 1.0)
    P = F.period / 2
    t = orbit_5hz.reset_times
    t = t[: t.size // 2]  # the half of the symmetric orbit (not t < t[0] + P: rounding)
    X = orbit_5hz.states[: t.size] / F.d[None, :]
    rng = np.random.default_rng(1)
    t0 = t + 1e-6 * F.period * rng.standard_normal(t.size)
    X0 = X * (1 + 1e-3 * rng.standard_normal(X.shape))
    fast = newton._newton(F, t0, X0, P, flip=True)
    monkeypatch.setattr(newton, "_kernel_ready", lambda F: False)
    plain = newton._newton(F, t0, X0, P, flip=True)
    assert fast[4] and plain[4]
    assert np.max(np.abs(fast[0] - plain[0])) <= 1e-12 * F.period
    assert np.max(np.abs(fast[1] - plain[1])) <= 1e-9 * np.max(np.abs(plain[1]))


@pytest.mark.parametrize("kernel", [True, False])
def test_newton_stops_on_a_quadratic_rate_only_where_the_orbit_is_converged(
        cloc_pi_2, orbit_5hz, monkeypatch, kernel):
    """The run stops once two full steps show a quadratic rate that puts the next step below
    the tolerance (a chattering orbit's last steps cost 2 ms each at 1 Hz): from a perturbed
    guess it needs at most 4 steps (5-6 before the rule), and a second run from its result
    moves the instants by at most 5e-12 of the period and the states by 1e-9 of their size
    (measured over seeds 2-5: 1e-13 to 6.4e-13 of the period, states 2e-11), on both paths."""
    F = Flow(cloc_pi_2, orbit_5hz.omega, "reference", 1.0)
    P = F.period / 2
    t = orbit_5hz.reset_times
    t = t[: t.size // 2]
    X = orbit_5hz.states[: t.size] / F.d[None, :]
    rng = np.random.default_rng(2)
    t0 = t + 1e-7 * F.period * rng.standard_normal(t.size)
    X0 = X * (1 + 1e-4 * rng.standard_normal(X.shape))
    if not kernel:
        monkeypatch.setattr(newton, "_kernel_ready", lambda F: False)
    first = newton._newton(F, t0, X0, P, flip=True)
    assert first.ok and first.iterations <= 4
    again = newton._newton(F, first.times, first.X, P, flip=True)
    assert again.ok
    assert np.max(np.abs(again.times - first.times)) <= 5e-12 * F.period
    assert np.max(np.abs(again.X - first.X)) <= 1e-9 * np.max(np.abs(first.X))


def test_orbit_number_kernels_equal_their_numpy_twin(cloc_pi_2, orbit_5hz):
    """:func:`segments._numbers_kernel` (quadrature, grid and probe maxima, bounded search;
    powers and squares of exponentials) against :func:`segments._numbers_numpy` (direct
    exponentials): energy and both peaks to 1e-13, on the chattering orbit and on a
    two-reset one (long segments, 16 grid points per mode period)."""
    from cloc_cli.steady import segments

    for omega, times, X in ((orbit_5hz.omega, orbit_5hz.reset_times, orbit_5hz.states),
                            (TWO_PI * 500.0, None, None)):
        F = Flow(cloc_pi_2, omega, "reference", 1.0)
        if times is None:
            orbit = periodic_orbit(cloc_pi_2, omega, (1,))
            times, X = orbit.reset_times, orbit.states
        X = X / F.d[None, :]
        spans = _ends(times, F.period) - times
        Z0 = np.concatenate([X, F.gen_batch(times)], axis=1) @ F.Vinv.T
        ce, cu = Z0 * F.rowsV["e"], Z0 * F.rowsV["u"]
        count = F.points_many(spans, 1024)
        kernel = segments._numbers_kernel(F, ce, cu, spans, count, 0.95)
        twin = segments._numbers_numpy(F, ce, cu, spans, count, 0.95)
        assert kernel == pytest.approx(twin, rel=1e-13)


@pytest.mark.parametrize("f_hz", [1.0, 5.0, 150.0])
def test_suspects_kernel_names_the_segments_numpy_names(cloc_pi_2, f_hz):
    """The zero scan's kernel and its numpy twin name the same segments: on the converged
    orbit (a chattering one at 1 and 5 Hz) and on two- and four-reset guesses (at 5 and
    150 Hz; at 1 Hz their fixed-instant states are singular)."""
    w = TWO_PI * f_hz
    F = Flow(cloc_pi_2, w, "reference", 1.0)
    T = F.period
    orbit = periodic_orbit(cloc_pi_2, w, (1,))
    cases = [(orbit.reset_times, orbit.states / F.d[None, :])]
    for g in ([0.1, 0.6], [0.05, 0.2, 0.55, 0.7]) if f_hz > 1 else ():
        guess = np.array(g) * T
        cases.append((guess, newton._fixed_time_states(F, guess, T)))
    for times, X in cases:
        spans = _ends(times, T) - times
        assert np.array_equal(_suspects(F, times, X, spans, 1024),
                              _suspects(F, times, X, spans, 1024, kernel=False))


def test_monodromy_kernel_equals_the_product_of_saltation_matrices(cloc_pi_2):
    """The multipliers from the kernels' flows and product against the plain product
    ``S_i expm(A s_i) ...`` in Python on a 10-reset orbit, with the flow's own closed forms
    (``Flow.expm_x_batch``, ``Flow.propagate``: the old code's) and with scipy's ``expm``
    throughout: the largest (``max_multiplier``) to 1e-5 relative, all to 1e-4 of it. The
    product's norm is 1.6e5 and the eigenbases' condition 4e5: the smaller multipliers move by
    up to 1 % with the summation order alone, which is why ``max_multiplier`` has few digits
    on long orbits."""
    F = Flow(cloc_pi_2, TWO_PI * 150.0, "reference", 1.0)
    orbit = periodic_orbit(cloc_pi_2, F.omega, (1,))
    assert orbit.reset_times.size == 10
    times, X = orbit.reset_times, orbit.states / F.d[None, :]
    n, M, h, r = F.n, F.M, F.h, F.r
    spans = _ends(times, F.period) - times
    kernel = np.abs(newton._multipliers(F, times, X, F.period))
    closed = (F.expm_x_batch(spans), F.propagate(np.concatenate([X, F.gen_batch(times)], 1),
                                                 spans))
    exact = [scipy.linalg.expm(M * s) for s in spans]
    scipy_flows = (np.array([E[:n, :n] for E in exact]),
                   np.array([E @ F.z(x, t) for E, x, t in zip(exact, X, times, strict=True)]))
    for Exx, Z in (closed, scipy_flows):
        Psi = np.eye(n)
        for E, z in zip(Exx, Z, strict=True):
            f_minus, f_plus = M @ z, M @ (r * z)
            S = np.diag(r[:n]) + np.outer((f_plus - r * f_minus)[:n] / (h @ f_minus), h[:n])
            Psi = S @ E @ Psi
        plain = np.sort(np.abs(np.linalg.eigvals(Psi)))[::-1]
        assert kernel[0] == pytest.approx(plain[0], rel=1e-5)
        assert np.max(np.abs(kernel - plain)) <= 1e-4 * plain[0]


def test_a_symmetric_guess_that_fails_is_not_retried_as_a_whole_orbit(cloc_pi_2):
    """At 5 Hz CLOC-PI 2 resets 242 times per period; Newton from the HOSISF's two-reset guess
    fails (40 iterations on the half orbit). The whole-orbit attempt from the same mirrored
    guess repeated those iterations exactly (the equations are equivariant; issue 23: 4/5 of
    the Newton time was such runs): now the forward run follows at once."""
    w = TWO_PI * 5.0
    plant = load_plant(CONFIGS / "plant" / "spyder.yaml")
    system = load_controller(CONFIGS / "controllers" / "cloc_pi_2.yaml",
                             plant=plant).compile(plant)
    hs = hosisf(system, plant, np.array([w]), "reference", 99)
    t0 = np.radians(hs.reset_phase_deg[0]) / w
    orbit = periodic_orbit(cloc_pi_2, w, (1,), guess_times=np.array([t0, t0 + np.pi / w]))
    assert orbit.converged and orbit.reset_times.size == 242
    assert orbit.iterations <= 50  # 40 (half, failed) + the forward run's; 83 before


def test_flow_loop_parts_cached_per_loop_and_not_stale(cloc_pi_2):
    """The loop's own parts of a Flow (balancing, the loop block's eigendecomposition, the
    fastest mode) are computed once per loop and equal a fresh computation; a different loop
    (another object with other matrices) gets its own."""
    import dataclasses

    from cloc_cli.steady import flow

    flow._LOOP_PARTS.clear()
    a = Flow(cloc_pi_2, TWO_PI * 5.0, "reference", 1.0)
    b = Flow(cloc_pi_2, TWO_PI * 50.0, "reference", 1.0)
    assert a.VA is b.VA and a.d is b.d  # shared
    _, (d, _) = scipy.linalg.matrix_balance(cloc_pi_2.A, permute=False, separate=True)
    lamA, VA = np.linalg.eig(cloc_pi_2.A * d[None, :] / d[:, None])
    assert np.array_equal(a.d, d) and np.array_equal(a.lamA, lamA) and np.array_equal(a.VA, VA)
    other = dataclasses.replace(cloc_pi_2, A=cloc_pi_2.A * 2.0)
    # a dead loop's entry under this loop's id (ids are reused): the entry's matrices are not
    # this loop's, so it is not used (before the review this case was not exercised: a new
    # object never shares an id with a live one)
    with flow._LOOP_PARTS_LOCK:
        flow._LOOP_PARTS[id(other)] = flow._LOOP_PARTS[id(cloc_pi_2)]
    c = Flow(other, TWO_PI * 5.0, "reference", 1.0)
    assert c.VA is not a.VA
    assert np.allclose(np.sort_complex(c.lamA), np.sort_complex(2.0 * a.lamA), rtol=1e-9)


@pytest.mark.parametrize("f_hz", [1.0, 20.0, 1000.0])
def test_modal_march_equals_the_exact_simulators_march(cloc_pi_2, f_hz):
    """The forward run's march on the modal coordinates (:mod:`cloc_cli.steady.modal`) against
    the exact simulator's (:meth:`ExactFlow.march`, the plain twin) on the same short ladder,
    two periods from rest (2,392 resets at 1 Hz): the same number of resets, the same final
    side, instants within 1e-5 of a step (the ladder locates them to 2^-20 of a step; the two
    differ by rounding, which the unstable base loop amplifies over two thousand resets),
    post-reset states and the final state within 1e-6 of their size."""
    from cloc_cli.steady.forward import _ForwardRun
    from cloc_cli.steady.modal import ModalMarch, available

    F = Flow(cloc_pi_2, TWO_PI * f_hz, "reference", 1.0)
    assert available(F)
    run = _ForwardRun(F, 1024, 8, True, 20)
    flow = run.flow
    modal = ModalMarch(F, run.h, flow.ladder.shape[0], flow.q_first)
    z1, z2 = run.z.copy(), run.z.copy()
    steps = 4 * run.half_steps
    s1 = flow.march(z1, run.sign, steps, 100_000, store_states=True)
    s2 = modal.march(z2, run.sign, steps, 100_000)
    assert s1[1].size == s2[1].size > 3 and s1[0] == s2[0] and s1[3] == s2[3] == 0
    assert np.max(np.abs(s1[1] - s2[1])) <= 1e-5
    assert np.max(np.abs(s1[2] - s2[2])) <= 1e-6 * np.max(np.abs(s1[2]))
    assert np.max(np.abs(z1 - z2)) <= 1e-6 * np.max(np.abs(z1))
    # a capacity below the resets ends the march (status 1), as the simulator's does
    z3, z4 = run.z.copy(), run.z.copy()
    c1 = flow.march(z3, run.sign, steps, 3, store_states=True)
    c2 = modal.march(z4, run.sign, steps, 3)
    assert c1[3] == c2[3] == 1 and c1[1].size == c2[1].size == 3


def test_repeat_kernel_equals_its_plain_twin():
    """The forward run's repeat test (:func:`cloc_cli.steady.forward._repeat`) against the
    per-pair numpy check it replaced, on random strobes with planted half-wave, period-1 and
    period-3 repeats, near misses and runs too short for a repeat."""
    from cloc_cli.steady.forward import _repeat, _repeat_plain

    rng = np.random.default_rng(3)
    seen = set()
    for trial in range(400):
        j = int(rng.integers(0, 20))
        S = rng.normal(size=(j + 1, 4))
        kind = trial % 4
        if kind == 0 and j >= 1:
            S[j] = -S[j - 1] * (1 + rng.normal(scale=1e-6, size=4))
        elif kind in (1, 2):
            k = 1 if kind == 1 else 3
            for q in range(j + 1):
                if q >= 2 * k:
                    S[q] = S[q - 2 * k] + rng.normal(scale=1e-6, size=4)
        thr = np.full(4, 10.0 ** -rng.integers(4, 8))
        strobes = list(S)
        a = _repeat(np.ascontiguousarray(S), j, thr, bool(trial % 3), 4)
        b = _repeat_plain(strobes, thr, bool(trial % 3), 4)
        assert a == b
        seen.add(a)
    assert {-1, 0, 1, 3} <= seen


def test_a_k_period_repeat_needs_4k_strobes():
    """Review (2026-12-18): with ``2k <= j < 4k - 1`` the repeat test compared strobes with
    wrapped negative indices (the end of the list), so 3 equal strobes passed as a period-1
    repeat; one period against the one before needs 4 half-period strobes."""
    from cloc_cli.steady.forward import _repeat, _repeat_plain

    thr = np.full(2, 1e-9)
    for j, want in ((2, 0), (3, 1)):
        S = np.ones((j + 1, 2))
        assert _repeat(S, j, thr, False, 1) == want == _repeat_plain(list(S), thr, False, 1)


@pytest.mark.parametrize("kernel", [True, False])
def test_smooth_segments_integrate_without_refinement(cloc_pi_2, monkeypatch, kernel):
    """Segments whose grid step turns no mode by more than SMOOTH_STEP (the 11 us segments of
    the 1 Hz orbit of CLOC-PI 2) take the uniform grid alone for ``int e^2``: the energy
    equals that with the refinement after every reset to 1e-14 (the quadrature error is
    ~1e-19), peaks are unchanged; the kernel and its numpy twin both."""
    from cloc_cli.steady import segments

    w = TWO_PI * 1.0
    orbit = periodic_orbit(cloc_pi_2, w, (1,))
    F = Flow(cloc_pi_2, w, "reference", 1.0)
    m = orbit.reset_times.size // 2
    times, X = orbit.reset_times[:m], orbit.states[:m] / F.d[None, :]
    spans = _ends(times, F.period / 2) - times
    count = F.points_many(spans, 1024)
    smooth = np.max(np.abs(F.lam)) * spans / count <= segments.SMOOTH_STEP
    assert 0 < smooth.sum() < m  # both kinds
    Z0 = np.concatenate([X, F.gen_batch(times)], axis=1)
    C = Z0 @ F.Vinv.T
    ce, cu = C * F.rowsV["e"], C * F.rowsV["u"]
    numbers = segments._numbers_kernel if kernel else segments._numbers_numpy
    fast = numbers(F, ce, cu, spans, count, 0.95)
    monkeypatch.setattr(segments, "SMOOTH_STEP", -1.0)  # refine every segment
    full = numbers(F, ce, cu, spans, count, 0.95)
    assert fast[0] == pytest.approx(full[0], rel=1e-14) and fast[1:] == full[1:]


def test_block_exponentials_by_kind_equal_the_complex_exponential():
    """The blocks kernel's exponentials (:func:`newton._exps`): a real eigenvalue's real
    exponential, a conjugate pair's lower member as the conjugate of the upper's and any other
    eigenvalue's complex exponential all equal ``exp(lam s)`` (real part floored at -700) bit
    for bit; an eigenvalue without an exact conjugate is computed, not mirrored."""
    lam = np.array([-3.0, 2.0 + 5.0j, -1.5, 2.0 - 5.0j, -800.0 + 1.0j, -800.0 - 1.0j,
                    0.5 + 0.25j, 0.5 - 0.2500001j, 0.0, -7.0e4])
    kind = newton._exp_kinds(lam)
    assert kind.tolist() == [-1, -2, -1, 1, -2, 4, -2, -2, -1, -1]
    for s in (0.0, 1e-3, 0.37, 2.0):
        ex = np.empty(lam.size, dtype=complex)
        newton._exps(lam, kind, s, ex)
        e = lam * s
        ref = np.exp(np.maximum(e.real, -700.0) + 1j * e.imag)
        assert np.array_equal(ex, ref)


def test_compiled_along_equals_the_flows(cloc_pi_2, orbit_5hz):
    """The zero search's scalar ``e(s)`` (:func:`segments.along`, compiled modal sum) equals
    :meth:`Flow.along` (numpy) to 1e-13 of the signal's scale after a reset of the 5 Hz orbit,
    for ``e``, ``u`` and ``e'``."""
    from cloc_cli.steady import segments

    F = Flow(cloc_pi_2, orbit_5hz.omega, "reference", 1.0)
    z0 = F.z(orbit_5hz.states[3] / F.d, orbit_5hz.reset_times[3])
    s = np.linspace(0.0, 0.2 * F.period, 41)
    for which in ("e", "u", "de"):
        ref = np.array([F.along(z0, which)(u) for u in s])
        got = np.array([segments.along(F, z0, which)(u) for u in s])
        assert np.max(np.abs(got - ref)) <= 1e-13 * np.max(np.abs(ref))


def _rerun_spread(F, orbit, runs: int = 8, seed: int = 0) -> float:
    """How far ``max |mu|`` of ``orbit`` (half-wave symmetric) moves over Newton re-runs from
    the orbit perturbed by 1e-15 relative (the reviewer's measure of its rounding spread)."""
    P = F.period / 2
    half = orbit.reset_times.size // 2
    times, X = orbit.reset_times[:half], orbit.states[:half] / F.d[None, :]
    rng = np.random.default_rng(seed)
    tops = []
    for _ in range(runs):
        run = newton._newton(F, times * (1 + 1e-15 * rng.standard_normal(times.shape)),
                             X * (1 + 1e-15 * rng.standard_normal(X.shape)), P, flip=True)
        assert run.ok
        tops.append(np.max(np.abs(newton._multipliers(F, run.times, run.X, P, True))))
    return float(np.max(np.abs(np.array(tops) - orbit.max_multiplier)))


def test_multiplier_accuracy_shows_the_chattering_orbits_ill_conditioning(cloc_pi_2, orbit_5hz):
    # review finding (2026-12-18): max |mu| of a chattering orbit moved by up to 14 % between
    # two builds whose orbits differ at the Newton stall level (~1e-11 of a period), while
    # 16 digits were written. The accuracy (the larger change of max |mu| over the Newton
    # run's last step and over one more step) must show that: measured on this orbit 1.3e-8
    # on |mu| = 9.5e-6; on a 2-reset orbit of the same loop (700 Hz, |mu| 0.97) 1.4e-11
    # absolute: the bounds sit 7 to 1000 times from what was measured
    mu = orbit_5hz.max_multiplier
    assert 1e-5 * mu <= orbit_5hz.multiplier_accuracy <= 0.5 * mu
    smooth = periodic_orbit(cloc_pi_2, TWO_PI * 700.0, (1, 3, 5))
    assert smooth.converged and smooth.reset_times.size == 2
    assert smooth.multiplier_accuracy <= 1e-10 * smooth.max_multiplier
    # against the spread over Newton re-runs (second review, 2026-12-18): accuracy / spread
    # measured 0.50 at 5 Hz and 0.042 at 14 Hz (the worst of 20 CLOC-PI orbits; the last step
    # alone gave 0.0033 there); the written digits use 10x the accuracy
    # (io/formats/predict.WRITTEN_ACCURACY_FACTOR)
    at_14hz = periodic_orbit(cloc_pi_2, TWO_PI * 14.0, (1, 3, 5))
    assert at_14hz.converged and at_14hz.reset_times.size > 50
    for orbit, low in ((orbit_5hz, 0.1), (at_14hz, 0.02)):
        spread = _rerun_spread(Flow(cloc_pi_2, orbit.omega, "reference", 1.0), orbit)
        assert low * spread <= orbit.multiplier_accuracy <= 30 * spread


@pytest.mark.parametrize("value, accuracy, written", [
    (2.4689383e-05, 2.36e-07, 2.47e-05), (0.96839830874123, 1.07e-14, 0.96839830874123),
    (1.3257747e-05, 1.3e-08, 1.326e-05), (0.5, 0.0, 0.5), (0.5, float("nan"), 0.5),
    (1.2e-5, 3e-5, 1e-5), (float("nan"), 1e-3, None)])
def test_max_multiplier_is_written_to_its_accuracy(value, accuracy, written):
    from cloc_cli.io.formats.predict import to_accuracy

    assert to_accuracy(value, accuracy) == written


@pytest.mark.parametrize("value, accuracy, written", [
    (9.5055e-06, 1.3e-08, 9.5e-06), (0.0024502, 5.7e-07, 0.00245),
    (0.9711709312345, 1.4e-11, 0.9711709312), (0.5, float("nan"), 0.5)])
def test_max_multiplier_is_written_to_ten_times_its_accuracy(value, accuracy, written):
    # the estimate was at worst 0.042 of the re-run spread (CLOC-PI 2 at 14 Hz: 5.7e-7
    # against 1.3e-5, so 0.00245 is what holds there)
    from cloc_cli.io.formats.predict import written_multiplier

    assert written_multiplier(value, accuracy) == written


def test_a_newton_run_that_has_lost_its_way_stops_early(cloc_pi_2, monkeypatch):
    """CLOC-PI 2 at 20 Hz: from the HOSISF guess (one reset per half period), then with the
    zero scan's four more, Newton bounced at steps of 1.0 for all 40 iterations before the
    forward run found the 62-reset orbit (measured 2026-12-18). The run now fails after
    LOST_RUNS (16) steps at or above LOST_STEP, and the orbit is the same (bound 20: the
    measured 16 plus the steps before the bouncing starts)."""
    import cloc_cli.steady.orbit as orbit_module

    runs = []
    plain = orbit_module._newton

    def recording(*args, **kwargs):
        run = plain(*args, **kwargs)
        runs.append(run)
        return run

    monkeypatch.setattr(orbit_module, "_newton", recording)
    w = TWO_PI * 20.0
    t0 = 0.25 * TWO_PI / w
    orbit = periodic_orbit(cloc_pi_2, w, (1,), guess_times=np.array([t0, t0 + np.pi / w]))
    assert orbit.converged and orbit.reset_times.size == 62
    failed = [r for r in runs if not r.ok]
    assert failed and all(r.iterations <= 20 for r in failed)


def test_a_linear_loops_multiplier_has_its_rounding_as_accuracy():
    # a user's check (2026-12-18): the voice-coil PID's max |mu| at 1 Hz was written with 17
    # digits and accuracy 0, 7.8e-12 relative from exp(-35.5158 T); the accuracy is now the
    # difference to that second path, |e^(lam P)| of the loop's eigenvalues (measured 7.8e-12,
    # 7.8e-13, 1.1e-13 relative at 1, 10, 80 Hz; bounds 0 < acc <= 1e-9 |mu|)
    plant = load_plant(CONFIGS / "examples" / "voicecoil" / "plant.yaml")
    system = load_controller(CONFIGS / "examples" / "voicecoil" / "pid.yaml",
                             plant=plant).compile(plant)
    loop = close_loop(plant, system)
    for f in (1.0, 80.0):
        orbit = periodic_orbit(loop, TWO_PI * f, (1,))
        assert orbit.converged and orbit.reset_times.size == 0
        assert 0 < orbit.multiplier_accuracy <= 1e-9 * orbit.max_multiplier
        rate = np.max(np.linalg.eigvals(loop.A).real)
        assert orbit.max_multiplier == pytest.approx(np.exp(rate / f), rel=1e-9)
