"""The paper's Table II: every controller on every reference, compared with the published values."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import SpecError
from ..model.plant import Plant
from ..model.system import ResetSystem
from . import ranking
from .experiment import Experiment, build_reference
from .runs import RunResult, analyse_loop, cached_feedforward, run_controller

# --------------------------------------------------------------------------------------------
# Table II


TABLE2_COLUMNS = ("ref1_rms_nm", "ref1_max_nm", "ref2_rms_nm", "ref2_max_nm", "ref3_rms_nm",
                  "ref3_max_nm", "steady_max_nm")
#: (reference key, metric) behind each Table II column
TABLE2_SOURCES = {"ref1_rms_nm": ("1", "rms"), "ref1_max_nm": ("1", "max"),
                  "ref2_rms_nm": ("2", "rms"), "ref2_max_nm": ("2", "max"),
                  "ref3_rms_nm": ("3", "rms"), "ref3_max_nm": ("3", "max"),
                  "steady_max_nm": ("steady", "max")}
#: Table II of the paper (nm, measured on the Spyder stage), rows in the paper's order.
PAPER_TABLE2 = {
    "PID": (154.97, 500, 191.18, 700, 429.37, 1100, 1400),
    "CgLp-PID (GFORE)": (144.23, 500, 188.83, 600, 344.29, 1100, 800),
    "CgLp-PI (GSORE)": (133.53, 500, 170.42, 600, 297.05, 900, 1400),
    "CLOC-PI 1": (133.02, 500, 168.23, 600, 314.30, 1000, 1400),
    "CLOC-PI 2": (125.03, 500, 149.11, 500, 266.68, 1000, 1300),
}


@dataclass(frozen=True)
class Table2Values:
    """Simulated Table II beside the paper's.

    Attributes
    ----------
    controllers : tuple of str
        Display names, in row order.
    simulated : ndarray, shape (n, 7)
        Our values (nm) in :data:`TABLE2_COLUMNS` order; NaN where a run diverged.
    paper : ndarray, shape (n, 7)
        The paper's values (NaN for a controller not in the paper).
    kendall_tau : ndarray, shape (7,)
        Kendall tau-b between simulated and published values per column, by the rule of
        :mod:`cloc_cli.simulation.ranking` (diverged = worst; NaN when undefined, e.g. all
        published values tied).
    runs : dict of str to list of RunResult
        All runs, keyed by reference.
    """

    controllers: tuple[str, ...]
    simulated: np.ndarray
    paper: np.ndarray
    kendall_tau: np.ndarray
    runs: dict

    def diverged(self) -> list[tuple[str, str, float]]:
        """(controller, reference, time) of every divergent run."""
        return [(r.label, key, r.result.diverged_at) for key, runs in self.runs.items()
                for r in runs if r.result.diverged]


def kendall_tau(a: np.ndarray, b: np.ndarray) -> float:
    """Kendall tau-b of simulated values ``a`` against published values ``b`` by the one rule
    of :mod:`cloc_cli.simulation.ranking` (a diverged run, NaN in ``a``, ranks worst; a NaN in
    ``b`` is left out; NaN if undefined)."""
    return ranking.kendall_tau(a, b)


TABLE2_REFERENCES = ("1", "2", "3", "steady")


def paper_row(label: str) -> tuple:
    """The paper's Table II row for a controller label: the row whose name the label is or
    starts with (``"CLOC-PI 1 realisable"`` -> ``"CLOC-PI 1"``); NaNs when none matches."""
    if label in PAPER_TABLE2:
        return PAPER_TABLE2[label]
    matches = [k for k in PAPER_TABLE2 if label.startswith(k + " ")]
    return PAPER_TABLE2[max(matches, key=len)] if matches else (np.nan,) * len(TABLE2_COLUMNS)


def table2_references(experiment: Experiment) -> dict:
    """The four Table II references of ``experiment``, sampled (:func:`build_reference`)."""
    missing = [k for k in TABLE2_REFERENCES if k not in experiment.references]
    if missing:
        raise SpecError(f"expected references {list(TABLE2_REFERENCES)} for Table II; found "
                        f"{sorted(experiment.references)}", file=experiment.source)
    return {k: build_reference(experiment, k) for k in TABLE2_REFERENCES}


def table2_values(runs: dict) -> np.ndarray:
    """Table II columns (nm) of ``runs`` (reference -> list of RunResult), shape (n, 7); NaN
    where a run diverged."""
    n = len(runs[TABLE2_REFERENCES[0]])
    simulated = np.full((n, len(TABLE2_COLUMNS)), np.nan)
    for j, col in enumerate(TABLE2_COLUMNS):
        key, metric = TABLE2_SOURCES[col]
        for i, run in enumerate(runs[key]):
            m = run.metrics
            value = m.rms_error_nm if metric == "rms" else m.max_error_nm
            simulated[i, j] = np.nan if value is None else value
    return simulated


def table2(controllers: list[tuple[str, str, ResetSystem, Plant]], experiment: Experiment,
           seed: int | None = None, truth: Plant | None = None, model: Plant | None = None,
           references: dict | None = None, feedforward: dict | None = None) -> Table2Values:
    """Run every controller on references 1, 2, 3 and steady state; build Table II.

    Parameters
    ----------
    controllers : list of (name, label, compiled controller, plant)
        ``label`` is matched against :data:`PAPER_TABLE2`; ``plant`` is the one the controller
        was designed on (used when the experiment names no plants).
    experiment : Experiment
        Must define references ``"1"``, ``"2"``, ``"3"`` and ``"steady"``.
    seed : int, optional
    truth : Plant, optional
        The plant simulated (default: ``experiment.truth``, else each controller's plant).
    model : Plant, optional
        The plant the feedforward inverts (default: ``experiment.model``, else each
        controller's plant).
    references : dict, optional
        Precomputed :func:`table2_references`.
    feedforward : dict, optional
        Cache of feedforward signals keyed by (model key, reference), filled as computed.
    """
    refs = table2_references(experiment) if references is None else references
    runs: dict[str, list[RunResult]] = {k: [] for k in TABLE2_REFERENCES}
    ff_cache = {} if feedforward is None else feedforward
    truth = truth if truth is not None else experiment.truth
    model = model if model is not None else experiment.model
    for name, label, system, plant in controllers:
        simulated_plant = truth if truth is not None else plant
        ff_plant = model if model is not None else plant
        loop = analyse_loop(simulated_plant, system, experiment)
        for k in TABLE2_REFERENCES:
            ff = cached_feedforward(ff_cache, ff_plant, experiment, refs, k)
            runs[k].append(run_controller(name, system, simulated_plant, experiment, refs[k],
                                          seed, label, ff, loop=loop))
    simulated = table2_values(runs)
    labels = tuple(label for _, label, _, _ in controllers)
    paper = np.array([paper_row(lab) for lab in labels], dtype=float)
    taus = np.array([kendall_tau(simulated[:, j], paper[:, j])
                     for j in range(len(TABLE2_COLUMNS))])
    return Table2Values(labels, simulated, paper, taus, runs)


#: the old name of :class:`Table2Values` (campaigns and tests import it)
Table2Result = Table2Values
