"""Rows of ``cloc stability``: ``summary.csv`` (one row per loop; the unit of every number is in
its column name, as in ``cloc bode``) and the printed table of short cells."""

from __future__ import annotations

#: summary.csv columns; the unit of every number is in its name (as in ``cloc bode``)
COLUMNS = ["name", "n_states", "n_reset", "base_linear_stable", "base_margin_rad_s",
           "max_real_eig_rad_s", "hbeta_feasible", "hbeta_margin_rad_s",
           "hbeta_freq_margin_rad_s", "hbeta_freq_feasible", "lmi_freq_agree",
           "lmi_freq_margins_agree", "certificate_verified", "certified_decay_rate_per_s",
           "reset_interval_method", "reset_interval_holds", "reset_interval_factor",
           "reset_interval_result", "simulated_decay_rate_per_s",
           "simulated_decay_rate_median_per_s", "max_amplification", "n_simulations",
           "reset_interval_min_s", "reset_interval_max_s", "continuous_map_certified",
           "continuous_map_lambda", "continuous_map_margin", "continuous_map_cells",
           "continuous_map_tau_max_s", "continuous_map_result",
           "continuous_verdict",
           "sample_rate_hz", "discretisation", "delay_samples", "sampled_conditions",
           "sampled_base_spectral_radius",
           "sampled_certified", "sampled_tail_samples", "sampled_lambda", "sampled_margin",
           "sampled_lmi_status", "sampled_blocking",
           "sampled_reset_interval_min_samples", "sampled_reset_interval_max_samples",
           "sampled_max_rho_reset_map", "sampled_rho_reset_map_above_1_from_samples",
           "sampled_decay_rate_per_s", "sampled_result", "sampled_verdict",
           "sampled_feasible_margin", "sampled_estimate_s", "sampled_lmi_variables",
           "sampled_check_runs", "sampled_check_max_ratio", "seed", "verdict"]

#: timing.csv: wall times, which vary from run to run (kept out of summary.csv so that identical
#: inputs give a byte-identical summary)
TIMING_COLUMNS = ["name", "continuous_map_solve_s", "sampled_solve_s", "sampled_n_solves",
                  "sampled_estimate_s"]


def timing_row(report) -> dict:
    """The timing.csv row of one report."""
    row = {"name": report.name}
    cm = getattr(report, "continuous_map", None)
    if cm is not None and cm.attempted:
        row["continuous_map_solve_s"] = cm.solve_seconds
    s = getattr(report, "sampled", None)
    if s is not None and s.certificate is not None:
        c = s.certificate
        row.update(sampled_solve_s=c.solve_seconds, sampled_n_solves=c.n_solves,
                   sampled_estimate_s=c.estimate_seconds)
    return row


#: columns of the printed table (short cells; the sentences are printed under it)
SHORT_COLUMNS = ["loop", "base margin [rad/s]", "H_beta margin LMI / freq [rad/s]",
                 "reset-interval factor", "reset-map lambda", "sampled lambda / N",
                 "worst decay [1/s]", "verdict"]


def summary_row(report, seed: int) -> dict:
    """The summary.csv row of one :class:`cloc_cli.stability.report.StabilityReport` (a loop
    that was not analysed, e.g. on a measured FRF, gets its name, the reason and the seed)."""
    if not hasattr(report, "hbeta"):
        return {"name": report.name, "verdict": report.reason, "seed": seed}
    hb, fc, sim, other = report.hbeta, report.frequency, report.simulation, report.other
    lo, hi = sim.reset_interval_range
    row = {
        "name": report.name, "n_states": report.n_states, "n_reset": report.n_reset,
        "base_linear_stable": report.base_linear_stable, "base_margin_rad_s": report.base_margin,
        "max_real_eig_rad_s": float(report.eigenvalues.real.max()),
        "hbeta_feasible": hb.feasible if hb else None,
        "hbeta_margin_rad_s": hb.margin if hb else None,
        "hbeta_freq_margin_rad_s": fc.margin if fc else None,
        "hbeta_freq_feasible": ("undecided" if fc.feasible is None else fc.feasible)
        if fc else None,
        "lmi_freq_agree": report.agree, "lmi_freq_margins_agree": report.margins_agree,
        "certificate_verified": (hb.check.passed if hb and hb.check else None),
        "certified_decay_rate_per_s": hb.sigma_certificate if hb and hb.feasible else None,
        "reset_interval_method": report.other_method(),
        "reset_interval_holds": other.holds if other else None,
        "reset_interval_factor": other.rho if other else None,
        "reset_interval_result": report.other_method_result(),
        "simulated_decay_rate_per_s": sim.worst_decay_rate,
        "simulated_decay_rate_median_per_s": sim.median_decay_rate,
        "max_amplification": sim.max_amplification,
        "n_simulations": int(sim.decay_rates.size),
        # a loop without reset states has no reset intervals (zero crossings do nothing)
        "reset_interval_min_s": lo if report.n_reset else None,
        "reset_interval_max_s": hi if report.n_reset else None,
        "continuous_verdict": report.continuous_verdict, "seed": seed,
        "verdict": report.verdict,
    }
    cm = report.continuous_map
    if cm is not None:
        row.update({
            "continuous_map_certified": cm.certified,
            "continuous_map_lambda": cm.lambda_factor if cm.attempted else None,
            "continuous_map_margin": cm.margin if cm.attempted else None,
            "continuous_map_cells": cm.n_cells, "continuous_map_tau_max_s": cm.tau_max,
            "continuous_map_result": cm.describe(timing=False),
        })
    s = report.sampled
    if s is not None:
        c = s.certificate
        rho = c.spectral_radius if c is not None else None
        above = [] if rho is None else [j + 1 for j in range(rho.size) if rho[j] > 1]
        row.update({
            "sample_rate_hz": s.sample_rate_hz, "discretisation": s.loop.discretisation,
            "delay_samples": s.loop.delay, "sampled_conditions": s.where,
            "sampled_base_spectral_radius": s.base_spectral_radius,
            "sampled_certified": c.certified if c else None,
            "sampled_tail_samples": c.N if c else None,
            "sampled_lambda": c.lambda_factor if c else None,
            "sampled_margin": c.margin if c else None,
            "sampled_lmi_status": c.status if c else None,
            "sampled_blocking": "; ".join(c.blocking) if c else None,
            "sampled_reset_interval_min_samples": c.simulated_intervals[0] if c else None,
            "sampled_reset_interval_max_samples": c.simulated_intervals[1] if c else None,
            "sampled_max_rho_reset_map": float(rho.max()) if rho is not None else None,
            "sampled_rho_reset_map_above_1_from_samples": above[0] if above else None,
            "sampled_decay_rate_per_s": c.simulated_decay_rate if c else None,
            "sampled_result": s.describe(timing=False), "sampled_verdict": s.verdict,
            "sampled_feasible_margin": c.feasible_margin if c else None,
            "sampled_estimate_s": c.estimate_seconds if c else None,
            "sampled_lmi_variables": c.size.get("variables") if c else None,
            "sampled_check_runs": c.trajectories.n_runs if c and c.trajectories else None,
            "sampled_check_max_ratio": c.trajectories.max_ratio if c and c.trajectories
            else None,
        })
    return row


def short_row(report) -> list:
    """One table row of short values (sentences go below the table)."""
    if not hasattr(report, "hbeta"):
        return [report.name, "-", "-", "-", "-", "-", "-", "not analysed"]
    hb, fc, other, s = report.hbeta, report.frequency, report.other, report.sampled
    cm = report.continuous_map
    cm_txt = "-" if cm is None else ("not tried" if not cm.attempted else
                                     f"{cm.lambda_factor:.6g}" if cm.certified else
                                     "not certified")
    other_txt = "-" if other is None else (f"{other.rho:.4g}" + (" holds" if other.holds
                                                                 else " fails"))
    if s is None:
        sampled_txt = "-"
    elif s.certificate is None:
        sampled_txt = f"rho {s.base_spectral_radius:.6g}"
    else:
        c = s.certificate
        sampled_txt = (f"{c.lambda_factor:.6g} / {c.N}" if c.certified else
                       "not attempted" if c.status == "not solved" else "not certified")
    return [report.name, report.base_margin,
            "-" if hb is None else f"{hb.margin:.4g} / {fc.margin:.4g}", other_txt, cm_txt,
            sampled_txt, report.simulation.worst_decay_rate, report.verdict]
