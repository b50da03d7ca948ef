"""Figures of closed-loop simulations: tracking errors, step responses (Fig. 8), Table II.

Plot functions take result objects from :mod:`cloc_cli.simulation`, draw on given axes (or a new
figure) and return the figure; they never save. Time is in ms, positions in um, errors in nm.
"""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

from ..simulation.runs import RunResult
from ..simulation.table2 import TABLE2_COLUMNS, Table2Result

#: Table II columns in words (panel titles)
COLUMN_TITLES = {
    "ref1_rms_nm": "reference 1, RMS error [nm]", "ref1_max_nm": "reference 1, max error [nm]",
    "ref2_rms_nm": "reference 2, RMS error [nm]", "ref2_max_nm": "reference 2, max error [nm]",
    "ref3_rms_nm": "reference 3, RMS error [nm]", "ref3_max_nm": "reference 3, max error [nm]",
    "steady_max_nm": "steady state (2 um noise), max error [nm]",
}


def _run_note(run: RunResult) -> str:
    m = run.metrics
    if m.status == "diverged":
        return f"diverged at {m.diverged_at_s * 1e3:.4g} ms"
    note = f"RMS {m.rms_error_nm:.4g} nm, max {m.max_error_nm:.4g} nm"
    if m.saturated_fraction:
        note += f", command clipped {100 * m.saturated_fraction:.3g} %"
    return note


#: error units of the tracking figure: (name, metres per unit), smallest first
ERROR_UNITS = (("nm", 1e-9), ("um", 1e-6), ("mm", 1e-3), ("m", 1.0))


def error_unit(peak_m: float) -> tuple[str, float]:
    """The unit in which ``peak_m`` (m) reads with at most 3 digits before the point."""
    for name, scale in ERROR_UNITS:
        if peak_m < 1e3 * scale:
            return name, scale
    return ERROR_UNITS[-1]


def plot_tracking(runs: list[RunResult], axes=None, title: str | None = None,
                  command_unit: str | None = None):
    """Error ``r - y_q`` over time (ms), one panel per controller with a shared y axis, under
    the reference (um) when it moves, above the commands.

    Parameters
    ----------
    runs : list of RunResult
        Runs on the same reference. A diverged run is drawn up to the sample where it diverged
        (a cross marks the end) and does not set the shared error scale.
    axes : sequence of Axes, optional
        A reference axes when the reference moves, ``len(runs)`` error axes, one command axes.
    title : str, optional
        Figure title (say which plant and reference).
    command_unit : str, optional
        The plant's input unit (command axis label).

    Notes
    -----
    The error unit (nm, um, mm, m) is chosen so that the largest error of the runs that did not
    diverge reads with at most 3 digits before the point. The command panel draws each run's
    applied command, the clipped samples as dots and the actuator limits as dashed lines.
    """
    ref = runs[0].reference if runs else None
    moving = ref is not None and bool(np.ptp(ref.r) > 0)
    n = len(runs) + (1 if moving else 0) + 1
    if axes is None:
        fig, axes = plt.subplots(n, 1, figsize=(9, 1.6 + 1.45 * n), sharex=True, squeeze=False)
        axes = list(axes[:, 0])
        first_err = 1 if moving else 0
        for ax in axes[first_err + 1:-1]:
            ax.sharey(axes[first_err])
    else:
        axes = list(np.ravel(axes))
        fig = axes[0].figure
    if moving:
        ax_r, err_axes, ax_u = axes[0], axes[1:-1], axes[-1]
        ax_r.plot(ref.t * 1e3, ref.r * 1e6, color="k", lw=1.0)
        ax_r.set_ylabel("reference [um]")
        ax_r.set_title(f"reference {ref.name}", fontsize=9, loc="left")
        ax_r.grid(True, alpha=0.3)
    else:
        err_axes, ax_u = axes[:-1], axes[-1]
    ok = [run.result.e for run in runs if not run.result.diverged and run.result.e.size]
    peak = max((float(np.max(np.abs(e))) for e in ok), default=0.0)
    if not ok:
        peak = max((float(np.max(np.abs(run.result.e))) for run in runs if run.result.e.size
                    and np.all(np.isfinite(run.result.e))), default=0.0)
    unit, scale = error_unit(peak)
    for i, (run, ax) in enumerate(zip(runs, err_axes, strict=False)):
        s = run.result
        color = f"C{i % 10}"
        ax.plot(s.t * 1e3, s.e / scale, lw=0.6, color=color)
        if s.diverged and s.t.size:
            shown = float(np.clip(s.e[-1] / scale, -1.1 * max(peak / scale, 1.0),
                                  1.1 * max(peak / scale, 1.0))) if ok else s.e[-1] / scale
            ax.plot([s.t[-1] * 1e3], [shown], "x", color="k", ms=7, mew=1.5)
        ax.set_title(f"{run.label}: {_run_note(run)}", fontsize=9, loc="left")
        ax.set_ylabel(f"error [{unit}]")
        ax.grid(True, alpha=0.3)
    if ok and len(ok) < len(runs) and err_axes:  # keep diverged runs from setting the scale
        pad = max(peak / scale, 1.0) * 1.15
        err_axes[0].set_ylim(-pad, pad)
    _plot_commands(runs, ax_u, command_unit)
    axes[-1].set_xlabel("time [ms]")
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return fig


def _plot_commands(runs: list[RunResult], ax, unit: str | None = None) -> None:
    """Applied commands, clipped samples and the actuator limits on ``ax``."""
    sat = next((run.result.saturation for run in runs if run.result.saturation is not None),
               None)
    for i, run in enumerate(runs):
        s = run.result
        color = f"C{i % 10}"
        ax.plot(s.t * 1e3, s.u, lw=0.7, color=color, label=run.label)
        clipped = s.clipped
        if np.any(clipped):
            ax.plot(s.t[clipped] * 1e3, s.u[clipped], ".", ms=2.5, color=color)
    if sat is not None:
        for lim in sat:
            ax.axhline(lim, color="r", ls="--", lw=0.9)
        lo, hi = sat
        span = hi - lo
        ax.set_ylim(lo - 0.15 * span, hi + 0.15 * span)  # demands beyond the limits run off
        ax.set_title(f"command applied (dashed red: the limits [{lo:g}, {hi:g}]; dots: clipped "
                     "samples, where the demand was beyond the limit)", fontsize=9, loc="left")
    else:
        ax.set_title("command (no actuator limit in this experiment)", fontsize=9, loc="left")
    ax.set_ylabel(f"command [{unit}]" if unit else "command")
    ax.grid(True, alpha=0.3)


def plot_step_responses(runs: list[RunResult], ax=None, title: str | None = None):
    """Step responses (true position, um, over ms) of several controllers (paper Fig. 8); the
    legend sits outside the data, to the right."""
    if ax is None:
        fig, ax = plt.subplots(figsize=(10, 5))
    else:
        fig = ax.figure
    if runs:
        ref = runs[0].reference
        ax.plot(ref.t * 1e3, ref.r * 1e6, "k--", lw=1.0, label="reference")
    for run in runs:
        s = run.result
        tag = f" (diverged at {s.diverged_at * 1e3:.4g} ms)" if s.diverged else ""
        ax.plot(s.t * 1e3, s.y * 1e6, lw=1.2, label=run.label + tag)
    ok = [run.result.y for run in runs if not run.result.diverged]
    if ok and len(ok) < len(runs):  # keep diverged curves from setting the scale
        lo = min(float(np.min(y)) for y in ok) * 1e6
        hi = max(float(np.max(y)) for y in ok) * 1e6
        pad = 0.15 * max(hi - lo, 1e-3)
        ax.set_ylim(lo - pad, hi + pad)
    ax.set_xlabel("time [ms]")
    ax.set_ylabel("position [um]")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, borderaxespad=0.0)
    ax.set_title(title or "Step responses")
    fig.tight_layout()
    return fig


def _short(label: str) -> str:
    """``"CgLp-PID (GFORE) realisable"`` -> ``"CgLp-PID realisable"`` (tick labels)."""
    import re

    return re.sub(r" \([^)]*\)", "", label)


def plot_table2(table: Table2Result, axes=None, title: str | None = None,
                simulated_label: str = "simulated"):
    """Simulated vs published Table II: a 2 x 4 grid, one bar panel per column (nm), the legend
    in the eighth cell.

    Parameters
    ----------
    table : Table2Result
    axes : sequence of 8 Axes, optional
        Seven panels and the legend cell.
    title : str, optional
    simulated_label : str
        Legend text of the simulated bars (say which plant).
    """
    ncol = len(TABLE2_COLUMNS)
    if axes is None:
        fig, grid = plt.subplots(2, 4, figsize=(14, 7.5))
        axes = list(grid.ravel())
    else:
        axes = list(np.ravel(axes))
        fig = axes[0].figure
    x = np.arange(len(table.controllers))
    names = [_short(c) for c in table.controllers]
    handles = None
    for j, ax in enumerate(axes[:ncol]):
        sim = table.simulated[:, j]
        pap = table.paper[:, j]
        b1 = ax.bar(x - 0.2, np.nan_to_num(sim, nan=0.0), 0.4, color="C0")
        b2 = ax.bar(x + 0.2, np.nan_to_num(pap, nan=0.0), 0.4, color="C7")
        handles = (b1, b2)
        for i in np.nonzero(~np.isfinite(sim))[0]:
            ax.text(x[i] - 0.2, 0, "diverged", rotation=90, ha="center", va="bottom",
                    fontsize=8)
        tau = table.kendall_tau[j]
        tau_text = "undefined" if not np.isfinite(tau) else f"{tau:+.2f}"
        ax.set_title(f"{COLUMN_TITLES[TABLE2_COLUMNS[j]]}\nKendall tau vs paper: {tau_text}",
                     fontsize=9)
        ax.set_xticks(x)
        ax.set_xticklabels(names, rotation=30, ha="right", fontsize=8)
        ax.grid(True, axis="y", alpha=0.3)
        ax.set_ylabel("error [nm]", fontsize=8)
    legend_ax = axes[ncol] if len(axes) > ncol else None
    if legend_ax is not None:
        legend_ax.axis("off")
        if handles is not None:
            legend_ax.legend(handles, [simulated_label, "paper (stage)"], loc="center",
                             fontsize=10, frameon=False)
    if title:
        fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    return fig
