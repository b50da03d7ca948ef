"""JSON data of a :class:`~cloc_cli.simulation.realisation.DiscreteController`.

For tools that take coefficients (FPGA generators, other languages): the discrete system, the reset
matrices and law, the sample time, the saturation, the order of operations of one step and the
continuous controller it came from. Numbers are written with ``repr`` (they read back exactly);
single precision stores each coefficient's float32 value (exactly, as a double).
"""

from __future__ import annotations

import json as _json

from .common import Provenance, check_precision, identifier, real_value

FORMAT = "cloc-discrete-controller"
FORMAT_VERSION = 2  # 2: anti-windup, blocked resets, non-finite inputs, K_p units

STEP = (
    "non-finite input: if e is NaN or infinite (e - e != 0): return the last command u "
    "(0 at rest), keep x, e_prev and clipped, no reset, faults <- faults + 1",
    "reset: if has_reset and (e == 0 or e * e_prev < 0) (e_prev = 0 at rest) and not "
    "(blocks_reset and clipped): x <- A_R_d x + B_R_d e",
    "output: u_fb = D_d e + sum_i C_d[i] x[i] (summed in index order); v = u_fb + u_ff; "
    "u = v; if saturation: u = min(max(v, min), max)",
    "update: x_new[i] = B_d[i] e + sum_j A_d[i][j] x[j] (summed in index order, from the state "
    "before the update); if u != v, for each anti-windup state i with gain a: clamping: "
    "x_new[i] = x[i] if (x_new[i] - x[i]) * a * (v - u) > 0; back_calculation: "
    "x_new[i] = x_new[i] + a * (u - v); x <- x_new; clipped <- (u != v); e_prev <- e",
)


def _vec(values, precision):
    return [real_value(v, precision) for v in values]


def _mat(M, precision):
    return [_vec(row, precision) for row in M]


def json_data(ctrl, precision: str = "double", prefix: str | None = None,
              provenance: Provenance | None = None) -> dict:
    """The export as a JSON-ready dict (see :func:`json_text`)."""
    check_precision(precision)
    provenance = provenance or Provenance(ctrl.name)
    sys = ctrl.continuous
    sat = ctrl.saturation
    ops = ctrl.operation_count()
    return {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "name": ctrl.name,
        "identifier": identifier(ctrl.name) if prefix is None else identifier(prefix),
        "provenance": {"spec": provenance.spec, "plant": provenance.plant,
                       "experiment": provenance.experiment,
                       "kp": provenance.kp_per_output_unit(ctrl),
                       "kp_unit": provenance.kp_unit,
                       "kp_per_m": ctrl.kp, "kp_source": provenance.kp_source,
                       "cloc_version": provenance.version},
        "sample_time_s": ctrl.sample_time,
        "sample_rate_hz": ctrl.sample_rate_hz,
        "discretisation": ctrl.discretisation,
        "coordinates": ctrl.coordinates,
        "precision": precision,
        "units": {"input": "error e = r - y (m)",
                  "output": f"command u ({provenance.command_unit})",
                  "plant_output_unit": provenance.output_unit,
                  "m_per_plant_output_unit": provenance.output_scale},
        "n_states": ctrl.n_states,
        "A_d": _mat(ctrl.phi, precision),
        "B_d": _vec(ctrl.gam, precision),
        "C_d": _vec(ctrl.c, precision),
        "D_d": real_value(ctrl.d, precision),
        "reset": {
            "has_reset": ctrl.has_reset,
            "condition": "e[k] == 0 or e[k] * e[k-1] < 0, with e[-1] = 0",
            "map": "x <- A_R_d x + B_R_d e[k], before the output",
            "A_R_d": _mat(ctrl.reset_matrix, precision),
            "B_R_d": _vec(ctrl.reset_e, precision),
        },
        "saturation": None if sat is None else {
            "min": real_value(sat[0], precision), "max": real_value(sat[1], precision),
            "applies_to": "u_fb + u_ff"},
        "anti_windup": {
            "mode": ctrl.anti_windup,
            "states": [int(i) for i in ctrl.aw_index],
            "gains": _vec(ctrl.aw_gain, precision),
            "tracking_time_s": ctrl.tracking_time,
            "acts": "when the command is clipped (u != v), on the update x_new (see step)"},
        "blocks_reset": ctrl.blocks_reset,
        "nonfinite_input": "hold: the last command, the state and e_prev are kept, no reset, "
                           "a fault is counted",
        "step": list(STEP),
        "operations_per_step": {"multiplies": ops.multiplies, "additions": ops.additions,
                                "comparisons": ops.comparisons,
                                "reset_multiplies": ops.reset_multiplies,
                                "reset_additions": ops.reset_additions},
        "continuous": {"A": sys.A.tolist(), "B": sys.B.tolist(), "C": sys.C.tolist(),
                       "D": sys.D, "a_r": sys.a_r.tolist(),
                       "state_names": list(sys.state_names),
                       "units": "rad/s; x' = A x + B e, u = C x + D e, x+ = diag(a_r) x"},
    }


def json_text(ctrl, precision: str = "double", prefix: str | None = None,
              provenance: Provenance | None = None) -> str:
    """JSON text of the export (indented, keys in a fixed order, exact floats)."""
    return _json.dumps(json_data(ctrl, precision, prefix, provenance), indent=2,
                       allow_nan=False) + "\n"
