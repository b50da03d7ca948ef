"""``cloc table2`` as one library call: :func:`table2` -> :class:`Table2Result`.

Example
-------
>>> import cloc_cli
>>> res = cloc_cli.table2()       # the five paper controllers on the testbed  # doctest: +SKIP
>>> res.rows("kendall_tau.csv")                                                   # doctest: +SKIP
>>> res.save("results")                  # results/table2/                        # doctest: +SKIP
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from ..arguments import check_seed
from ._result import ArtifactMap, Result, csv, png
from .simulate import (
    demand_warnings,
    load_experiment_arg,
    load_loop_controllers,
    loop_plants,
    plant_text,
    run_warnings,
)


@dataclass(repr=False)
class Table2Result(Result):
    """Table II simulated beside the paper's.

    Attributes
    ----------
    table : cloc_cli.simulation.table2.Table2Values
        ``controllers``, ``simulated`` (n, 7) nm, ``paper`` (n, 7), ``kendall_tau`` (7,),
        ``runs`` (reference -> list of RunResult).
    experiment : Experiment
    where : str
        Which plant the loop ran on, in words.
    """

    command = "table2"
    main_table = "table2.csv"
    table: Any = None
    experiment: Any = None
    where: str = ""
    kp: dict = field(default_factory=dict)

    def artifacts(self) -> ArtifactMap:
        from ..io.formats import simulate as fmt

        t = self.table
        out = ArtifactMap("cloc table2")
        out["table2.csv"] = csv(fmt.TABLE2_FILE_COLUMNS, fmt.table2_rows(t, self.kp_rows()))
        out["table2_vs_paper.csv"] = csv(fmt.table2_vs_paper_columns(),
                                         fmt.table2_vs_paper_rows(t))
        out["kendall_tau.csv"] = csv(fmt.KENDALL_COLUMNS, fmt.kendall_rows(t))
        out["metrics.csv"] = csv(fmt.metrics_columns(), fmt.metrics_rows(fmt.all_runs(t),
                                                                         self.kp))
        out["table2_commands.csv"] = csv(("controller", "reference") + fmt.COMMAND_COLUMNS,
                                         fmt.command_rows(t))
        out["table2.png"] = png(lambda: self.plot())
        return out

    def kp_rows(self) -> list[dict]:
        """The K_p cells of each controller, in the table's order."""
        names = [rs.name for rs in next(iter(self.table.runs.values()))] \
            if self.table.runs else []
        return [self.kp.get(n, {}) for n in names]

    def kp_lines(self) -> list[str]:
        """One printed line per controller: the K_p it used and where it came from."""
        from ..io.formats.kp import kp_lines

        return kp_lines((lab, cells) for lab, cells in zip(self.table.controllers,
                                                           self.kp_rows(), strict=True) if cells)

    def plot(self, ax=None):
        """Simulated vs published Table II (``table2.png``; ``ax``: 8 axes)."""
        from ..plotting.simulate import plot_table2

        return plot_table2(self.table, axes=ax, title=(
            f"Table II: simulated {self.where} ({self.experiment.name}) vs the paper's stage"),
            simulated_label=f"simulated {self.where}")

    def printed_tables(self) -> list[tuple[str, tuple, list]]:
        """(title, columns, rows) of each table the CLI prints."""
        from ..io.formats import simulate as fmt
        from ..simulation.table2 import TABLE2_COLUMNS

        t = self.table
        return [
            (f"cloc table2: simulated {self.where} ({self.experiment.name}), nm",
             ("controller",) + TABLE2_COLUMNS, fmt.table2_print_rows(t)),
            ("command: status, peak demand |u| (clipped samples)",
             ("controller", "ref 1", "ref 2", "ref 3", "steady"), fmt.command_print_rows(t)),
            ("Table II of the paper (stage), nm", ("controller",) + TABLE2_COLUMNS,
             fmt.paper_print_rows(t)),
            ("Kendall tau (simulated vs paper ordering)", ("column", "kendall_tau"),
             [[r["column"], r["kendall_tau"]] for r in fmt.kendall_rows(t)]),
        ]

    def _repr_fields(self) -> str:
        n_div = len(self.table.diverged())
        return (f"{len(self.table.controllers)} controllers, {self.experiment.name}, "
                f"{n_div} diverged runs")


def table2(controllers: Sequence | None = None, *, experiment=None, seed: int | None = None,
           plant=None, resolve_kp: bool = False) -> Table2Result:
    """Table II: controllers on references 1, 2, 3 and steady state, beside the paper's.

    Parameters
    ----------
    controllers : sequence of (path or Controller), optional
        Controller specs or objects (default: the five paper controllers); a name starting with
        a paper row's (``"CLOC-PI 1 ..."``) is compared with that row.
    experiment : path or Experiment, optional
        Experiment spec (``--experiment``; default the +-10 V testbed); it must define the
        references ``1``, ``2``, ``3`` and ``steady``.
    seed : int, optional
        Sensor-noise seed (``--seed``; default: the experiment's).
    plant : path, Plant or python-control system, optional
        Design model (``--plant``; overrides the experiment's ``plant.model`` and the specs'
        own).
    resolve_kp : bool
        Re-solve ``kp: auto`` on that model (``--resolve-kp``); by default each controller
        keeps the K_p solved on its spec's own plant (``kp``, ``kp_unit``, ``kp_source`` in
        table2.csv and metrics.csv).

    Returns
    -------
    Table2Result
        ``.save(out)`` writes ``OUT/table2/``: table2.csv, table2_vs_paper.csv,
        kendall_tau.csv, metrics.csv, table2_commands.csv, table2.png.
    """
    from ..simulation import table2 as t2

    if seed is not None:
        seed = check_seed(seed)
    exp, _ = load_experiment_arg(experiment)
    entries, warnings, override, kp = load_loop_controllers(controllers, plant, exp, resolve_kp)
    truth, model = loop_plants(exp, override, entries)
    table = t2.table2(entries, exp, seed, truth=truth, model=model)
    runs = [r for rs in table.runs.values() for r in rs]
    refs = [rs[0].reference for rs in table.runs.values()]
    plants = [model] if model is not None else [e[3] for e in entries]
    return Table2Result(table=table, experiment=exp, where=plant_text(exp, truth), kp=kp,
                        warnings=warnings + run_warnings(runs)
                        + demand_warnings(exp, refs, plants))
