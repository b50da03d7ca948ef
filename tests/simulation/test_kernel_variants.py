"""The specialised kernels (:func:`cloc_cli.simulation.kernel.select_kernel`) against the generic
:func:`cloc_cli.simulation.kernel.run_loop`, bit for bit, on every output, the returned index and
the divergence record.

Reference: :func:`run_loop` itself, which tests/simulation/test_simulation.py and
test_saturation.py check against the plain-python step and test_legacy.py against the frozen
kernel. Each variant (controller order, plant order, whole delay, fractional flag) is compiled
once; the run-time flags (saturation with clipping, clamping and back-calculation anti-windup,
blocked resets, quantisation, disturbance, state weights, non-finite measurements, each
divergence bound) are exercised on each. Random systems with spectral radius below 1, so that
the runs last and reset often; the seeds are fixed.
"""

from __future__ import annotations

import numpy as np
import pytest

from cloc_cli.simulation import kernel as K
from cloc_cli.simulation.kernel import run_loop, select_kernel

BIG = 1e300
N = 3000
U_FF = 0.1 * np.cos(np.arange(N) * 0.029)  # a feedforward command

#: (n_c, n_p, delay, fractional, extras): the paper's CLOC-PI 2 loop without and with the
#: testbed's fractional delay, a pure gain, orders 1 to 5 with whole and fractional delays up to
#: the largest specialised one; with and without the disturbance / anti-windup / blocked-reset
#: branches
VARIANTS = [(8, 2, 0, False, False), (8, 2, 0, True, False), (8, 2, 0, True, True),
            (0, 1, 0, False, False), (1, 2, 1, True, False), (1, 2, 1, True, True),
            (3, 4, 2, False, False), (5, 3, K.MAX_SPECIALISED_DELAY, True, True)]
#: the cases that need ``extras``
EXTRAS = ("clamping", "back-calculation", "blocked resets", "disturbed")


def _stable(rng, n: int, radius: float) -> np.ndarray:
    m = rng.normal(size=(n, n))
    if n:
        m *= radius / np.max(np.abs(np.linalg.eigvals(m)))
    return m


def _system(n_c: int, n_p: int, seed: int) -> dict:
    rng = np.random.default_rng(seed)
    return dict(
        phi_p=_stable(rng, n_p, 0.98), gam_p=rng.normal(size=n_p) * 0.1,
        gam_p_prev=rng.normal(size=n_p) * 0.05, c_p=rng.normal(size=n_p),
        phi_c=_stable(rng, n_c, 0.95), gam_c=rng.normal(size=n_c),
        c_c=rng.normal(size=n_c) * 0.3, d_c=0.2,
        reset_t=np.ascontiguousarray(_stable(rng, n_c, 0.9).T),
        reset_e=rng.normal(size=n_c) * 0.1, gam_d=rng.normal(size=n_p) * 0.1)


#: run-time cases: (name, overrides of the base arguments)
CASES = {
    "plain": {},
    "no reset": dict(has_reset=False),
    "quantised": dict(q=0.05),
    "clipping": dict(saturate=True, u_min=-0.3, u_max=0.25),
    "clamping": dict(saturate=True, u_min=-0.3, u_max=0.25, aw_mode=1, aw=(0, 1)),
    "back-calculation": dict(saturate=True, u_min=-0.3, u_max=0.25, aw_mode=2, aw=(0,)),
    "blocked resets": dict(saturate=True, u_min=-0.3, u_max=0.25, block_reset=True),
    "disturbed": dict(has_dist=True),
    "weighted": dict(state_w="random"),
    "faults": dict(faults=True),
    "error bound": dict(max_error="half"),  # half the largest |r - y_q| of the unbounded run
    "command bound": dict(max_command="half"),  # half its largest |u_fb|
    "state bound": dict(max_state=0.01),
}


def _arguments(n_c: int, n_p: int, delay: int, fractional: bool, case: dict, seed: int):
    s = _system(n_c, n_p, seed)
    rng = np.random.default_rng(seed + 1)
    r = np.sin(np.arange(N) * 0.013) + 0.3 * np.sin(np.arange(N) * 0.071)
    noise = rng.normal(size=N) * 0.01
    if case.get("faults"):
        noise[rng.choice(N, 40, replace=False)] = np.nan
        noise[17] = np.inf
    aw = [i for i in case.get("aw", ()) if i < n_c]
    w = case.get("state_w")
    weights = rng.uniform(0.5, 2.0, n_c + n_p) if w == "random" else np.ones(n_c + n_p)
    if not s["phi_c"].size:
        s["phi_c"] = np.zeros((0, 0))
        s["reset_t"] = np.zeros((0, 0))
    args = (s["phi_p"], s["gam_p"], s["gam_p_prev"] if fractional else np.zeros(n_p), s["c_p"],
            s["phi_c"], s["gam_c"], s["c_c"], s["d_c"], case.get("has_reset", True),
            s["reset_t"], s["reset_e"], r, U_FF, noise,
            case.get("q", 0.0), delay, fractional, case.get("saturate", False),
            case.get("u_min", 0.0), case.get("u_max", 0.0),
            case.get("aw_mode", 0) if aw else 0, np.array(aw, dtype=np.int64),
            rng.uniform(-0.5, 0.5, len(aw)), case.get("block_reset", False),
            case.get("max_error", BIG), case.get("max_command", BIG),
            case.get("max_state", BIG), weights, case.get("has_dist", False), s["gam_d"],
            rng.normal(size=N) if case.get("has_dist") else np.zeros(1))
    return args


def _run(kernel, args):
    outs = [np.full(N, -7.0) for _ in range(5)] + [np.full(N, 9, np.uint8), np.full(3, -7.0)]
    k = kernel(*args, *outs)
    return int(k), outs


@pytest.mark.parametrize("variant", VARIANTS, ids=lambda v: "c{}p{}d{}f{:d}x{:d}".format(*v))
def test_specialised_kernel_equals_run_loop_bit_for_bit(variant):
    n_c, n_p, delay, fractional, extras = variant
    fast = select_kernel(n_c, n_p, delay, fractional, extras)
    assert fast is not run_loop  # a specialised kernel, not the fallback
    for seed, (name, case) in enumerate(CASES.items()):
        if name in EXTRAS and not extras:
            continue
        if "half" in case.values():
            _, free = _run(run_loop, _arguments(n_c, n_p, delay, fractional, {}, seed))
            largest = dict(max_error=np.max(np.abs(free[2])),
                           max_command=np.max(np.abs(free[4] - U_FF)))
            case = {key: largest[key] / 2 if value == "half" else value
                    for key, value in case.items()}
        args = _arguments(n_c, n_p, delay, fractional, case, seed)
        k_ref, ref = _run(run_loop, args)
        k_fast, got = _run(fast, args)
        assert k_fast == k_ref, name
        for a, b in zip(ref, got, strict=True):  # bit patterns: NaN and -0.0 included
            assert np.array_equal(a.view(np.uint8), b.view(np.uint8)), name
        fast = select_kernel(n_c, n_p, delay, fractional, extras)
        if name.endswith("bound"):
            assert k_ref >= 0 and ref[6][0] > 0, f"{name}: the run should diverge"
        elif name == "faults":
            assert ref[6][2] > 0
    # the runs reset (a controller with states) and last
    k_plain, out = _run(run_loop, _arguments(n_c, n_p, delay, fractional, {}, 0))
    assert k_plain == -1
    assert n_c == 0 or out[5].sum() > 10


def test_clipping_cases_clip():
    """The saturation cases really clip, and the anti-windup changes the run."""
    args = _arguments(3, 2, 0, False, CASES["clipping"], 3)
    _, plain = _run(run_loop, args)
    assert np.sum(plain[3] != plain[4]) > 100
    _, clamped = _run(run_loop, _arguments(3, 2, 0, False, CASES["clamping"], 3))
    assert not np.array_equal(plain[3], clamped[3])


def test_extras_are_chosen_from_the_arguments():
    """Each case that needs the branches is recognised from run_loop's arguments (a kernel
    without them would give other results: the test above shows the branches change the run)."""
    for name, case in CASES.items():
        a = _arguments(3, 2, 0, False, case, 0)
        need = K.kernel_extras(a[28], a[20], a[21], a[23])
        assert need == (name in EXTRAS), name


def test_large_loops_fall_back_to_run_loop():
    assert select_kernel(K.MAX_SPECIALISED_STATES + 1, 2, 0, False) is run_loop
    assert select_kernel(2, 2, K.MAX_SPECIALISED_DELAY + 1, True) is run_loop


def test_slp_switch_is_restored():
    from numba.core import config

    before = config.SLP_VECTORIZE
    with K._slp_vectorised():
        assert config.SLP_VECTORIZE == 1
    assert config.SLP_VECTORIZE == before


def test_generated_source_sums_in_run_loops_order():
    """The command sums ``D_c e`` first, then the states in index order; the controller update
    ``Gamma_c e`` first, then the columns of ``Phi_c`` (module docstring of the kernel)."""
    _, src = K.specialised_source(3, 2, 0, True, False)
    assert "u_fb = d_c * e + cc0 * xc0 + cc1 * xc1 + cc2 * xc2" in src
    assert "m1 = gc1 * e + pc0_1 * xc0 + pc1_1 * xc1 + pc2_1 * xc2" in src
    assert "o0 = gp0 * u_a + gb0 * u_b + pp0_0 * xp0 + pp1_0 * xp1" in src
    assert "worst = 0.0 + wx0 * wx0 + wx1 * wx1" in src
    assert "dist" not in src.split("):", 1)[1] and "aw_mode" not in src.split("):", 1)[1]
