"""Rank statistics of a campaign over its ranked controllers, by the one rule of
:mod:`cloc_cli.simulation.ranking`: in every sample and Table II column the controllers are
ranked by their value (a diverged run worse than any finite one, ties sharing ranks); a tie for
first gives ``1/k`` to each of the ``k`` tied; Kendall's tau-b against the paper's column uses the
same values, leaves out a controller with no paper row, and is undefined for the paper's
constant column (ref. 1 max).

The paper row of a controller is the row its ``base`` name is or starts with
(:func:`cloc_cli.simulation.table2.paper_row`): ``"CLOC-PI 1 designed"`` is compared with
``"CLOC-PI 1"``, so any controller list (the paper's, realisable or designed readings) is ranked
against the paper per column.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import ranking
from ..table2 import paper_row


@dataclass(frozen=True)
class RankStatistics:
    """Rank statistics over the ranked controllers.

    Attributes
    ----------
    controllers : tuple of str
    p_first : ndarray, shape (n_ranked, 7)
        Probability (over samples) of ranking first in each Table II column.
    mean_rank : ndarray, shape (n_ranked, 7)
        Mean rank (1 = best).
    tau : ndarray, shape (n_samples, 7)
        Kendall tau-b against the paper per sample and column (NaN where undefined); row 0 is
        the nominal plant (sample 0).
    tau_mean_columns : ndarray, shape (n_samples,)
        Mean tau over the defined columns, per sample.
    paper : ndarray, shape (n_ranked, 7)
        The paper's row of each ranked controller (NaN where it has none).
    """

    controllers: tuple[str, ...]
    p_first: np.ndarray
    mean_rank: np.ndarray
    tau: np.ndarray
    tau_mean_columns: np.ndarray
    paper: np.ndarray | None = None


def rank_statistics(result) -> RankStatistics:
    """Ranks, first places and Kendall tau of a
    :class:`~cloc_cli.simulation.campaign.CampaignRuns` (see the module docstring)."""
    idx = result.ranked
    labels = tuple(result.campaign.controllers[i].label for i in idx)
    t2 = result.table2()[idx]  # (n, S, 7)
    n, S, J = t2.shape
    paper = np.array([paper_row(result.campaign.controllers[i].base) for i in idx], float)
    paper = paper.reshape(n, J)
    p_first = np.zeros((n, J))
    mean_rank = np.zeros((n, J))
    tau = np.full((S, J), np.nan)
    for s in range(S):
        for j in range(J):
            mean_rank[:, j] += ranking.ranks(t2[:, s, j])
            p_first[:, j] += ranking.first_shares(t2[:, s, j])
            tau[s, j] = ranking.kendall_tau(t2[:, s, j], paper[:, j])
    p_first /= S
    mean_rank /= S
    with np.errstate(invalid="ignore"):
        defined = np.isfinite(tau)
        mean_cols = np.where(defined.any(axis=1),
                             np.nansum(tau, axis=1) / np.maximum(defined.sum(axis=1), 1), np.nan)
    return RankStatistics(labels, p_first, mean_rank, tau, mean_cols, paper)
