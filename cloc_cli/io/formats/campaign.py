"""CSV tables of ``cloc campaign``: samples, per-run metrics, Table II per sample, ranks,
Kendall tau over the samples, and the controllers' design and behaviour (variants).

Each ``*_rows`` function takes the computation's :class:`~cloc_cli.simulation.campaign.
CampaignRuns` (and its :class:`~cloc_cli.simulation.campaign.RankStatistics`); the columns are
the ``*_COLUMNS`` tuples beside them.
"""

from __future__ import annotations

import math

import numpy as np

from ...simulation.campaign import (
    DESIGN_FIELDS,
    RUN_FIELDS,
    SAMPLE_COLUMNS,
    STATUS_CODES,
    CampaignRuns,
    RankStatistics,
    variant_text,
)
from ...simulation.table2 import TABLE2_COLUMNS, TABLE2_REFERENCES

TABLE2_ROW_COLUMNS = ("sample", "controller") + TABLE2_COLUMNS

def metrics_rows(result: CampaignRuns) -> list[dict]:
    """One row per (sample, controller, reference)."""
    rows = []
    camp = result.campaign
    for c, entry in enumerate(camp.controllers):
        for s in range(len(camp.samples)):
            for i, key in enumerate(TABLE2_REFERENCES):
                row = {"sample": s, "controller": entry.label, "reference": key,
                       "status": STATUS_CODES[int(result.status[c, s, i])]}
                for j, f in enumerate(RUN_FIELDS):
                    v = float(result.runs[c, s, i, j])
                    row[f] = int(v) if f == "resets" and math.isfinite(v) else v
                rows.append(row)
    return rows


METRIC_COLUMNS = ("sample", "controller", "reference", "status") + RUN_FIELDS


def table2_rows(result: CampaignRuns) -> list[dict]:
    t2 = result.table2()
    rows = []
    for c, entry in enumerate(result.campaign.controllers):
        for s in range(t2.shape[1]):
            rows.append({"sample": s, "controller": entry.label,
                         **{k: float(t2[c, s, j]) for j, k in enumerate(TABLE2_COLUMNS)}})
    return rows


def sample_rows(result: CampaignRuns) -> list[dict]:
    return [{"sample": p.index, "noise_seed": p.noise_seed,
             **{k: (p.delay_samples if k == "delay_samples" else p.values[k])
                for k in SAMPLE_COLUMNS[2:]}} for p in result.campaign.samples]


RANK_COLUMNS = ("controller", "column", "p_first", "mean_rank", "converged_fraction")


def rank_rows(result: CampaignRuns, stats: RankStatistics) -> list[dict]:
    t2 = result.table2()[result.ranked]
    rows = []
    for i, label in enumerate(stats.controllers):
        for j, col in enumerate(TABLE2_COLUMNS):
            rows.append({"controller": label, "column": col,
                         "p_first": float(stats.p_first[i, j]),
                         "mean_rank": float(stats.mean_rank[i, j]),
                         "converged_fraction": float(np.mean(np.isfinite(t2[i, :, j])))})
    return rows


TAU_COLUMNS = ("column", "mean", "std", "q05", "median", "q95", "samples_defined")


def tau_rows(stats: RankStatistics) -> list[dict]:
    rows = []
    cols = list(TABLE2_COLUMNS) + ["mean_over_columns"]
    data = [stats.tau[:, j] for j in range(stats.tau.shape[1])] + [stats.tau_mean_columns]
    for name, x in zip(cols, data, strict=True):
        x = x[np.isfinite(x)]
        if x.size == 0:
            rows.append({"column": name, "mean": None, "std": None, "q05": None,
                         "median": None, "q95": None, "samples_defined": 0})
            continue
        rows.append({"column": name, "mean": float(np.mean(x)), "std": float(np.std(x)),
                     "q05": float(np.quantile(x, 0.05)), "median": float(np.median(x)),
                     "q95": float(np.quantile(x, 0.95)), "samples_defined": int(x.size)})
    return rows


VARIANT_COLUMNS = ("controller", "base", "setting") + DESIGN_FIELDS + (
    "converged_fraction", "never_clipped_fraction", "realisable", "worst_peak_u",
    "median_ref1_rms_nm", "median_ref3_rms_nm", "median_steady_max_nm")


def variant_rows(result: CampaignRuns, limit: float | None) -> list[dict]:
    """Per controller: design figures, and over all samples and runs the fraction that
    converged, the fraction whose command stayed within the limits (never clipped), whether
    both hold everywhere (``realisable``), the worst peak demand and median errors."""
    t2 = result.table2()
    peak = result.runs[..., RUN_FIELDS.index("peak_u")]
    clipped = result.runs[..., RUN_FIELDS.index("saturated_fraction")]
    rows = []
    for c, entry in enumerate(result.campaign.controllers):
        conv = result.status[c] != STATUS_CODES.index("diverged")
        never = np.nan_to_num(clipped[c], nan=1.0) == 0
        if limit is not None:
            never &= np.nan_to_num(peak[c], nan=np.inf) <= limit
        d = result.design[c]
        rows.append({"controller": entry.label, "base": entry.base,
                     "setting": variant_text(entry.setting),
                     **{f: (bool(d[i]) if f == "base_linear_stable" and math.isfinite(d[i])
                            else float(d[i])) for i, f in enumerate(DESIGN_FIELDS)},
                     "converged_fraction": float(np.mean(conv)),
                     "never_clipped_fraction": float(np.mean(never & conv)),
                     "realisable": bool(np.all(conv) and np.all(never)),
                     "worst_peak_u": float(np.nanmax(peak[c])) if np.any(np.isfinite(peak[c]))
                     else None,
                     "median_ref1_rms_nm": _median(t2[c, :, 0]),
                     "median_ref3_rms_nm": _median(t2[c, :, 4]),
                     "median_steady_max_nm": _median(t2[c, :, 6])})
    return rows


def _median(x: np.ndarray) -> float | None:
    x = x[np.isfinite(x)]
    return float(np.median(x)) if x.size else None


VS_PAPER_COLUMNS = ("controller", "paper_row", "column", "paper_nm", "paper_rank",
                    "nominal_nm", "nominal_rank", "median_nm", "mean_rank", "p_first")


def _paper_label(base: str) -> str | None:
    """Name of the paper row :func:`~cloc_cli.simulation.table2.paper_row` gives ``base``."""
    from ...simulation.table2 import PAPER_TABLE2, paper_row

    row = paper_row(base)
    return next((k for k, v in PAPER_TABLE2.items() if v == row), None)


def vs_paper_rows(result: CampaignRuns, stats: RankStatistics) -> list[dict]:
    """Per ranked controller and Table II column: the paper's value and rank (among the ranked
    controllers that have a paper row), the nominal plant's (sample 0) value and rank, the
    median over the samples, the mean rank and the probability of ranking first (ranks by the
    one rule of :mod:`cloc_cli.simulation.ranking`; ``None`` where there is no paper row)."""
    from ...simulation import ranking

    idx = result.ranked
    t2 = result.table2()[idx]
    paper = stats.paper
    rows = []
    for j, col in enumerate(TABLE2_COLUMNS):
        has = np.isfinite(paper[:, j])
        paper_rank = np.full(len(idx), np.nan)
        paper_rank[has] = ranking.ranks(paper[has, j])
        nominal_rank = ranking.ranks(t2[:, 0, j]) if t2.shape[1] else np.full(len(idx), np.nan)
        for i, c in enumerate(idx):
            entry = result.campaign.controllers[c]
            rows.append({"controller": entry.label, "paper_row": _paper_label(entry.base),
                         "column": col, "paper_nm": _finite(paper[i, j]),
                         "paper_rank": _finite(paper_rank[i]),
                         "nominal_nm": _finite(t2[i, 0, j]) if t2.shape[1] else None,
                         "nominal_rank": float(nominal_rank[i]),
                         "median_nm": _median(t2[i, :, j]),
                         "mean_rank": float(stats.mean_rank[i, j]),
                         "p_first": float(stats.p_first[i, j])})
    return rows


NOMINAL_TAU_COLUMNS = ("column", "kendall_tau", "n_compared", "note")


def nominal_tau_rows(result: CampaignRuns, stats: RankStatistics) -> list[dict]:
    """Kendall tau against the paper per Table II column on the nominal plant (sample 0), as
    ``cloc table2`` reports it (the one rule: diverged = worst; controllers without a paper row
    left out)."""
    from ...simulation import ranking

    t2 = result.table2()[result.ranked]
    rows = []
    for j, col in enumerate(TABLE2_COLUMNS):
        tau = float(stats.tau[0, j]) if stats.tau.shape[0] else float("nan")
        n = int(ranking.compared(t2[:, 0, j], stats.paper[:, j]).sum()) if t2.shape[1] else 0
        rows.append({"column": col, "kendall_tau": _finite(tau), "n_compared": n,
                     "note": "" if math.isfinite(tau) else
                     "undefined (fewer than 2 compared, a constant paper column, or all tied)"})
    return rows


def _finite(x) -> float | None:
    x = float(x)
    return x if math.isfinite(x) else None
