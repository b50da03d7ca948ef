"""Figures of ``cloc predict``: closed-loop sensitivities per harmonic, pseudo-sensitivity beside
the linear sensitivity, resets per period, and the validation errors.

Each function takes result objects of :mod:`cloc_cli.steady` (and ``axes=None``)
and returns the figure; nothing here saves.
"""

from __future__ import annotations

import matplotlib.pyplot as plt
import matplotlib.ticker
import numpy as np

from ..steady.prediction import SteadyStatePrediction
from ..steady.validation import Validation


def _db(x):
    """dB of ``|x|``; exact zeros (the higher harmonics of a linear loop) are not drawn."""
    x = np.abs(np.asarray(x))
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(x > 0, 20 * np.log10(np.where(x > 0, x, 1.0)), np.nan)


def plot_prediction(pred: SteadyStatePrediction, name: str = "", axes=None):
    """One loop: ``|E_n|`` per harmonic (exact solid, HOSISF dashed), peak error per unit and
    pseudo-sensitivity beside ``|S_lin|``, and resets per period (period-k rows marked).

    Every value is drawn as a point on its line, so that a single exact frequency (a row
    between HOSISF rows, or a run with ``--freq``) is visible; harmonics that are exactly zero
    (a linear loop) are left out and said so in the legend; a period-``k`` orbit's resets per
    period are ``m / k`` (``m`` resets over ``k`` input periods), annotated ``m/k``.

    Parameters
    ----------
    pred : SteadyStatePrediction
    name : str
        Title.
    axes : sequence of 3 matplotlib Axes, optional
    """
    if axes is None:
        fig, axes = plt.subplots(3, 1, figsize=(8, 10), sharex=True,
                                 gridspec_kw={"height_ratios": [3, 3, 2]})
    else:
        fig = axes[0].figure
    f = pred.freq_hz
    hs = pred.hosisf
    exact = pred.method == "exact"
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    ax = axes[0]
    for j, n in enumerate(pred.harmonics):
        c = colors[j % len(colors)]
        vals = np.where(exact, pred.error[:, j], np.nan)
        zero = bool(np.any(exact) and np.all(vals[exact] == 0))
        ax.semilogx(f, _db(vals), color=c, lw=1.4, marker="o", ms=3,
                    label=f"|S{n}| exact" + (" (0: linear loop)" if zero else ""))
        if n % 2 == 1 and n <= hs.harmonics.max() and not zero:
            ax.semilogx(f, _db(hs.harmonic(n)), color=c, lw=1.0, ls="--", marker="x", ms=3,
                        label=f"|S{n}| HOSISF")
    ax.set_ylabel("error harmonic per unit [dB]")
    ax.legend(fontsize=7, ncol=2, loc="best")
    ax = axes[1]
    ax.semilogx(f, _db(pred.linear_sensitivity), "k:", lw=1.2, label="|S| base linear")
    ax.semilogx(f, _db(np.where(exact, pred.peak_error, np.nan)), color=colors[0], lw=1.4,
                marker="o", ms=3, label="peak error per unit (exact)")
    ax.semilogx(f, _db(hs.peak_error), color=colors[1], lw=1.0, ls="--", marker="x", ms=3,
                label="pseudo-sensitivity (HOSISF)")
    ax.set_ylabel("per unit [dB]")
    ax.legend(fontsize=7, loc="best")
    ax = axes[2]
    ax.semilogx(f, pred.resets_per_period, ".-", color=colors[0], ms=3, lw=0.8,
                label="resets per period (exact)")
    sub = exact & (pred.period_multiple > 1)
    if np.any(sub):
        ax.semilogx(f[sub], pred.resets_per_period[sub], "rs", ms=5, mfc="none",
                    label="period-k orbit: m resets over k periods, m/k per period")
        for fi, k, r in zip(f[sub], pred.period_multiple[sub], pred.resets_per_period[sub],
                            strict=True):
            ax.annotate(f"{int(round(r * k))}/{k}", (fi, r), fontsize=6, xytext=(2, 4),
                        textcoords="offset points")
    ax.axhline(2, color="k", lw=0.6, ls=":")
    if np.any(exact) and np.all(pred.resets_per_period[exact] == 0):
        ax.text(0.5, 0.5, "no resets on the exact orbits (a linear loop)",
                transform=ax.transAxes, ha="center", va="center", fontsize=8)
    ax.set_yscale("log")
    ax.yaxis.set_major_formatter(matplotlib.ticker.ScalarFormatter())
    ax.set_ylabel("resets per input period")
    ax.set_xlabel("input frequency [Hz]")
    ax.legend(fontsize=7, loc="best")
    for a in axes:
        a.grid(True, which="both", alpha=0.3)
    if name:
        axes[0].set_title(f"{name}: closed-loop steady state ({pred.input} input)")
    fig.tight_layout()
    return fig


def plot_overview(preds, ax=None):
    """All loops: peak error per unit (exact where it answers) and ``|S_lin|``.

    Parameters
    ----------
    preds : sequence of (name, SteadyStatePrediction)
    """
    if ax is None:
        fig, axes = plt.subplots(2, 1, figsize=(8, 8), sharex=True)
    else:
        fig, axes = ax[0].figure, ax
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for i, (name, p) in enumerate(preds):
        c = colors[i % len(colors)]
        axes[0].semilogx(p.freq_hz, _db(p.peak_error), color=c, lw=1.3, marker="o", ms=2.5,
                         label=f"{name} peak")
        axes[0].semilogx(p.freq_hz, _db(p.linear_sensitivity), color=c, lw=0.8, ls=":")
        axes[1].semilogx(p.freq_hz, p.resets_per_period, ".-", color=c, ms=2, lw=0.8,
                         label=name)
    axes[0].set_ylabel("peak error per unit [dB] (dotted: |S| linear)")
    axes[1].axhline(2, color="k", lw=0.6, ls=":")  # two resets (also: a log axis of linear loops)
    axes[1].set_yscale("log")
    axes[1].yaxis.set_major_formatter(matplotlib.ticker.ScalarFormatter())
    axes[1].set_ylabel("resets per period")
    axes[1].set_xlabel("input frequency [Hz]")
    for a in axes:
        a.grid(True, which="both", alpha=0.3)
        a.legend(fontsize=7, loc="best")
    fig.tight_layout()
    return fig


def plot_validation(validations, axes=None):
    """Relative errors against the exact simulation, per loop and frequency.

    Top: ``|E_1|``; bottom: peak error. Exact path (circles), HOSISF (triangles; filled where
    the loop resets twice per period), ``cloc simulate`` at the validations' sample rates
    (lines: the first solid, the second dashed).

    Parameters
    ----------
    validations : sequence of Validation
    """
    if axes is None:
        fig, axes = plt.subplots(2, 1, figsize=(9, 8), sharex=True)
    else:
        fig = axes[0].figure
    from ..simulation.ideal import rate_label

    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    floor = 1e-16
    rates = tuple(dict.fromkeys(fs for v in validations for fs in v.sampled))
    labels = [rate_label(fs) for fs in rates]
    for i, v in enumerate(validations):
        c = colors[i % len(colors)]
        for ax, qty in zip(axes, ("e1_mag", "peak_error"), strict=True):
            for method, marker in (("exact", "o"), ("hosisf", "^")):
                rows = [r for r in v.rows if r["method"] == method and r["quantity"] == qty]
                if not rows:
                    continue
                f = np.array([r["freq_hz"] for r in rows])
                e = np.array([max(r["rel_error"] or 0.0, floor) for r in rows])
                two = np.array([r["resets_per_period"] == 2 and r["period_multiple"] == 1
                                for r in rows])
                label = f"{v.name} {method}" if qty == "e1_mag" else None
                ax.loglog(f[two], e[two], marker, color=c, ms=4, ls="none", label=label)
                ax.loglog(f[~two], e[~two], marker, color=c, ms=4, ls="none", mfc="none")
            rows = [r for r in v.rows if r["method"] == "exact" and r["quantity"] == qty]
            for key, ls in zip(labels, ("-", "--", ":", "-."), strict=False):
                key = f"rel_error_{key}"
                f = np.array([r["freq_hz"] for r in rows])
                e = np.array([np.nan if r.get(key) is None else max(r[key], floor) for r in rows])
                ax.loglog(f, e, ls, color=c, lw=0.7)
    axes[0].set_ylabel("|E1| relative error")
    axes[1].set_ylabel("peak error relative error")
    axes[1].set_xlabel("input frequency [Hz]")
    for ax, target in zip(axes, ((1e-6, 0.05), (1e-6, 0.10)), strict=True):
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_ylim(min(ax.get_ylim()[0], 0.3 * target[0]), max(ax.get_ylim()[1], 3 * target[1]))
        for t in target:
            ax.axhline(t, color="k", lw=0.6, ls=":")
        ax.grid(True, which="both", alpha=0.3)
    if axes[0].get_legend_handles_labels()[0]:
        axes[0].legend(fontsize=6, ncol=2, loc="best")
    else:  # no frequency reached a steady state in the exact simulation: no rows
        axes[0].text(0.5, 0.5, "no validation rows (no simulated steady state)",
                     transform=axes[0].transAxes, ha="center", va="center", fontsize=8)
    axes[0].set_title("against the exact simulation: o exact, ^ HOSISF (open: not two resets "
                      "per period);\nlines: cloc simulate at "
                      + ", ".join(f"{fs:g} Hz ({ls})" for fs, ls in
                                  zip(rates, ("solid", "dashed", "dotted", "dash-dot"),
                                      strict=False)),
                      fontsize=9)
    fig.tight_layout()
    return fig


__all__ = ["plot_prediction", "plot_overview", "plot_validation", "Validation"]
