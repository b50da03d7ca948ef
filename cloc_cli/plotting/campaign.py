"""Figures of campaigns: Table II distributions per controller, rank and Kendall-tau statistics.

Plot functions take a :class:`~cloc_cli.simulation.campaign.CampaignRuns` (or its
:class:`~cloc_cli.simulation.campaign.RankStatistics`) and axes (``None``: a new figure) and
return the figure; they never save.
"""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

from ..simulation.campaign import CampaignRuns, RankStatistics
from ..simulation.table2 import TABLE2_COLUMNS
from .simulate import COLUMN_TITLES, _short


def plot_distributions(result: CampaignRuns, axes=None, title: str | None = None):
    """Box plots of every Table II column over the plant samples, one box per ranked
    controller (log scale, nm), the count of diverged samples under each box, the paper's
    value as a grey tick."""
    from ..simulation.table2 import paper_row

    idx = result.ranked
    t2 = result.table2()[idx]
    labels = [_short(result.campaign.controllers[i].label) for i in idx]
    paper = np.array([paper_row(result.campaign.controllers[i].base) for i in idx], float)
    if axes is None:
        fig, grid = plt.subplots(2, 4, figsize=(14, 7.5))
        axes = list(grid.ravel())
    else:
        axes = list(np.ravel(axes))
        fig = axes[0].figure
    x = np.arange(1, len(idx) + 1)
    for j, ax in enumerate(axes[:len(TABLE2_COLUMNS)]):
        data = [t2[i, :, j][np.isfinite(t2[i, :, j])] for i in range(len(idx))]
        shown = [d if d.size else np.array([np.nan]) for d in data]
        ax.boxplot(shown, positions=x, widths=0.6, showfliers=True)
        ax.plot(x, paper[:, j], "_", color="0.4", markersize=18, mew=2)
        for i, d in enumerate(data):
            n_div = t2.shape[1] - d.size
            if n_div:
                ax.annotate(f"{n_div} div.", (x[i], 0), xycoords=("data", "axes fraction"),
                            ha="center", va="bottom", fontsize=7, color="C3")
        ax.set_yscale("log")
        ax.set_xticks(x)
        ax.set_xticklabels(labels, rotation=30, ha="right", fontsize=8)
        ax.set_title(COLUMN_TITLES[TABLE2_COLUMNS[j]], fontsize=9)
        ax.set_ylabel("error [nm]", fontsize=8)
        ax.grid(True, axis="y", which="both", alpha=0.3)
    if len(axes) > len(TABLE2_COLUMNS):
        info = axes[len(TABLE2_COLUMNS)]
        info.axis("off")
        info.text(0.0, 0.5, f"{t2.shape[1]} plant samples\nboxes: simulated (quartiles, "
                  "1.5 IQR whiskers)\ngrey tick: the paper's stage\n'div.': samples that "
                  "diverged", fontsize=9, va="center")
    if title:
        fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    return fig


def plot_ranks(stats: RankStatistics, axes=None, title: str | None = None):
    """Left: probability of ranking first per Table II column (stacked over controllers).
    Right: Kendall tau against the paper per column over the samples (box plots)."""
    if axes is None:
        fig, axes = plt.subplots(1, 2, figsize=(14, 5), gridspec_kw={"width_ratios": [3, 2]})
    else:
        fig = axes[0].figure
    ax_p, ax_t = axes
    cols = [c.replace("_nm", "") for c in TABLE2_COLUMNS]
    x = np.arange(len(cols))
    bottom = np.zeros(len(cols))
    for i, label in enumerate(stats.controllers):
        ax_p.bar(x, stats.p_first[i], 0.7, bottom=bottom, label=_short(label), color=f"C{i}")
        bottom += stats.p_first[i]
    ax_p.set_xticks(x)
    ax_p.set_xticklabels(cols, rotation=20, fontsize=8)
    ax_p.set_ylim(0, 1)
    ax_p.set_ylabel("probability of ranking first")
    ax_p.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, borderaxespad=0.0)
    ax_p.set_title("which controller is best, per Table II column", fontsize=10)
    _tau_boxes(stats, ax_t)
    if title:
        fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    return fig


def _tau_boxes(stats: RankStatistics, ax) -> None:
    cols = [c.replace("_nm", "") for c in TABLE2_COLUMNS]
    data = [stats.tau[:, j][np.isfinite(stats.tau[:, j])] for j in range(len(cols))]
    data.append(stats.tau_mean_columns[np.isfinite(stats.tau_mean_columns)])
    names = cols + ["mean"]
    shown = [d if d.size else np.array([np.nan]) for d in data]
    ax.boxplot(shown, positions=np.arange(len(names)), widths=0.6)
    ax.axhline(0, color="0.5", lw=0.8)
    ax.set_xticks(np.arange(len(names)))
    ax.set_xticklabels(names, rotation=20, fontsize=8)
    ax.set_ylim(-1.05, 1.05)
    ax.set_ylabel("Kendall tau vs the paper")
    ax.set_title("agreement of the ordering with Table II (1 = same order)", fontsize=10)
    ax.grid(True, axis="y", alpha=0.3)


def plot_tau(stats: RankStatistics, ax=None, title: str | None = None):
    """Kendall tau against the paper per Table II column over the plant samples (box plots;
    the nominal sample 0 as a red dot). Returns the Figure."""
    if ax is None:
        fig, ax = plt.subplots(figsize=(8, 4.5))
    else:
        fig = ax.figure
    _tau_boxes(stats, ax)
    nominal = list(stats.tau[0]) + [stats.tau_mean_columns[0]] if stats.tau.shape[0] else []
    ax.plot(np.arange(len(nominal)), nominal, "o", color="C3", ms=4, label="nominal plant")
    ax.legend(loc="lower right", fontsize=8)
    if title:
        ax.set_title(title, fontsize=10)
    fig.tight_layout()
    return fig
