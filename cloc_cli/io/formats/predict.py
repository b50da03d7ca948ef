"""CSV tables of ``cloc predict``: per-loop prediction rows, reset instants, the summary, the
validation, the reference estimates and their orderings.

Each function turns results of :mod:`cloc_cli.steady` into rows (dicts keyed by the columns, or
tuples in column order); :class:`cloc_cli.api.predict.PredictResult` lists them.
"""

from __future__ import annotations

import numpy as np

from ...simulation import ranking
from ...steady.prediction import SteadyStatePrediction
from ...steady.references import ReferencePrediction
from ...steady.validation import Validation, hz, validation_columns

__all__ = ["validation_columns", "prediction_columns", "prediction_rows", "RESET_COLUMNS",
           "reset_rows", "SUMMARY_COLUMNS", "summary_row", "validation_rows",
           "reference_columns", "reference_row", "ORDERING_COLUMNS", "ordering_rows"]


def prediction_columns(harmonics) -> list[str]:
    """Columns of ``predict/<name>.csv`` for the reported harmonics."""
    cols = ["freq_hz", "method", "resets_per_period", "period_multiple"]
    for n in harmonics:
        cols += [f"s{n}_mag"] + ([f"s{n}_phase_deg"] if n == 1 else [])
    for n in harmonics:
        if n != 1:
            cols.append(f"s{n}_phase_deg")
    cols += ["peak_error_per_unit", "rms_error_per_unit", "peak_command_per_unit",
             "linear_sensitivity_mag", "linear_sensitivity_phase_deg", "max_multiplier",
             "max_multiplier_accuracy", "exact_status", "hosisf_s1_mag", "hosisf_s1_phase_deg",
             "hosisf_peak_error_per_unit", "hosisf_crossings_per_period", "df_valid", "input"]
    return cols




#: ``max_multiplier`` is written to the digits this many times its accuracy estimate leaves:
#: the estimate (:func:`cloc_cli.steady.newton.multiplier_accuracy`) is the larger of two
#: one-step samples of the orbit's rounding-level spread, measured on 20 CLOC-PI orbits at a
#: median 0.52 and a minimum 0.042 of the spread over 8 Newton re-runs (review, 2026-12-18)
WRITTEN_ACCURACY_FACTOR = 10.0


def written_multiplier(value: float, accuracy: float) -> float | None:
    """``max_multiplier`` as written: :func:`to_accuracy` with
    :data:`WRITTEN_ACCURACY_FACTOR` times its accuracy estimate."""
    return to_accuracy(value, WRITTEN_ACCURACY_FACTOR * accuracy)


def to_accuracy(value: float, accuracy: float) -> float | None:
    """``value`` rounded to the significant digits ``accuracy`` (absolute) leaves it: the
    rounding unit is the largest power of ten not above ``accuracy`` (at least one digit; in
    full where the accuracy is 0, NaN or below the double's own)."""
    if not np.isfinite(value):
        return None
    if not (np.isfinite(accuracy) and accuracy > 0) or value == 0:
        return float(value)
    digits = int(np.floor(np.log10(abs(value)))) - int(np.floor(np.log10(accuracy))) + 1
    if digits >= 17:
        return float(value)
    return float(f"{value:.{max(digits, 1)}g}")


def _phase_deg(z) -> float | None:
    return None if not np.isfinite(z) or z == 0 else float(np.degrees(np.angle(z)))


def prediction_rows(pred: SteadyStatePrediction) -> list[dict]:
    """One row per frequency (SI per-unit values, Hz, deg in the sine convention)."""
    hs = pred.hosisf
    mu, mu_acc = pred.max_multiplier, pred.multiplier_accuracy
    status = pred.exact_status
    rows = []
    for i, w in enumerate(pred.omega):
        row = {"freq_hz": hz(w), "method": pred.method[i] or None,
               "resets_per_period": pred.resets_per_period[i],
               "period_multiple": int(pred.period_multiple[i]) if pred.method[i] else None,
               "peak_error_per_unit": pred.peak_error[i], "rms_error_per_unit": pred.rms_error[i],
               "peak_command_per_unit": pred.peak_command[i],
               "linear_sensitivity_mag": abs(pred.linear_sensitivity[i]),
               "linear_sensitivity_phase_deg": _phase_deg(pred.linear_sensitivity[i]),
               "max_multiplier": written_multiplier(mu[i], mu_acc[i]),
               # an estimate (one-step samples of a spread): two significant digits of it
               "max_multiplier_accuracy": float(f"{mu_acc[i]:.2g}") if np.isfinite(mu[i])
               and np.isfinite(mu_acc[i]) else None,
               "exact_status": status[i] or None,
               "hosisf_s1_mag": abs(hs.error[i, 0]),
               "hosisf_s1_phase_deg": _phase_deg(hs.error[i, 0]),
               "hosisf_peak_error_per_unit": hs.peak_error[i],
               "hosisf_crossings_per_period": int(hs.crossings_per_period[i])
               if hs.df_valid[i] else None,
               "df_valid": bool(hs.df_valid[i]), "input": pred.input}
        for j, n in enumerate(pred.harmonics):
            v = pred.error[i, j]
            row[f"s{n}_mag"] = abs(v)
            row[f"s{n}_phase_deg"] = _phase_deg(v)
        rows.append(row)
    return rows


RESET_COLUMNS = ("freq_hz", "period_multiple", "index", "time_s", "phase_deg")


def reset_rows(pred: SteadyStatePrediction) -> list[tuple]:
    """Reset instants of every exact orbit: (freq, k, index, t (s), omega t mod 360 deg)."""
    rows = []
    for w, o in zip(pred.omega, pred.orbits, strict=True):
        if o is None or not o.converged:
            continue
        for j, (t, ph) in enumerate(zip(o.reset_times, o.reset_phase_deg, strict=True)):
            rows.append((hz(w), o.period_multiple, j, float(t), float(ph)))
    return rows


SUMMARY_COLUMNS = ("name", "input", "points", "exact_rows", "hosisf_rows", "unanswered_rows",
                   "exact_not_converged", "max_resets_per_period", "max_resets_freq_hz",
                   "subharmonic_freqs_hz", "two_resets_above_hz",
                   "hosisf_s1_max_rel_error", "hosisf_s1_max_rel_error_freq_hz",
                   "hosisf_s1_max_rel_error_two_resets", "hosisf_peak_max_rel_error_two_resets",
                   "max_multiplier", "peak_error_max_per_unit", "peak_error_max_freq_hz",
                   "linear_sensitivity_max", "validation_exact_e1_max_rel_error",
                   "validation_exact_peak_max_rel_error",
                   "validation_hosisf_e1_max_rel_error_two_resets",
                   "validation_hosisf_peak_max_rel_error_two_resets",
                   "validation_exact_rms_max_rel_error", "validation_exact_within_targets",
                   "plant")


def summary_row(name: str, pred: SteadyStatePrediction, plant_name: str = "",
                validation: Validation | None = None) -> dict:
    """Key figures of one loop: where HOSISF's two-resets assumption fails, how far off it is."""
    f = pred.freq_hz
    exact = pred.method == "exact"
    s1, pk = pred.hosisf_relative_errors()
    two = exact & (pred.resets_per_period == 2) & (pred.period_multiple == 1)
    resets = np.where(exact, pred.resets_per_period, np.nan)
    sub = exact & (pred.period_multiple > 1)
    # lowest grid frequency above which every exact row resets twice per period
    bad = exact & ~two
    above = None
    if np.any(exact):
        last_bad = np.flatnonzero(bad)
        above = float(f[last_bad[-1] + 1]) if last_bad.size and last_bad[-1] + 1 < f.size \
            else (None if last_bad.size else float(f[0]))

    def worst(v, mask=None):
        v = np.where(np.isfinite(v) & (True if mask is None else mask), v, np.nan)
        return (float(np.nanmax(v)), float(f[np.nanargmax(v)])) if np.any(np.isfinite(v)) \
            else (None, None)

    s1_max, s1_f = worst(s1)
    r_max, r_f = worst(resets)
    pe_max, pe_f = worst(pred.peak_error)
    mu, mu_acc = pred.max_multiplier, pred.multiplier_accuracy
    i_mu = int(np.nanargmax(mu)) if np.any(np.isfinite(mu)) else None
    row = {"name": name, "input": pred.input, "points": int(f.size),
           "exact_rows": int(exact.sum()), "hosisf_rows": int((pred.method == "hosisf").sum()),
           "unanswered_rows": int((pred.method == "").sum()),
           "exact_not_converged": int(sum(1 for o in pred.orbits
                                          if o is not None and not o.converged)),
           "max_resets_per_period": r_max, "max_resets_freq_hz": r_f,
           "subharmonic_freqs_hz": ";".join(f"{fi:.6g}(k={k})" for fi, k in
                                            zip(f[sub], pred.period_multiple[sub], strict=True))
           or None,
           "two_resets_above_hz": above,
           "hosisf_s1_max_rel_error": s1_max, "hosisf_s1_max_rel_error_freq_hz": s1_f,
           "hosisf_s1_max_rel_error_two_resets": worst(s1, two)[0],
           "hosisf_peak_max_rel_error_two_resets": worst(pk, two)[0],
           "max_multiplier": None if i_mu is None else written_multiplier(mu[i_mu],
                                                                          mu_acc[i_mu]),
           "peak_error_max_per_unit": pe_max, "peak_error_max_freq_hz": pe_f,
           "linear_sensitivity_max": float(np.max(np.abs(pred.linear_sensitivity))),
           "plant": plant_name}
    if validation is not None:
        row["validation_exact_e1_max_rel_error"] = validation.worst("exact", "e1_mag")
        row["validation_exact_peak_max_rel_error"] = validation.worst("exact", "peak_error")
        row["validation_hosisf_e1_max_rel_error_two_resets"] = validation.worst(
            "hosisf", "e1_mag", True)
        row["validation_hosisf_peak_max_rel_error_two_resets"] = validation.worst(
            "hosisf", "peak_error", True)
        row["validation_exact_rms_max_rel_error"] = validation.worst("exact", "rms_error")
        row["validation_exact_within_targets"] = validation.within_targets("exact")
    return row


def validation_rows(validations) -> list[dict]:
    """Rows of ``validation.csv``: every loop's comparison rows, in order."""
    return [r for v in validations for r in v.rows]


def _labels(sample_rates) -> list[str]:
    from ...simulation.ideal import rate_label

    return [rate_label(fs) for fs in sample_rates]


def reference_columns(sample_rates) -> tuple[str, ...]:
    """Columns of ``references.csv`` for the sampled loops at ``sample_rates`` (Hz): per rate
    ``simulate_<rate>_{rms_nm,peak_nm,resets_per_cycle}`` (``1e4`` -> ``10khz``, 8 kHz ->
    ``8khz``), then the estimates' errors against the highest rate's run,
    ``{exact,hosisf}_{rms,peak}_rel_error_<highest rate>``."""
    labels = _labels(sample_rates)
    top = _labels([max(sample_rates)])[0]
    return (("controller", "reference", "feedforward", "orders", "exact_rms_nm",
             "exact_peak_nm", "exact_resets_per_cycle", "hosisf_rms_nm", "hosisf_peak_nm",
             "linear_rms_nm", "linear_peak_nm")
            + tuple(f"simulate_{k}_{q}" for k in labels
                    for q in ("rms_nm", "peak_nm", "resets_per_cycle"))
            + tuple(f"{est}_{q}_rel_error_{top}" for q in ("rms", "peak")
                    for est in ("exact", "hosisf"))
            + ("table2_rms_nm", "paper_rms_nm"))


def reference_row(pred: ReferencePrediction, sampled: dict, table2_rms=None,
                  paper_rms=None) -> dict:
    """One row of ``references.csv`` (nm, keys :func:`reference_columns`); ``sampled`` maps
    each rate (Hz) to its run (None where it diverged)."""
    row = {"controller": pred.name, "reference": pred.reference,
           "feedforward": pred.feedforward, "orders": pred.orders,
           "exact_rms_nm": pred.exact.rms_error * 1e9,
           "exact_peak_nm": pred.exact.peak_error * 1e9,
           "exact_resets_per_cycle": pred.exact.resets_per_period,
           "hosisf_rms_nm": pred.hosisf_rms * 1e9, "hosisf_peak_nm": pred.hosisf_peak * 1e9,
           "linear_rms_nm": pred.linear_rms * 1e9, "linear_peak_nm": pred.linear_peak * 1e9,
           "table2_rms_nm": table2_rms, "paper_rms_nm": paper_rms}
    for fs, key in zip(sampled, _labels(sampled), strict=True):
        run = sampled[fs]
        row[f"simulate_{key}_rms_nm"] = None if run is None else run.rms_error * 1e9
        row[f"simulate_{key}_peak_nm"] = None if run is None else run.peak_error * 1e9
        row[f"simulate_{key}_resets_per_cycle"] = None if run is None else run.resets_per_cycle
    ref = sampled[max(sampled)]  # the highest rate: nearest the continuous loop
    if ref is not None:
        top = _labels([max(sampled)])[0]
        for est in ("exact", "hosisf"):
            for q, true in (("rms", ref.rms_error), ("peak", ref.peak_error)):
                row[f"{est}_{q}_rel_error_{top}"] = abs(row[f"{est}_{q}_nm"] * 1e-9 / true - 1) \
                    if true else None
    return row




ORDERING_COLUMNS = ("reference", "source", "ordering", "values_nm", "kendall_tau_vs_paper")


def ordering_rows(rows: list[dict], sample_rates) -> list[dict]:
    """Per reference and source, the controllers from lowest to highest RMS error (sources:
    the estimates, the sampled loops at ``sample_rates`` (Hz), cloc table2 and the paper)."""
    sources = ("exact_rms_nm", "hosisf_rms_nm", "linear_rms_nm",
               *(f"simulate_{k}_rms_nm" for k in _labels(sample_rates)), "table2_rms_nm",
               "paper_rms_nm")
    out = []
    for ref in sorted({r["reference"] for r in rows}):
        sub = [r for r in rows if r["reference"] == ref]
        paper = np.array([np.nan if r["paper_rms_nm"] is None else r["paper_rms_nm"]
                          for r in sub], dtype=float)
        for src in sources:
            vals = np.array([np.nan if r[src] is None else r[src] for r in sub], dtype=float)
            if not np.any(np.isfinite(vals)):
                continue
            order = np.argsort(np.where(np.isfinite(vals), vals, np.inf), kind="stable")
            # the one ranking rule (simulation/ranking); a source's missing values are left out
            tau = ranking.kendall_tau(vals, paper, include=np.isfinite(vals))
            tau = None if not np.isfinite(tau) else tau
            out.append({"reference": ref, "source": src.removesuffix("_rms_nm"),
                        "ordering": " < ".join(sub[i]["controller"] for i in order),
                        "values_nm": ";".join(f"{vals[i]:.6g}" for i in order),
                        "kendall_tau_vs_paper": tau})
    return out
