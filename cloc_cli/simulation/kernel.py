"""The numba kernel of the sampled-data reset loop (the hot loop of :mod:`cloc_cli.simulation`).

One call runs the whole record. Per sample ``k`` (sample time ``T``), in this order (the order
an exported controller step must follow to reproduce these results bit for bit):

1. true position ``y = C_p x_p`` (summed over the plant states in index order); encoder
   ``y_q = q floor(y / q + 1/2)`` in floating point (``q = 0``: no quantisation); measured
   ``y_m = y_q + n[k]``;
2. controller error ``e = r[k] - y_m``; a reset ``x_c <- R x_c + r_e e`` (``A_R`` in the
   discretisation's coordinates) when ``e = 0`` or ``e`` has the opposite sign of the previous
   sample's error, except, with ``block_reset``, when the command of sample ``k - 1`` was
   clipped by the saturation. **A non-finite ``e``** (a NaN or infinite measurement) makes the
   controller hold: no reset, its state, its feedback command and its applied command stay those
   of the previous sample (0 before the first), the sign memory (``e`` of the last finite sample)
   and the clipped flag are kept, the plant still advances under the held command, and the
   count of such samples is returned (``nonfinite_inputs``; steps 3 and 5 are skipped);
3. demanded command ``v = D_c e + C_c x_c + u_ff[k]`` (``D_c e`` first, then the states in
   index order, then the feedforward); applied command ``u = min(max(v, u_min), u_max)`` with
   saturation, else ``u = v``;
4. divergence check on ``|r[k] - y_q|`` and the feedback command ``v - u_ff[k]`` (then, after
   the update, on the weighted norm ``sqrt(sum_i (w_i x_i)^2)`` of the state ``[x_c; x_p]``,
   summed over the controller states, then the plant states; ``w = 1``: the Euclidean norm);
5. controller update ``x_c' = Phi_c x_c + Gamma_c e`` (``Gamma_c e`` first, then the columns of
   ``Phi_c`` in index order); then, only when ``u != v``, anti-windup on the integrator states
   ``i`` (``aw_index``), each with its gain ``a_i`` (``aw_gain``):

   * clamping (``aw_mode = 1``, ``a_i = g_i``, the integrator's static gain to the command):
     ``x_c'[i] <- x_c[i]`` when ``(x_c'[i] - x_c[i]) * a_i * (v - u) > 0``, i.e. when this
     sample's increment would drive the command further beyond the limit;
   * back-calculation (``aw_mode = 2``, ``a_i = T / (T_t g_i)``):
     ``x_c'[i] <- x_c'[i] + a_i * (u - v)``;

6. plant update with the applied command delayed by ``n + f`` samples (integer ``n``
   = ``delay``, fraction ``0 < f < 1`` when ``fractional``):
   ``x_p <- Gamma_a u[k - n] (+ Gamma_b u[k - n - 1]) (+ Gamma_d d[k]) + Phi_p x_p`` (commands
   before ``k = 0`` are 0): over ``[kT, kT + fT)`` the plant still sees ``u[k - n - 1]``, then
   ``u[k - n]``; a disturbance ``d`` at the plant input acts at once (``Gamma_d`` the plain
   ZOH input vector).

:func:`cloc_cli.simulation.loop.reference_step` is the same step in plain Python (for tests).
"""

from __future__ import annotations

import contextlib
import functools

import numpy as np
from numba import njit

#: anti-windup modes of :func:`run_loop`
AW_NONE, AW_CLAMPING, AW_BACK_CALCULATION = 0, 1, 2


@njit(cache=True)
def run_loop(phi_p, gam_p, gam_p_prev, c_p, phi_c, gam_c, c_c, d_c, has_reset, reset_t,
             reset_e, r, u_ff, noise, q, delay, fractional, saturate, u_min, u_max, aw_mode,
             aw_index, aw_gain, block_reset, max_error, max_command, max_state, state_w,
             has_dist, gam_d, dist,
             y_out, ym_out, e_out, u_out, v_out, reset_out, info_out):  # pragma: no cover
    """Simulate ``K = r.size`` samples; write outputs in place.

    Parameters
    ----------
    phi_p : (n_p, n_p); gam_p, gam_p_prev, c_p : (n_p,)
        Exact ZOH discretisation of the plant with its input delay (position in m):
        ``gam_p`` weighs ``u[k - delay]``, ``gam_p_prev`` weighs ``u[k - delay - 1]`` (used only
        when ``fractional``).
    phi_c : (n_c, n_c), gam_c : (n_c,), c_c : (n_c,), d_c : float
        Discretised base linear system of the controller (Tustin or ZOH).
    has_reset : bool
        False for a controller without reset states (zero crossings then do nothing).
    reset_t : (n_c, n_c); reset_e : (n_c,)
        The reset ``x_c <- R x_c + reset_e e`` with ``reset_t = R.T`` (C-contiguous).
    r, u_ff, noise : (K,)
        Reference (m), feedforward command, additive sensor noise (m).
    q : float
        Encoder resolution (m); 0 disables quantisation.
    delay : int
        Whole samples of command delay (>= 0).
    fractional : bool
        A fractional part of a sample of delay (``gam_p_prev`` is used).
    saturate : bool; u_min, u_max : float
        Optional command saturation.
    aw_mode : int
        :data:`AW_NONE`, :data:`AW_CLAMPING` or :data:`AW_BACK_CALCULATION`.
    aw_index : (m,) int64; aw_gain : (m,) float
        Integrator states and their anti-windup gains (see the module docstring).
    block_reset : bool
        No reset at a sample that follows a clipped command.
    max_error, max_command, max_state : float
        Divergence bounds on ``|r - y_q|`` (m), the feedback command and the weighted state
        norm.
    state_w : (n_c + n_p,)
        Weights of the state norm (controller states first); ones give ``||[x_c; x_p]||_2``.
    has_dist : bool; gam_d : (n_p,); dist : (K,)
        A disturbance ``dist[k]`` at the plant input, held over the sample without delay
        (``x_p += gam_d dist[k]`` after the command's terms, before ``Phi_p x_p``).
    y_out, ym_out, e_out, u_out, v_out : (K,) float arrays; reset_out : (K,) uint8 array
        Outputs: true position, measured position, error ``r - y_q``, applied command,
        demanded command, reset flag.
    info_out : (3,) float array
        Written: which bound was exceeded (0 none, 1 error, 2 command, 3 state), the value that
        exceeded it (``|r - y_q|``, ``|v - u_ff|`` or the weighted state norm) and the number of
        samples whose controller input was not finite.

    Returns
    -------
    int
        ``-1`` if the run completed, else the sample index at which a bound was exceeded
        (outputs are valid up to and including it).
    """
    n_p = phi_p.shape[0]
    n_c = phi_c.shape[0]
    n_aw = aw_index.size
    phi_p_t = np.ascontiguousarray(phi_p.T)
    phi_c_t = np.ascontiguousarray(phi_c.T)
    max_state_sq = max_state * max_state
    xp = np.zeros(n_p)
    xc = np.zeros(n_c)
    xp_new = np.zeros(n_p)
    xc_new = np.zeros(n_c)
    hist_len = delay + 2  # applied commands u[k], ..., u[k - delay - 1]
    hist = np.zeros(hist_len)
    pos = 0
    u_prev = 0.0
    e_prev = 0.0
    clipped_prev = False
    u_hold = 0.0  # applied, demanded and feedback command of the last sample (held on faults)
    v_hold = 0.0
    fb_hold = 0.0
    nonfinite = 0
    info_out[0] = 0.0
    info_out[1] = 0.0
    info_out[2] = 0.0
    for k in range(r.size):
        y = 0.0
        for i in range(n_p):
            y += c_p[i] * xp[i]
        # np.floor stays a float: math.floor returns an int64 here, which overflows (and flips
        # sign) once |y / q| passes 2**63
        yq = q * np.floor(y / q + 0.5) if q > 0.0 else y
        ym = yq + noise[k]
        e = r[k] - ym
        fault = not (e - e == 0.0)  # NaN or inf: the controller holds (module docstring)
        if fault:
            nonfinite += 1
            reset = False
            u_fb = fb_hold
            v = v_hold
            u = u_hold
            clipped = clipped_prev
        else:
            reset = has_reset and (e == 0.0 or e * e_prev < 0.0)
            if reset and block_reset and clipped_prev:
                reset = False
            if reset:
                for i in range(n_c):
                    xc_new[i] = reset_e[i] * e
                for j in range(n_c):
                    xj = xc[j]
                    for i in range(n_c):
                        xc_new[i] += reset_t[j, i] * xj
                for i in range(n_c):
                    xc[i] = xc_new[i]
            u_fb = d_c * e
            for i in range(n_c):
                u_fb += c_c[i] * xc[i]
            v = u_fb + u_ff[k]
            u = v
            if saturate:
                u = min(max(v, u_min), u_max)
            clipped = u != v
        y_out[k] = y
        ym_out[k] = ym
        e_out[k] = r[k] - yq
        u_out[k] = u
        v_out[k] = v
        reset_out[k] = 1 if reset else 0
        if not abs(r[k] - yq) <= max_error:
            info_out[0] = 1.0
            info_out[1] = abs(r[k] - yq)
            info_out[2] = nonfinite
            return k
        if not abs(u_fb) <= max_command:
            info_out[0] = 2.0
            info_out[1] = abs(u_fb)
            info_out[2] = nonfinite
            return k
        # column-oriented products (phi_*_t are transposed, C-contiguous): the inner loops run
        # over independent accumulators and vectorise without reassociating sums. Written out
        # three times (reset, controller, plant) on purpose: a shared njit helper measured 2x
        # slower (6.4-7.5 vs 12-16 M steps/s on bench_simulate)
        if fault:
            for i in range(n_c):
                xc_new[i] = xc[i]
        else:
            for i in range(n_c):
                xc_new[i] = gam_c[i] * e
            for j in range(n_c):
                xj = xc[j]
                for i in range(n_c):
                    xc_new[i] += phi_c_t[j, i] * xj
            if clipped and aw_mode != 0:
                for m in range(n_aw):
                    i = aw_index[m]
                    if aw_mode == 1:
                        if (xc_new[i] - xc[i]) * aw_gain[m] * (v - u) > 0.0:
                            xc_new[i] = xc[i]
                    else:
                        xc_new[i] += aw_gain[m] * (u - v)
        # the applied command the plant sees: u[k - delay] (and u[k - delay - 1] with a
        # fractional delay); the common cases without the ring buffer, the others with a
        # ring index advanced by one per sample (no integer division in the loop)
        u_b = 0.0
        if delay == 0:
            u_a = u
            if fractional:
                u_b = u_prev
                u_prev = u
        elif delay == 1 and not fractional:
            u_a = u_prev
            u_prev = u
        else:
            # hist holds u[k - hist_len + 1 .. k]; slot ``pos`` receives u[k]
            hist[pos] = u
            ia = pos - delay
            if ia < 0:
                ia += hist_len
            u_a = hist[ia] if k >= delay else 0.0
            if fractional:
                ib = ia - 1
                if ib < 0:
                    ib += hist_len
                u_b = hist[ib] if k >= delay + 1 else 0.0
            pos += 1
            if pos == hist_len:
                pos = 0
        for i in range(n_p):
            xp_new[i] = gam_p[i] * u_a
        if fractional:
            for i in range(n_p):
                xp_new[i] += gam_p_prev[i] * u_b
        if has_dist:
            dk = dist[k]
            for i in range(n_p):
                xp_new[i] += gam_d[i] * dk
        for j in range(n_p):
            xj = xp[j]
            for i in range(n_p):
                xp_new[i] += phi_p_t[j, i] * xj
        worst = 0.0  # weighted ||x||^2: no branch per state; NaN and inf propagate
        for i in range(n_c):
            xc[i] = xc_new[i]
            wx = state_w[i] * xc[i]
            worst += wx * wx
        for i in range(n_p):
            xp[i] = xp_new[i]
            wx = state_w[n_c + i] * xp[i]
            worst += wx * wx
        if not worst <= max_state_sq:  # False for NaN or inf
            info_out[0] = 3.0
            info_out[1] = np.sqrt(worst)
            info_out[2] = nonfinite
            return k
        if not fault:
            e_prev = e
            clipped_prev = clipped
            fb_hold = u_fb
            v_hold = v
            u_hold = u
    info_out[2] = nonfinite
    return -1


# --- specialised kernels ------------------------------------------------------------------------
#
# :func:`run_loop` takes every size and flag at run time: its state lives in small heap arrays,
# its products are loops of unknown length, and every sample pays for the generality. The
# kernels below are :func:`run_loop` written out for one controller size ``n_c``, plant size
# ``n_p``, whole delay and fractional flag: every state is a local scalar (registers), every sum
# is written out term by term IN THE SAME ORDER as :func:`run_loop` (so the results are equal
# bit for bit: no operation is reassociated, contracted or reordered), and the ring buffer of
# delayed commands becomes a shift register of scalars. The remaining flags (saturation,
# anti-windup, blocked resets, quantisation, disturbance, state weights, non-finite inputs) stay
# run-time branches: they are loop-invariant and predicted, and keeping them out of the key keeps
# the number of compiled variants small. LLVM's SLP vectoriser (off by default in numba) is
# switched on while these kernels compile: it packs the independent sums of the controller update
# into SIMD operations without changing them (each lane is the same scalar operation sequence).
# tests/simulation/test_kernel_variants.py checks every variant against :func:`run_loop`.

#: largest controller / plant order and whole delay that get a specialised kernel
MAX_SPECIALISED_STATES = 12
MAX_SPECIALISED_DELAY = 4
#: shortest run that gets one. Not a one-run break-even: bench_simulate measures (CLOC-PI 2,
#: 2026-12-18, 2-core machine at load 5) a cold-cache compile of 3.8 s CPU against 35 ns saved
#: per sample (generic 73 ns, variant 37 ns), i.e. 107 M samples to repay one compile; numba's
#: disk cache keeps the variant, so every later run saves from its first sample. The threshold
#: is a policy: runs that a user repeats at scale (the paper's scans: 1.8 M samples per run, 4
#: runs per loop, campaigns of thousands) take the variant; short runs (steps, the 2 s
#: reference runs at 10 kHz, tests) never pay a compile for a saving of milliseconds
MIN_SPECIALISED_SAMPLES = 100_000


def specialised_source(n_c: int, n_p: int, delay: int, fractional: bool, extras: bool = True
                       ) -> tuple[str, str]:
    """Python source of :func:`run_loop` specialised for these sizes; returns ``(name, source)``.

    The function takes :func:`run_loop`'s arguments (``delay`` and ``fractional`` are ignored:
    they are fixed). Without ``extras`` it also ignores ``has_dist``, ``aw_mode`` and
    ``block_reset``: it is the kernel of runs without a disturbance, anti-windup or blocked
    resets (:func:`select_kernel` chooses it only then). Module docstring: the order of
    operations; every expression below follows it term by term.
    """
    name = f"run_loop_c{n_c}_p{n_p}_d{delay}_f{int(bool(fractional))}_x{int(bool(extras))}"
    lines = [f"def {name}(phi_p, gam_p, gam_p_prev, c_p, phi_c, gam_c, c_c, d_c, has_reset,",
             "        reset_t, reset_e, r, u_ff, noise, q, delay, fractional, saturate, u_min,",
             "        u_max, aw_mode, aw_index, aw_gain, block_reset, max_error, max_command,",
             "        max_state, state_w, has_dist, gam_d, dist, y_out, ym_out, e_out, u_out,",
             "        v_out, reset_out, info_out):"]

    def put(text: str, depth: int = 1) -> None:
        lines.append("    " * depth + text)

    C, P = range(n_c), range(n_p)
    hist = delay + (1 if fractional else 0)  # u[k-1], ..., u[k-hist] in s1..s{hist}
    # the matrices as scalars: pc{j}_{i} = Phi_c[i, j] (run_loop's phi_c_t[j, i]), and so on
    for i in P:
        put(f"cp{i} = c_p[{i}]; gp{i} = gam_p[{i}]; gd{i} = gam_d[{i}]")
        if fractional:
            put(f"gb{i} = gam_p_prev[{i}]")
        for j in P:
            put(f"pp{j}_{i} = phi_p[{i}, {j}]")
    for i in C:
        put(f"gc{i} = gam_c[{i}]; cc{i} = c_c[{i}]; re{i} = reset_e[{i}]")
        for j in C:
            put(f"pc{j}_{i} = phi_c[{i}, {j}]; rt{j}_{i} = reset_t[{j}, {i}]")
    for i in range(n_c + n_p):
        put(f"w{i} = state_w[{i}]")
    put(f"xa = np.zeros({max(n_c, 1)}); xb = np.zeros({max(n_c, 1)})  # anti-windup scratch")
    put("n_aw = aw_index.size")
    put("max_state_sq = max_state * max_state")
    for i in P:
        put(f"xp{i} = 0.0")
    for i in C:
        put(f"xc{i} = 0.0")
    for j in range(1, hist + 1):
        put(f"s{j} = 0.0")
    put("e_prev = 0.0; clipped_prev = False; u_hold = 0.0; v_hold = 0.0; fb_hold = 0.0")
    put("nonfinite = 0")
    put("info_out[0] = 0.0; info_out[1] = 0.0; info_out[2] = 0.0")
    put("for k in range(r.size):")
    # 1. position, encoder, measurement, error
    put("y = 0.0", 2)
    for i in P:
        put(f"y += cp{i} * xp{i}", 2)
    put("yq = q * np.floor(y / q + 0.5) if q > 0.0 else y", 2)
    put("ym = yq + noise[k]", 2)
    put("e = r[k] - ym", 2)
    put("fault = not (e - e == 0.0)", 2)
    put("if fault:", 2)
    put("nonfinite += 1", 3)
    put("reset = False; u_fb = fb_hold; v = v_hold; u = u_hold; clipped = clipped_prev", 3)
    put("else:", 2)
    # 2. reset (Python's + is left-associative: the terms add in run_loop's order)
    put("reset = has_reset and (e == 0.0 or e * e_prev < 0.0)", 3)
    if extras:
        put("if reset and block_reset and clipped_prev:", 3)
        put("reset = False", 4)
    if n_c:
        put("if reset:", 3)
        for i in C:
            put(f"n{i} = re{i} * e" + "".join(f" + rt{j}_{i} * xc{j}" for j in C), 4)
        for i in C:
            put(f"xc{i} = n{i}", 4)
    # 3. command and saturation
    put("u_fb = d_c * e" + "".join(f" + cc{i} * xc{i}" for i in C), 3)
    put("v = u_fb + u_ff[k]", 3)
    put("u = v", 3)
    put("if saturate:", 3)
    put("u = min(max(v, u_min), u_max)", 4)
    put("clipped = u != v", 3)
    put("y_out[k] = y; ym_out[k] = ym; e_out[k] = r[k] - yq; u_out[k] = u; v_out[k] = v", 2)
    put("reset_out[k] = 1 if reset else 0", 2)
    # 4. divergence on the error and the command
    put("if not abs(r[k] - yq) <= max_error:", 2)
    put("info_out[0] = 1.0; info_out[1] = abs(r[k] - yq); info_out[2] = nonfinite", 3)
    put("return k", 3)
    put("if not abs(u_fb) <= max_command:", 2)
    put("info_out[0] = 2.0; info_out[1] = abs(u_fb); info_out[2] = nonfinite", 3)
    put("return k", 3)
    # 5. controller update and anti-windup (through the scratch arrays: indices are run-time)
    if n_c:
        put("if fault:", 2)
        for i in C:
            put(f"m{i} = xc{i}", 3)
        put("else:", 2)
        for i in C:
            put(f"m{i} = gc{i} * e" + "".join(f" + pc{j}_{i} * xc{j}" for j in C), 3)
        if extras:
            put("if clipped and aw_mode != 0:", 3)
            for i in C:
                put(f"xa[{i}] = m{i}; xb[{i}] = xc{i}", 4)
            put("for m in range(n_aw):", 4)
            put("i = aw_index[m]", 5)
            put("if aw_mode == 1:", 5)
            put("if (xa[i] - xb[i]) * aw_gain[m] * (v - u) > 0.0:", 6)
            put("xa[i] = xb[i]", 7)
            put("else:", 5)
            put("xa[i] += aw_gain[m] * (u - v)", 6)
            for i in C:
                put(f"m{i} = xa[{i}]", 4)
    # 6. plant update with the delayed command(s)
    put("u_a = u" if delay == 0 else f"u_a = s{delay}", 2)
    if fractional:
        put(f"u_b = s{delay + 1}", 2)
    for j in range(hist, 1, -1):
        put(f"s{j} = s{j - 1}", 2)
    if hist:
        put("s1 = u", 2)
    for disturbed in (True, False) if extras else (False,):
        depth = 3 if extras else 2
        if extras:
            put("if has_dist:" if disturbed else "else:", 2)
        if disturbed:
            put("dk = dist[k]", 3)
        for i in P:
            terms = f"gp{i} * u_a" + (f" + gb{i} * u_b" if fractional else "")
            terms += (f" + gd{i} * dk" if disturbed else "")
            put(f"o{i} = {terms}" + "".join(f" + pp{j}_{i} * xp{j}" for j in P), depth)
    for i in C:
        put(f"xc{i} = m{i}", 2)
    for i in P:
        put(f"xp{i} = o{i}", 2)
    # state divergence: weighted squares, controller states first
    states = [f"xc{i}" for i in C] + [f"xp{i}" for i in P]
    for i, x in enumerate(states):
        put(f"wx{i} = w{i} * {x}", 2)
    put("worst = 0.0" + "".join(f" + wx{i} * wx{i}" for i in range(len(states))), 2)
    put("if not worst <= max_state_sq:", 2)
    put("info_out[0] = 3.0; info_out[1] = np.sqrt(worst); info_out[2] = nonfinite", 3)
    put("return k", 3)
    put("if not fault:", 2)
    put("e_prev = e; clipped_prev = clipped; fb_hold = u_fb; v_hold = v; u_hold = u", 3)
    put("info_out[2] = nonfinite")
    put("return -1")
    return name, "\n".join(lines) + "\n"


@contextlib.contextmanager
def _slp_vectorised():
    """Compile with LLVM's SLP vectoriser on (numba's global switch, restored after; held under
    numba's compiler lock so that no other compilation sees it)."""
    from numba.core import config
    from numba.core.compiler_lock import global_compiler_lock

    with global_compiler_lock:
        old = config.SLP_VECTORIZE
        config.SLP_VECTORIZE = 1
        try:
            yield
        finally:
            config.SLP_VECTORIZE = old


@functools.cache
def specialised_kernel(n_c: int, n_p: int, delay: int, fractional: bool, extras: bool = True):
    """The kernel of :func:`specialised_source` (compiled on first call, cached on disk like
    :func:`run_loop`: the source is attributed to this file, whose stamp numba checks, and each
    variant has its own name): a function taking :func:`run_loop`'s arguments (positional).
    Each new signature of its arguments is compiled (or loaded from the disk cache) with LLVM's
    SLP vectoriser on, through numba's public ``Dispatcher.compile``."""
    import numba

    name, src = specialised_source(n_c, n_p, delay, fractional, extras)
    namespace = {"np": np, "__name__": __name__}
    exec(compile(src, __file__, "exec"), namespace)  # noqa: S102 - our own generated source
    disp = njit(cache=True)(namespace[name])

    compiled: set = set()

    def kernel(*args):
        sig = tuple(numba.typeof(a) for a in args)  # ~20 us; one call per simulation
        if sig not in compiled:
            with _slp_vectorised():  # load from the disk cache or compile, with SLP on
                disp.compile(sig)
            compiled.add(sig)
        return disp(*args)

    kernel.__name__ = kernel.__qualname__ = name
    kernel.dispatcher = disp
    return kernel


def select_kernel(n_c: int, n_p: int, delay: int, fractional: bool, extras: bool = True,
                  samples: int | None = None):
    """The kernel for these sizes: a specialised one when small enough, else :func:`run_loop`.
    Both take :func:`run_loop`'s arguments and give the same results bit for bit.

    ``extras``: the run has a disturbance (``has_dist``), anti-windup (``aw_mode`` and a
    non-empty ``aw_index``) or blocked resets (``block_reset``); without them the kernel
    leaves those branches out (:func:`kernel_extras` says which a run needs). ``samples``: the
    run's length; below :data:`MIN_SPECIALISED_SAMPLES` the generic kernel (None: any length)."""
    if (max(n_c, n_p) > MAX_SPECIALISED_STATES or delay > MAX_SPECIALISED_DELAY
            or (samples is not None and samples < MIN_SPECIALISED_SAMPLES)):
        return run_loop
    return specialised_kernel(int(n_c), int(n_p), int(delay), bool(fractional), bool(extras))


def kernel_extras(has_dist: bool, aw_mode: int, aw_index, block_reset: bool) -> bool:
    """Whether a run needs the kernel with the disturbance, anti-windup and blocked-reset
    branches (``extras`` of :func:`select_kernel`), from :func:`run_loop`'s arguments."""
    return bool(has_dist) or (int(aw_mode) != 0 and len(aw_index) > 0) or bool(block_reset)
