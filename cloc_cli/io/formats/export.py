"""``cloc export`` tables: ``summary.csv``, ``<name>/verify.csv``, ``<name>/single_precision.csv``.

Rows are built from the computation's objects (a
:class:`~cloc_cli.simulation.realisation.DiscreteController`, its
:class:`~cloc_cli.simulation.realisation.ConditioningReport` and the
:class:`~cloc_cli.io.export.verify.Verification`); :class:`cloc_cli.api.export.ExportResult`
lists them as artifacts.
"""

from __future__ import annotations

import dataclasses

from ..export.verify import RUN_CHECK_COLUMNS

SUMMARY_COLUMNS = (
    "name", "identifier", "n_states", "discretisation", "coordinates", "precision",
    "sample_rate_hz", "kp", "kp_unit", "anti_windup", "blocks_reset", "coefficients",
    "multiplies", "additions", "comparisons",
    "reset_multiplies", "reset_additions", "text_bytes", "rodata_bytes", "verified",
    "verified_samples", "verified_resets", "single_max_abs_error", "single_relative_error",
    "single_cancellation", "better_coordinates", "better_max_abs_error", "kp_source")
PRECISION_COLUMNS = ("coordinates", "reference", "samples", "resets", "max_abs", "rms",
                     "max_command", "relative", "reset_mismatches", "cancellation")

__all__ = ["PRECISION_COLUMNS", "RUN_CHECK_COLUMNS", "SUMMARY_COLUMNS", "precision_rows",
           "summary_row", "verify_rows"]


def summary_row(ctrl, prefix: str, precision: str, kp=None, kp_unit: str | None = None,
                conditioning=None, verification=None, kp_source: str | None = None) -> dict:
    """One row of ``summary.csv`` for an exported controller.

    Parameters
    ----------
    ctrl : DiscreteController
    prefix : str
        Its C/MATLAB identifier prefix.
    precision : {"double", "single"}
    kp : float, optional
        The ``kp`` cell (default ``ctrl.kp``, per metre), in ``kp_unit``.
    kp_unit : str, optional
        Command per plant output unit, e.g. ``"A/nm"`` (the unit of the controller specs).
    conditioning : ConditioningReport, optional
        Single-precision errors (``--precision single`` with a model plant).
    verification : Verification, optional
        The compiled C against the runs (``--verify``).
    kp_source : str, optional
        Where K_p came from (:attr:`cloc_cli.model.controller.KpChoice.source`).
    """
    ops = ctrl.operation_count()
    row = {"name": ctrl.name, "identifier": prefix, "n_states": ctrl.n_states,
           "discretisation": ctrl.discretisation, "coordinates": ctrl.coordinates,
           "precision": precision, "sample_rate_hz": ctrl.sample_rate_hz,
           "kp": ctrl.kp if kp is None else kp,
           "kp_unit": kp_unit or "command/m", "anti_windup": ctrl.anti_windup,
           "blocks_reset": ctrl.blocks_reset, "kp_source": kp_source,
           "coefficients": ctrl.coefficients(), "multiplies": ops.multiplies,
           "additions": ops.additions, "comparisons": ops.comparisons,
           "reset_multiplies": ops.reset_multiplies, "reset_additions": ops.reset_additions}
    if conditioning is not None:
        mine = conditioning.errors[conditioning.chosen]
        row.update(single_max_abs_error=mine.max_abs, single_relative_error=mine.relative,
                   single_cancellation=mine.cancellation)
        if conditioning.better is not None:
            alt = conditioning.errors[conditioning.better]
            row.update(better_coordinates=conditioning.better, better_max_abs_error=alt.max_abs)
    if verification is not None:
        v = verification
        row.update(text_bytes=v.text_bytes, rodata_bytes=v.rodata_bytes, verified=v.passed,
                   verified_samples=v.samples, verified_resets=v.resets)
    return row


def precision_rows(conditioning) -> list[dict]:
    """Rows of ``single_precision.csv``: every coordinate choice on every run."""
    return [{"coordinates": co, **dataclasses.asdict(r), "cancellation": err.cancellation}
            for co, err in conditioning.errors.items() for r in err.runs]


def verify_rows(verification) -> list[dict]:
    """Rows of ``verify.csv``: one per recorded run."""
    return [c.row() for c in verification.checks]
