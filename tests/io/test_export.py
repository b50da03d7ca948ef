"""cloc export: the discrete controller realisation, its C/JSON/MATLAB text, and the proof that the
compiled C step is the simulation kernel's controller, bit for bit.

Reference values: the simulation kernel itself (cloc_cli.simulation.kernel via run_controller) is
the reference of every bit-for-bit check; float32 unit roundoff 2^-24 = 5.96e-8 is the scale of
the single-precision checks.
"""

from __future__ import annotations

import ctypes
import dataclasses
import json
import re

import numpy as np
import pytest

from cloc_cli.errors import AnalysisError, ParameterError, SpecError
from cloc_cli.io.export import c_code, identifier
from cloc_cli.io.export.common import literal
from cloc_cli.io.export.json import json_data
from cloc_cli.io.export.matlab import matlab_code
from cloc_cli.io.export.verify import compile_c, find_compiler, verify
from cloc_cli.io.specs import load_controller, load_experiment
from cloc_cli.model.system import ResetSystem
from cloc_cli.simulation.discrete import discretise_loop, tustin
from cloc_cli.simulation.realisation import (
    CANCELLATION_WARNING,
    conditioning,
    discrete_controller,
    precision_error,
    record_runs,
    replay,
    replay_reference,
    state_at,
)

from ..conftest import CONFIGS

NAMES = ("pid", "cglp_pid", "cglp_pi", "cloc_pi_1", "cloc_pi_2")
EXPERIMENTS = {"tustin": CONFIGS / "experiments" / "spyder_exact.yaml",
               "zoh": CONFIGS / "experiments" / "spyder_zoh.yaml"}
EPS32 = 2.0**-24  # float32 unit roundoff

CC = find_compiler()
needs_cc = pytest.mark.skipif(CC is None, reason="no C compiler ($CC, cc, gcc, clang) on PATH: "
                              "the generated C cannot be compiled here")


@pytest.fixture(scope="module")
def paper():
    return {n: load_controller(CONFIGS / "controllers" / f"{n}.yaml") for n in NAMES}


@pytest.fixture(scope="module")
def experiments():
    return {m: load_experiment(p) for m, p in EXPERIMENTS.items()}


_RUNS: dict = {}


def _runs(paper, experiments, name, method, refs=("3",)):
    """Recorded kernel runs (cached for the module): Table II reference 3 by default."""
    key = (name, method, refs)
    if key not in _RUNS:
        ctrl = paper[name]
        _RUNS[key] = record_runs(ctrl.compile(), ctrl.plant, experiments[method], refs)
    return _RUNS[key]


def _realise(paper, experiments, name, method, coordinates="simulation"):
    ctrl, exp = paper[name], experiments[method]
    return discrete_controller(ctrl.compile(), exp.sample_time, method,
                               exp.options.saturation, ctrl.name, coordinates, ctrl.gain(),
                               ctrl.source)


def _bits(a):
    a = np.ascontiguousarray(a)
    return a.view(np.int32 if a.dtype == np.float32 else np.int64)


# --------------------------------------------------------------------------------------------
# the realisation


@pytest.mark.parametrize("method", ["tustin", "zoh"])
@pytest.mark.parametrize("name", NAMES)
def test_realisation_is_the_kernels(paper, experiments, name, method):
    """The simulation coordinates are discretise_loop's controller arrays, bit for bit."""
    ctrl = paper[name]
    loop = discretise_loop(ctrl.plant, ctrl.compile(), 1e-4, 0, method)
    dc = _realise(paper, experiments, name, method)
    for mine, theirs in ((dc.phi, loop.phi_c), (dc.gam, loop.gam_c), (dc.c, loop.c_c)):
        assert np.array_equal(_bits(mine), _bits(theirs))
    assert dc.d == loop.d_c and dc.has_reset == loop.has_reset
    if dc.has_reset:
        assert np.array_equal(_bits(dc.reset_matrix), _bits(loop.reset_matrix))
        assert np.array_equal(_bits(dc.reset_e), _bits(loop.reset_e))
    else:  # never used by the kernel; exported as the identity
        assert np.array_equal(dc.reset_matrix, np.eye(dc.n_states))


@pytest.mark.parametrize("name", ["cglp_pi", "cloc_pi_1"])
def test_cascade_is_the_same_controller(paper, experiments, name):
    """Cascade coordinates w = M x_d: the similarity transform of the simulation coordinates
    (dynamics, output and reset map), with the continuous C and a diagonal reset."""
    dc = _realise(paper, experiments, name, "tustin")
    cas = _realise(paper, experiments, name, "tustin", "cascade")
    sys = paper[name].compile()
    *_, M = tustin(sys.A, sys.B, sys.C, sys.D, 1e-4)
    Minv = np.linalg.inv(M)

    def close(a, b):  # relative to the larger entries: the transforms are O(1e3) conditioned
        return np.max(np.abs(a - b)) <= 1e-9 * max(np.max(np.abs(b)), 1.0)

    assert close(cas.phi, M @ dc.phi @ Minv)
    assert close(cas.gam, M @ dc.gam)
    assert close(cas.c, dc.c @ Minv)
    assert close(cas.reset_matrix, M @ dc.reset_matrix @ Minv)
    assert close(cas.reset_e, M @ dc.reset_e)
    assert np.array_equal(cas.reset_matrix, np.diag(sys.a_r)) and np.array_equal(cas.c, sys.C)


def test_operation_count_and_coefficients(paper, experiments):
    """Dense step: CLOC-PI 1 (8 states) needs (n+1) + n(n+1) = 81 multiplies and 1 + n+1 + n^2
    = 74 additions per sample (the first the finiteness test e - e), 3 comparisons (that test
    and the reset test), n(n+1) = 72 multiplies more on a reset; PID (linear) none for reset."""
    ops = _realise(paper, experiments, "cloc_pi_1", "tustin").operation_count()
    assert (ops.multiplies, ops.additions, ops.comparisons) == (81, 74, 3)
    assert (ops.reset_multiplies, ops.reset_additions) == (72, 64)
    pid = _realise(paper, experiments, "pid", "tustin")
    assert pid.operation_count().reset_multiplies == 0 and pid.coefficients() == 9 + 3 + 3 + 1


# --------------------------------------------------------------------------------------------
# replay: the controller alone


def test_replay_kernel_equals_python_reference(paper, experiments):
    """numba replay and the plain-Python step agree bit for bit in double and single, with
    saturation clipping and exact-zero errors (which reset)."""
    base = _realise(paper, experiments, "cglp_pid", "tustin")
    dc = dataclasses.replace(base, saturation=(-0.3, 0.3))
    rng = np.random.default_rng(3)
    e = 2e-6 * np.sin(np.arange(400) * 0.05) + 2e-7 * rng.standard_normal(400)
    e[[0, 50, 51, 200]] = 0.0
    u_ff = 0.05 * np.sin(np.arange(400) * 0.01)
    for precision in ("double", "single"):
        fast = replay(dc, e, u_ff, precision)
        slow = replay_reference(dc, e, u_ff, precision)
        assert np.array_equal(_bits(fast.u), _bits(slow.u))
        assert np.array_equal(fast.reset, slow.reset)
        assert fast.reset[[0, 50, 51, 200]].all()
        assert np.any(np.abs(fast.u) == np.float32(0.3) if precision == "single" else 0.3)


@pytest.mark.parametrize("method", ["tustin", "zoh"])
@pytest.mark.parametrize("name", NAMES)
def test_replay_equals_simulation_kernel(paper, experiments, name, method):
    """Driven by the recorded error, the double replay is the loop's command bit for bit."""
    run = _runs(paper, experiments, name, method)[0]
    rep = replay(_realise(paper, experiments, name, method), run.e, run.u_ff)
    assert np.array_equal(_bits(rep.u), _bits(run.u))
    assert np.array_equal(rep.reset, run.reset)
    assert (run.reset.sum() > 0) == (name != "pid")


def test_single_precision_bound_and_conditioning(paper, experiments):
    """Over the Table II runs: float32 errors are a few unit roundoffs of the command for every
    controller in cascade coordinates; the CLOC-PI filters' Tustin states cancel in the output
    (C_d entries of +-8e9 against |u_fb| of 1e2-1e3), are flagged and lose 3x or more to it."""
    refs = ("1", "2", "3", "steady")
    for name in NAMES:
        ctrl = paper[name]
        runs = _runs(paper, experiments, name, "tustin", refs)
        rep = conditioning(ctrl.compile(), 1e-4, "tustin", runs)
        sim, cas = rep.errors["simulation"], rep.errors["cascade"]
        assert 0 < cas.relative < 20 * EPS32, (name, cas.relative)
        assert sim.reset_mismatches == 0 and cas.reset_mismatches == 0
        if name.startswith("cloc"):
            assert rep.badly_conditioned and rep.better == "cascade"
            assert sim.cancellation > CANCELLATION_WARNING and cas.cancellation < 1.5
            assert sim.max_abs >= 2.5 * cas.max_abs, (name, sim.max_abs, cas.max_abs)
        else:
            assert not rep.badly_conditioned and sim.relative < 20 * EPS32


# --------------------------------------------------------------------------------------------
# generated text


def test_identifiers_and_literals():
    assert identifier("CLOC-PI 1") == "cloc_pi_1"
    assert identifier("CgLp-PID (GFORE)") == "cglp_pid_gfore"
    assert identifier("2 fast */ ctrl") == "c_2_fast_ctrl"
    assert identifier("***") == "controller"
    with pytest.raises(SpecError, match="at most 40"):
        identifier("x" * 41)
    rng = np.random.default_rng(0)
    values = np.concatenate([rng.standard_normal(200) * 10.0 ** rng.integers(-30, 30, 200),
                             [0.0, -0.0, 1.0, 1e-300, 5e-324, 3.4028234663852886e38]])
    for v in values:
        assert float(literal(v, "double")) == v
        assert np.float32(float(literal(v, "single"))) == np.float32(v)
    assert literal(1.7976931348623157e308, "double") == "1.7976931348623157e+308"
    with pytest.raises(AnalysisError, match="single-precision range"):
        literal(1e39, "single")


def test_json_holds_the_realisation_exactly(paper, experiments):
    dc = _realise(paper, experiments, "cloc_pi_2", "tustin")
    data = json.loads(json.dumps(json_data(dc)))
    assert np.array_equal(np.array(data["A_d"]), dc.phi)
    assert np.array_equal(np.array(data["reset"]["A_R_d"]), dc.reset_matrix)
    assert data["D_d"] == dc.d and data["sample_time_s"] == 1e-4
    assert data["reset"]["has_reset"] and data["saturation"] is None
    single = json.loads(json.dumps(json_data(dc, "single")))
    assert np.array_equal(np.array(single["B_d"]), dc.gam.astype(np.float32).astype(float))
    assert np.array_equal(np.array(data["continuous"]["a_r"]), paper["cloc_pi_2"].compile().a_r)


def test_matlab_file_holds_the_realisation_exactly(paper, experiments):
    """No MATLAB here: the file's numbers are read back and its structure checked."""
    dc = dataclasses.replace(_realise(paper, experiments, "cglp_pi", "zoh"),
                             saturation=(-10.0, 10.0))
    fname, text = matlab_code(dc)
    assert fname == "cglp_pi_gsore_step.m"
    assert text.startswith("function [u, state] = cglp_pi_gsore_step(state, e, u_ff)")

    def numbers(key):
        body = re.search(rf"^{key} = \[(.*?)\];", text, re.S | re.M).group(1)
        return np.array([float(t) for t in re.split(r"[\s;.]{2,}|[\s;]+", body.replace(
            "...", " ")) if t])

    assert np.array_equal(numbers("PHI"), dc.phi.ravel())
    assert np.array_equal(numbers("R_E"), dc.reset_e)
    assert "u = min(max(v, U_MIN), U_MAX);" in text
    _, single = matlab_code(dc, "single")
    assert "PHI = single([" in single and "e = single(e);" in single


# --------------------------------------------------------------------------------------------
# the compiled C


@needs_cc
@pytest.mark.parametrize("method", ["tustin", "zoh"])
@pytest.mark.parametrize("name", NAMES)
def test_c_double_equals_kernel_bit_for_bit(paper, experiments, name, method):
    """The paper's controllers at 10 kHz: compiled C (-std=c99 -Wall -Wextra -pedantic, no
    diagnostics) equals the kernel's command on Table II reference 3 bit for bit, resets
    included (the ZOH CLOC-PI loops diverge after 33-36 ms: compared up to there)."""
    dc = _realise(paper, experiments, name, method)
    runs = _runs(paper, experiments, name, method)
    v = verify(dc, c_code(dc), runs, compiler=CC)
    assert v.diagnostics == ""
    assert v.passed and v.checks[0].against == "kernel"
    assert v.resets == runs[0].reset.sum() and (v.resets > 100) == (name != "pid")
    assert v.max_abs_vs_kernel == 0.0


@needs_cc
def test_c_double_noisy_run_and_other_flags(paper, experiments):
    """The steady-state run (sensor noise: a reset every other sample) at -O0 and at
    -O3 -march=native (FMA instructions available, contraction still off)."""
    dc = _realise(paper, experiments, "cloc_pi_1", "tustin")
    runs = _runs(paper, experiments, "cloc_pi_1", "tustin", ("steady",))
    code = c_code(dc)
    for opt, extra in (("-O0", ()), ("-O3", ("-march=native",))):
        v = verify(dc, code, runs, compile_c(code, CC, opt, extra))
        assert v.passed and v.resets > 9000 and v.diagnostics == ""


@needs_cc
@pytest.mark.parametrize("name", NAMES)
def test_c_single_within_printed_bound(paper, experiments, name):
    """float C equals the float32 replay bit for bit, so its error against the double kernel is
    the bound `cloc export --precision single` prints (measured here on the Table II runs)."""
    refs = ("1", "2", "3", "steady")
    dc = _realise(paper, experiments, name, "tustin")
    runs = _runs(paper, experiments, name, "tustin", refs)
    bound = precision_error(dc, runs, "single")
    code = c_code(dc, "single")
    assert "float x[" in code.header and "double" not in code.source.split("*/", 1)[1]
    v = verify(dc, code, runs, compiler=CC)
    assert v.passed and v.diagnostics == "" and v.checks[0].against == "replay"
    assert 0 < v.max_abs_vs_kernel <= bound.max_abs
    for check, err in zip(v.checks, bound.runs, strict=True):
        assert check.max_abs_vs_kernel == err.max_abs


def _state_type(n, real, clipped=False):
    fields = ([("x", real * n)] if n else []) + [
        ("e_prev", real), ("u", real), ("faults", ctypes.c_ulong), ("reset", ctypes.c_int)] + (
        [("clipped", ctypes.c_int)] if clipped else [])
    return type("State", (ctypes.Structure,), {"_fields_": fields})


@needs_cc
def test_c_api_init_reset_step(paper, experiments):
    """The public functions through ctypes: reset_state is x <- R x + r_e e, step(s, e) is
    step_ff(s, e, 0), init returns to rest."""
    dc = _realise(paper, experiments, "cloc_pi_1", "tustin")
    lib = compile_c(c_code(dc), CC).library
    State = _state_type(dc.n_states, ctypes.c_double)
    assert lib.Cloc_verify_state_size() == ctypes.sizeof(State)
    for fn in ("cloc_pi_1_step", "cloc_pi_1_step_ff"):
        getattr(lib, fn).restype = ctypes.c_double
    s, t = State(), State()
    lib.cloc_pi_1_init(ctypes.byref(s))
    lib.cloc_pi_1_init(ctypes.byref(t))
    for k in range(30):
        e = 1e-6 * np.cos(0.3 * k)
        a = lib.cloc_pi_1_step(ctypes.byref(s), ctypes.c_double(e))
        b = lib.cloc_pi_1_step_ff(ctypes.byref(t), ctypes.c_double(e), ctypes.c_double(0.0))
        assert a == b and s.reset == t.reset
    x = np.array(s.x[:])
    lib.cloc_pi_1_reset_state(ctypes.byref(s), ctypes.c_double(2e-6))
    expected = dc.reset_matrix @ x + dc.reset_e * 2e-6
    assert np.allclose(np.array(s.x[:]), expected, rtol=1e-12, atol=0)
    lib.cloc_pi_1_init(ctypes.byref(s))
    assert list(s.x) == [0.0] * 8 and s.e_prev == 0.0 and s.reset == 0 and s.faults == 0


@needs_cc
def test_c_edge_cases(paper, experiments):
    """A gain-only controller (no state arrays), a name that would end a C comment, and
    saturation that clips: all compile cleanly and match the kernel bit for bit."""
    exp = experiments["tustin"]
    gain = ResetSystem(np.zeros((0, 0)), [], [], 1e4, [])
    dc = discrete_controller(gain, 1e-4, "tustin", None, "2 fast */ gain")
    code = c_code(dc)
    assert "*/ gain" not in code.source and code.prefix == "c_2_fast_gain"
    lib = compile_c(code, CC)
    assert lib.diagnostics == ""
    e = np.array([1e-6, -2e-6, 0.0, 3e-6])
    u, reset = lib.run(e)
    assert np.array_equal(u, 1e4 * e) and not reset.any()

    ctrl = paper["cglp_pid"]
    sat_exp = dataclasses.replace(exp, options=dataclasses.replace(exp.options,
                                                                   saturation=(-0.2, 0.2)))
    runs = record_runs(ctrl.compile(), ctrl.plant, sat_exp, ("step",))
    assert np.any(np.abs(runs[0].u) == 0.2)  # the 3 um step saturates the command
    dc = discrete_controller(ctrl.compile(), 1e-4, "tustin", (-0.2, 0.2), ctrl.name)
    v = verify(dc, c_code(dc), runs, compiler=CC)
    assert v.passed and v.diagnostics == ""


# --------------------------------------------------------------------------------------------
# issue 19.3 / 22.11 / 22.13: anti-windup, blocked resets, non-finite errors (voice-coil stage)

AW_CASES = {"clamping": dict(anti_windup="clamping"),
            "back_calculation": dict(anti_windup="back_calculation", tracking_time=2e-3),
            "blocks_reset": dict(saturation_blocks_reset=True)}


@pytest.fixture(scope="module")
def voicecoil():
    """The voice-coil CLOC-PI on the 3 um step with a 20 mA limit (the step then clips most
    samples) and divergence bounds opened (the stage's nm-scaled state exceeds the spec's
    default bound: issue 19.2, not this one)."""
    from .. import _voicecoil as vc

    exp = load_experiment(vc.EXPERIMENT)
    exp = dataclasses.replace(exp, options=dataclasses.replace(
        exp.options, saturation=(-0.02, 0.02), max_state=1e300, max_error=1.0))
    # the scale-free verdict (simulation/divergence) judges the demand against the range: a
    # 20 mA limit on a loop demanding ~300 A is "diverged" by design; opened here, as the test
    # is about the anti-windup arithmetic, not about the verdict
    exp = dataclasses.replace(exp, divergence=exp.divergence.model_copy(update={
        "error_factor": 1e6, "command_factor": 1e12, "state_factor": 1e300}))
    return load_controller(vc.CLOC_PI), exp


def _aw_experiment(exp, case):
    return dataclasses.replace(exp, options=dataclasses.replace(exp.options, **AW_CASES[case]))


def _aw_controller(ctrl, exp, coordinates="simulation"):
    o = exp.options
    return discrete_controller(ctrl.compile(), exp.sample_time, exp.discretisation,
                               o.saturation, ctrl.name, coordinates, ctrl.gain(), ctrl.source,
                               anti_windup=o.anti_windup, tracking_time=o.tracking_time,
                               blocks_reset=o.saturation_blocks_reset)


@pytest.mark.parametrize("case", list(AW_CASES))
def test_anti_windup_replay_is_the_kernels(voicecoil, case):
    """Every anti-windup mode of the simulation: the replay of the exported realisation is the
    kernel's command and reset decisions bit for bit, and the mode changes the command (so an
    export without it, as before, would differ)."""
    ctrl, base = voicecoil
    exp = _aw_experiment(base, case)
    run = record_runs(ctrl.compile(), ctrl.plant, exp, ("step",))[0]
    plain = record_runs(ctrl.compile(), ctrl.plant, base, ("step",))[0]
    assert run.diverged_at_s is None and np.sum(np.abs(run.u) == 0.02) > 100
    assert not np.array_equal(run.u, plain.u)
    dc = _aw_controller(ctrl, exp)
    assert (dc.anti_windup, dc.blocks_reset) == ((exp.options.anti_windup, case == "blocks_reset"))
    for fn in (replay, replay_reference):
        rep = fn(dc, run.e, run.u_ff)
        assert np.array_equal(_bits(rep.u), _bits(run.u)) and np.array_equal(rep.reset, run.reset)
    assert np.array_equal(_bits(replay(dc, run.e, run.u_ff, "single").u),
                          _bits(replay_reference(dc, run.e, run.u_ff, "single").u))


@needs_cc
@pytest.mark.parametrize("case", list(AW_CASES))
def test_anti_windup_c_is_the_kernels(voicecoil, case):
    """The generated C of each mode against the kernel (verify.csv 'against kernel'), and the
    single-precision C against the single replay; the header names the mode."""
    ctrl, base = voicecoil
    exp = _aw_experiment(base, case)
    runs = record_runs(ctrl.compile(), ctrl.plant, exp, ("step",))
    dc = _aw_controller(ctrl, exp)
    code = c_code(dc)
    v = verify(dc, code, runs, compiler=CC)
    assert v.passed and v.checks[0].against == "kernel", v.failure()
    assert (f"anti-windup: {exp.options.anti_windup.replace('_', '-')}" in code.header
            or case == "blocks_reset")
    if case == "blocks_reset":
        assert "not after a clipped command" in code.header and "!s->clipped" in code.source
    single = c_code(dc, "single")
    assert verify(dc, single, runs, compiler=CC).passed


def test_anti_windup_needs_simulation_coordinates(voicecoil):
    ctrl, base = voicecoil
    exp = _aw_experiment(base, "clamping")
    with pytest.raises(ParameterError, match="simulation coordinates") as err:
        _aw_controller(ctrl, exp, "cascade")
    assert err.value.parameter == "coordinates"
    blocked = _aw_controller(ctrl, _aw_experiment(base, "blocks_reset"), "cascade")
    assert blocked.blocks_reset  # a reset decision: the same in any coordinates


def test_nonfinite_error_holds_state_and_command(paper, experiments):
    """HELPERS.md's rule: a NaN or infinite e leaves the state, e_prev and the command those of
    the previous sample. Checked independently of the step's code: the replay with bad samples
    inserted equals the replay without them, each bad sample repeating the previous command."""
    dc = dataclasses.replace(_realise(paper, experiments, "cglp_pid", "tustin"),
                             saturation=(-0.3, 0.3))
    rng = np.random.default_rng(5)
    clean = 2e-6 * np.sin(np.arange(300) * 0.07) + 2e-7 * rng.standard_normal(300)
    bad_at = [0, 40, 41, 150, 299]
    e = clean.copy()
    for k, v in zip(bad_at, [np.nan, np.inf, -np.inf, np.nan, np.nan], strict=True):
        e = np.insert(e, k, v)
    bad = ~np.isfinite(e)
    for precision in ("double", "single"):
        ref = replay(dc, clean, None, precision)
        for fn in (replay, replay_reference):
            rep = fn(dc, e, None, precision)
            assert rep.faults == len(bad_at) and np.array_equal(rep.fault, bad)
            assert np.array_equal(_bits(rep.u[~bad]), _bits(ref.u))
            assert np.array_equal(rep.reset[~bad], ref.reset) and not rep.reset[bad].any()
            prev = np.concatenate([[0.0], rep.u[:-1]]).astype(rep.u.dtype)
            assert np.array_equal(_bits(rep.u[bad]), _bits(prev[bad]))


@needs_cc
def test_nonfinite_error_c_equals_replay(paper, experiments):
    """The generated C holds like the replay (bit for bit), counts the faults in s->faults, and
    its state after the bad samples is the replay's."""
    dc = _realise(paper, experiments, "cloc_pi_1", "tustin")
    run = _runs(paper, experiments, "cloc_pi_1", "tustin")[0]
    e = run.e[:600].copy()
    e[[3, 100, 101, 400]] = [np.nan, np.inf, -np.inf, np.nan]
    lib = compile_c(c_code(dc), CC)
    u, reset = lib.run(e, run.u_ff[:600])
    rep = replay(dc, e, run.u_ff[:600])
    assert np.array_equal(_bits(u), _bits(rep.u)) and np.array_equal(reset, rep.reset)
    x_c, faults = lib.state_at(e, run.u_ff[:600], 500)
    assert faults == 4
    assert np.array_equal(_bits(x_c), _bits(state_at(dc, e, run.u_ff[:600], 500)))


@needs_cc
def test_failed_verify_names_the_first_sample(paper, experiments):
    """A C that differs (one coefficient changed in its last bit) is refused with the first
    differing sample, both commands and both states."""
    dc = _realise(paper, experiments, "cglp_pid", "tustin")
    runs = _runs(paper, experiments, "cglp_pid", "tustin")
    code = c_code(dc)
    d = literal(dc.d, "double")
    wrong = repr(float(np.nextafter(dc.d, np.inf)))
    assert code.source.count(f"_D = {d};") == 1
    bad = dataclasses.replace(code, source=code.source.replace(f"_D = {d};", f"_D = {wrong};"))
    v = verify(dc, bad, runs, compiler=CC)
    assert not v.passed
    first = v.checks[0].first
    assert first is not None and first.u_c != first.u_target
    text = v.failure()
    for needle in (f"first at sample {first.sample}", repr(first.u_c), repr(first.u_target),
                   "state at the start of the sample"):
        assert needle in text, text
    assert len(first.state_c) == dc.n_states


@needs_cc
def test_no_trigraphs_in_comments(tmp_path):
    """A name ending in ??/ (a trigraph for a backslash: it would splice the comment line) compiles
    under -Wtrigraphs -Werror (the code before: a warning, so -Werror builds broke)."""
    gain = ResetSystem(np.zeros((0, 0)), [], [], 2.0, [])
    dc = discrete_controller(gain, 1e-4, "tustin", None, "stage ??= x ??/")
    code = c_code(dc)
    assert "??" not in code.header + code.source
    lib = compile_c(code, CC, extra_flags=("-Wtrigraphs", "-Werror"))
    assert lib.diagnostics == ""


@needs_cc
def test_controller_named_like_the_driver(paper, experiments):
    """Identifiers and files of the verification driver cannot collide with a controller's."""
    dc = dataclasses.replace(_realise(paper, experiments, "pid", "tustin"),
                             name="cloc verify driver")
    runs = _runs(paper, experiments, "pid", "tustin")
    for name in ("cloc verify driver", "cloc verify", "Cloc verify drive"):
        v = verify(dataclasses.replace(dc, name=name), c_code(dataclasses.replace(dc, name=name)),
                   runs, compiler=CC)
        assert v.passed, v.failure()


def test_stale_build_folders_removed(tmp_path):
    """Build folders of a dead process (this host) go after a minute; a live process's and
    another host's young folder stay."""
    import os
    import subprocess
    import time

    from cloc_cli.io.artifacts import _HOST
    from cloc_cli.io.export.verify import remove_stale_builds

    dead = subprocess.Popen(["true"])
    dead.wait()
    paths = {tag: tmp_path / f"cloc-export-{host}-{pid}-abcd1234"
             for tag, host, pid in (("dead", _HOST, dead.pid), ("live", _HOST, os.getpid()),
                                    ("other", "ffffff", dead.pid))}
    for p in paths.values():
        (p / "sub").mkdir(parents=True)
        (p / "sub" / "x.o").write_bytes(b"0")
    old = time.time() - 120
    for p in paths.values():
        os.utime(p, (old, old))
    assert remove_stale_builds(tmp_path) == [paths["dead"]]
    assert not paths["dead"].exists() and paths["live"].exists() and paths["other"].exists()
    assert remove_stale_builds(tmp_path, now=time.time() + 2 * 86400) == [paths["other"]]


@needs_cc
def test_killed_compile_leaves_nothing_for_long(tmp_path):
    """--verify killed (SIGKILL) while compiling leaves its build folder; the next build
    removes it (issue 22.2)."""
    import os
    import signal
    import subprocess
    import sys
    import time

    from cloc_cli.io.export.verify import remove_stale_builds

    slow = tmp_path / "slowcc"
    slow.write_text("#!/bin/sh\nsleep 60\n")
    slow.chmod(0o755)
    env = dict(os.environ, TMPDIR=str(tmp_path))
    script = ("import numpy as np\nfrom cloc_cli.model.system import ResetSystem\n"
              "from cloc_cli.simulation.realisation import discrete_controller\n"
              "from cloc_cli.io.export.c import c_code\n"
              "from cloc_cli.io.export.verify import compile_c\n"
              "g = ResetSystem(np.zeros((0, 0)), [], [], 2.0, [])\n"
              f"compile_c(c_code(discrete_controller(g, 1e-4)), {str(slow)!r})\n")
    proc = subprocess.Popen([sys.executable, "-c", script], env=env)
    try:
        deadline = time.time() + 60
        while not list(tmp_path.glob("cloc-export-*")) and time.time() < deadline:
            time.sleep(0.1)
        left = list(tmp_path.glob("cloc-export-*"))
        assert len(left) == 1
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    assert left[0].exists()  # killed: nothing could clean up
    assert remove_stale_builds(tmp_path, now=time.time() + 61) == left
    assert not left[0].exists()


@needs_cc
@pytest.mark.parametrize("case", ["clamping", "back_calculation"])
def test_anti_windup_c_is_warning_free(voicecoil, case):
    """The new branches (hold, anti-windup, blocked resets) compile under -Wconversion -Werror in
    both precisions."""
    ctrl, base = voicecoil
    exp = _aw_experiment(_aw_experiment(base, case), "blocks_reset")
    dc = _aw_controller(ctrl, exp)
    for precision in ("double", "single"):
        lib = compile_c(c_code(dc, precision), CC, extra_flags=("-Wconversion", "-Werror"))
        assert lib.diagnostics == ""
