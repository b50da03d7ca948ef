"""A MATLAB function file with the step of a
:class:`~cloc_cli.simulation.realisation.DiscreteController`.

``<prefix>_step.m``: ``state = <prefix>_step()`` is the state at rest, ``[u, state] =
<prefix>_step(state, e)`` one sample, ``[u, state] = <prefix>_step(state, e, u_ff)`` with a
feedforward added before the saturation. The sums are written as scalar loops in the kernel's
order (the same operations as the C code); MATLAB does not promise IEEE evaluation order for
matrix products, which is why they are not used.
"""

from __future__ import annotations

from .common import Provenance, check_precision, identifier, literal


def _mat(M, precision: str) -> str:
    if M.size == 0:
        return f"zeros({M.shape[0]}, {M.shape[1] if M.ndim > 1 else 1})"
    rows = [" ".join(literal(v, precision) for v in row) for row in M]
    return "[" + "; ...\n     ".join(rows) + "]"


def _vec(v, precision: str) -> str:
    if v.size == 0:
        return "zeros(0, 1)"
    return "[" + "; ".join(literal(x, precision) for x in v) + "]"


def matlab_code(ctrl, precision: str = "double", prefix: str | None = None,
                provenance: Provenance | None = None) -> tuple[str, str]:
    """Generate the MATLAB function file.

    Returns
    -------
    file_name : str
        ``<prefix>_step.m``.
    text : str
    """
    check_precision(precision)
    prefix = identifier(ctrl.name) if prefix is None else identifier(prefix)
    provenance = provenance or Provenance(ctrl.name)
    fn = f"{prefix}_step"
    n = ctrl.n_states
    single = precision == "single"

    def typed(expr: str) -> str:
        return f"single({expr})" if single else expr

    cls = "'single'" if single else "'double'"
    help_lines = [
        f"{fn.upper()}  one sample of the discrete controller {provenance.name!r}.",
        f"  state = {fn}() returns the controller state at rest.",
        f"  [u, state] = {fn}(state, e) runs one sample: e = r - y (m), u the command.",
        f"  [u, state] = {fn}(state, e, u_ff) adds a feedforward u_ff before the saturation.",
        "  state.reset is true when the sample reset the state; a NaN or infinite e returns",
        "  state.u (the last command), keeps the state and counts state.faults.",
        "",
    ] + provenance.lines(ctrl, precision)
    out = [f"function [u, state] = {fn}(state, e, u_ff)"]
    out += [f"%{line}" if i == 0 else f"%   {line}" if line else "%"
            for i, line in enumerate(help_lines)]
    out += [
        "",
        f"PHI = {typed(_mat(ctrl.phi, precision))};",
        f"GAMMA = {typed(_vec(ctrl.gam, precision))};",
        f"C = {typed(_vec(ctrl.c, precision))};",
        f"D = {typed(literal(ctrl.d, precision))};",
        f"R = {typed(_mat(ctrl.reset_matrix, precision))};",
        f"R_E = {typed(_vec(ctrl.reset_e, precision))};",
        f"HAS_RESET = {'true' if ctrl.has_reset else 'false'};",
    ]
    if ctrl.saturation is not None:
        out += [f"U_MIN = {typed(literal(ctrl.saturation[0], precision))};",
                f"U_MAX = {typed(literal(ctrl.saturation[1], precision))};"]
    m = ctrl.aw_index.size
    if m:
        out += [f"AW_GAIN = {typed(_vec(ctrl.aw_gain, precision))};"]
    out += [
        "",
        "if nargin == 0",
        f"    u = struct('x', zeros({n}, 1, {cls}), 'e_prev', zeros(1, 1, {cls}), "
        f"'u', zeros(1, 1, {cls}), 'faults', 0, 'reset', false, 'clipped', false);",
        "    return",
        "end",
        "if nargin < 3",
        "    u_ff = 0;",
        "end",
        f"e = {typed('e')};",
        f"u_ff = {typed('u_ff')};",
        "% 0. a NaN or infinite e: hold the state and the last command, count a fault",
        "if ~(e - e == 0)",
        "    state.faults = state.faults + 1;",
        "    state.reset = false;",
        "    u = state.u;",
        "    return",
        "end",
        "x = state.x;",
        "% 1. reset when e is zero or changed sign (before the output)"
        + (", unless the last command was clipped" if ctrl.blocks_reset else ""),
        "reset = HAS_RESET && (e == 0 || e * state.e_prev < 0)"
        + (" && ~state.clipped;" if ctrl.blocks_reset else ";"),
        "if reset",
        "    x_new = R_E * e;",
        f"    for j = 1:{n}",
        f"        for i = 1:{n}",
        "            x_new(i) = x_new(i) + R(i, j) * x(j);",
        "        end",
        "    end",
        "    x = x_new;",
        "end",
        "% 2. output, summed D e + C(1) x(1) + C(2) x(2) + ...",
        "u_fb = D * e;",
        f"for i = 1:{n}",
        "    u_fb = u_fb + C(i) * x(i);",
        "end",
        "v = u_fb + u_ff;",
        "u = v;",
    ]
    if ctrl.saturation is not None:
        out += ["u = min(max(v, U_MIN), U_MAX);"]
    out += [
        "% 3. update x <- PHI x + GAMMA e",
        "x_new = GAMMA * e;",
        f"for j = 1:{n}",
        f"    for i = 1:{n}",
        "        x_new(i) = x_new(i) + PHI(i, j) * x(j);",
        "    end",
        "end",
    ]
    if m:
        out += [f"% anti-windup ({ctrl.anti_windup}) while the command is clipped",
                "if u ~= v"]
        for k, i in enumerate(int(i) for i in ctrl.aw_index):
            if ctrl.anti_windup == "clamping":
                out += [f"    if (x_new({i + 1}) - x({i + 1})) * AW_GAIN({k + 1}) * (v - u) > 0",
                        f"        x_new({i + 1}) = x({i + 1});",
                        "    end"]
            else:
                out += [f"    x_new({i + 1}) = x_new({i + 1}) + AW_GAIN({k + 1}) * (u - v);"]
        out += ["end"]
    else:
        out += ["% anti-windup: none"]
    out += [
        "state.x = x_new;",
        "state.e_prev = e;",
        "state.u = u;",
        "state.clipped = (u ~= v);",
        "state.reset = reset;",
        "end",
    ]
    return f"{fn}.m", "\n".join(out) + "\n"
