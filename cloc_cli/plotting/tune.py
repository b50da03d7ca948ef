"""Figures of ``cloc tune``: DF vs complex-order target, objective landscape, CgLp DF.

Each function takes result objects from :mod:`cloc_cli.tuning`, draws on new axes and returns the
figure; nothing is saved here. Bode plots in Hz and degrees on log frequency axes.
"""

from __future__ import annotations

import math

import matplotlib.pyplot as plt
import numpy as np

from ..tuning.cglp_design import CglpCurves
from ..tuning.model import CONSTRAINT_OFFSET
from ..tuning.run import DfComparison, TuneResult
from . import _style


def _phase_deg(values: np.ndarray) -> np.ndarray:
    return np.degrees(np.unwrap(np.angle(values)))


def plot_df_vs_target(comp: DfComparison, title: str = "", axes=None):
    """Bode plot (gain dB, phase deg vs Hz) of the DF curves and the aligned ideal target.

    Parameters
    ----------
    comp : DfComparison
    axes : pair of matplotlib axes, optional
    """
    if axes is None:
        fig, axes = plt.subplots(2, 1, sharex=True, figsize=(7.5, 6.5))
    else:
        fig = axes[0].figure
    ax_m, ax_p = axes
    f = comp.freq_hz
    styles = ["-", "--", ":", "-."]
    for k, (label, G) in enumerate(comp.responses.items()):
        ax_m.semilogx(f, 20 * np.log10(np.abs(G)), styles[k % 4], label=label)
        ax_p.semilogx(f, _phase_deg(G), styles[k % 4], label=label)
    ax_m.semilogx(f, 20 * np.log10(np.abs(comp.target)), "k-", lw=0.8, alpha=0.7,
                  label=comp.target_label)
    ph_t = _phase_deg(comp.target)
    # keep the target's phase on the tuned curve's branch at the band centre
    first = next(iter(comp.responses.values()))
    ph_first = _phase_deg(first)
    centre = np.argmin(np.abs(np.log(f) - 0.5 * np.log(comp.band_hz[0] * comp.band_hz[1])))
    ph_t += 360.0 * np.round((ph_first[centre] - ph_t[centre]) / 360.0)
    ax_p.semilogx(f, ph_t, "k-", lw=0.8, alpha=0.7, label="target")
    centre_hz = float(np.sqrt(comp.band_hz[0] * comp.band_hz[1]))
    band = f"band {_style.hz(comp.band_hz[0])} - {_style.hz(comp.band_hz[1])}"
    for i, ax in enumerate(axes):
        _style.mark_band(ax, comp.band_hz, band if i == 0 else None)
        _style.mark_frequency(ax, centre_hz, f"target aligned at {_style.hz(centre_hz)}"
                              if i == 0 else None)
        _style.style_axes(ax)
    lo, hi = np.nanmin(ph_first) - 60, np.nanmax(ph_first) + 60
    ax_p.set_ylim(lo, hi)
    ax_m.set_ylabel(_style.label("DF magnitude", "dB"))
    ax_p.set_ylabel(_style.label("DF phase", "deg"))
    ax_p.set_xlabel(_style.FREQ_LABEL)
    _style.legend(ax_m, fontsize=7)
    ax_m.set_title(title or "CLOC filter DF vs complex-order target (band shaded)")
    fig.tight_layout()
    return fig


def plot_landscape(result: TuneResult, ax=None):
    """Objective slices through the grid optimum: one panel per pair ``(gamma_i, gamma_j)``
    (a curve for ``N = 1``), log colour scale, grid and refined optima marked; points that
    violate a loop constraint blank; the solution family and the tuned choice projected."""
    slices = result.slices
    n = len(slices)
    if ax is not None and n == 1:
        axes = [ax]
        fig = ax.figure
    else:
        cols = min(3, n)
        rows = -(-n // cols)
        fig, axs = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.8 * rows), squeeze=False)
        axes = list(axs.ravel())
        for extra in axes[n:]:
            extra.set_visible(False)
    best_g = result.best_grid.gammas
    best_r = result.best_refined.gammas
    for a, s in zip(axes, slices, strict=False):
        # points that violate a loop constraint carry CONSTRAINT_OFFSET + violation: blank
        obj = np.where(s.objective >= CONSTRAINT_OFFSET, np.nan, s.objective)
        if s.objective.ndim == 1:
            a.semilogy(s.values, obj, "-")
            a.axvline(best_r[0], color="r", lw=0.8, label="refined")
            a.set_xlabel("gamma_1")
            a.set_ylabel("objective J")
            a.legend(fontsize=7, loc="best")
            continue
        z = np.log10(obj)
        extent = (s.values[0], s.values[-1], s.values[0], s.values[-1])
        a.set_facecolor("white")
        im = a.imshow(z.T, origin="lower", extent=extent, aspect="auto", cmap="viridis")
        if result.family is not None:
            fam = result.family.columns
            a.plot(fam[f"gamma_{s.i + 1}"], fam[f"gamma_{s.j + 1}"], ".", color="0.85", ms=1.5,
                   label="solution family (projected)")
        if result.reference is not None:
            ref = result.reference.gammas
            a.plot(ref[s.i], ref[s.j], "o", mfc="none", mec="orange", mew=1.5, ms=9,
                   label="reference (projected)", zorder=4)
        a.plot(best_g[s.i], best_g[s.j], "P", mfc="white", mec="k", ms=10, label="best grid",
               zorder=5)
        a.plot(best_r[s.i], best_r[s.j], "*", mfc="red", mec="k", ms=13, label="refined",
               zorder=6)
        if result.chosen is not None:
            a.plot(result.chosen.gammas[s.i], result.chosen.gammas[s.j], "s", mfc="none",
                   mec="magenta", mew=2, ms=11, label="tuned (family choice)", zorder=7)
        a.set_xlabel(f"gamma_{s.i + 1}")
        a.set_ylabel(f"gamma_{s.j + 1}")
        fig.colorbar(im, ax=a, label="log10 J")
        blank = int(np.count_nonzero(~np.isfinite(z)))
        if blank:
            a.text(0.01, 0.99, f"white: {100 * blank / z.size:.0f} % invalid\n(DF not valid or "
                   "a loop\nconstraint violated)", transform=a.transAxes, va="top", ha="left",
                   fontsize=6, bbox=dict(facecolor="white", edgecolor="0.5", alpha=0.9))
        handles, labels = a.get_legend_handles_labels()
    if n and slices[0].objective.ndim == 2:
        # one legend for every panel, below them (off the data)
        fig.legend(handles, labels, loc="lower center", ncol=min(5, len(labels)), fontsize=7,
                   frameon=False)
    fig.suptitle(f"objective J, slices through the grid optimum (step {result.step:g}); white: "
                 "no valid DF or a loop constraint violated")
    fig.tight_layout(rect=(0, 0.07, 1, 1))
    return fig


def plot_cglp(curves: CglpCurves, ax=None):
    """Bode plot of a designed CgLp's DF and its linear base; the design frequency marked."""
    if ax is None:
        fig, (ax_m, ax_p) = plt.subplots(2, 1, sharex=True, figsize=(7, 5.5))
    else:
        ax_m, ax_p = ax
        fig = ax_m.figure
    d = curves.design
    f = curves.freq_hz
    for G, label, st in ((curves.df, "DF", "-"), (curves.linear, "base linear", "--")):
        ax_m.semilogx(f, 20 * np.log10(np.abs(G)), st, label=label)
        ax_p.semilogx(f, _phase_deg(G), st, label=label)
    for i, a in enumerate((ax_m, ax_p)):
        _style.mark_frequency(a, d.f_ralpha_hz, f"f_ralpha = {_style.hz(d.f_ralpha_hz)} "
                              "(reset lag corner)" if i == 0 else None, color="0.6", ls="--")
        _style.mark_frequency(a, d.f_r_hz, f"f_r = {_style.hz(d.f_r_hz)} (lead corner)"
                              if i == 0 else None, color="0.35", ls=":")
        if d.at_hz is not None:
            lead = "" if d.phase_lead_deg is None else f", DF lead {d.phase_lead_deg:.1f} deg"
            _style.mark_frequency(a, d.at_hz, f"design frequency {_style.hz(d.at_hz)}{lead}"
                                  if i == 0 else None, color="r", ls="-")
        _style.style_axes(a)
    ax_m.set_ylabel(_style.magnitude_label())
    ax_p.set_ylabel(_style.PHASE_LABEL)
    ax_p.set_xlabel(_style.FREQ_LABEL)
    _style.legend(ax_m, fontsize=7)
    ax_m.set_title(f"CgLp (order {d.order}): gamma = {d.gamma:.4g}, f_ralpha = "
                   f"{d.f_ralpha_hz:.4g} Hz, f_r = {d.f_r_hz:.4g} Hz")
    fig.tight_layout()
    return fig


def plot_front(design, axes=None):
    """The design front: DF phase slope at crossover against the peak command of the closed-loop
    runs (maximum over the Table II runs and the plant family; a run that diverged counts up to
    where it stopped) and against ``|L1|`` at the low frequency (every DF candidate). Realisable
    points filled green, simulated but not realisable red crosses, DF-only hollow grey (right
    panel only: their peak command is unknown); the chosen design ringed; the Pareto front of the
    simulated points, the target slope and the command limit drawn."""
    if axes is None:
        fig, axes = plt.subplots(1, 2, figsize=(11, 4.6))
    else:
        fig = axes[0].figure
    ax_u, ax_g = axes
    cands = design.candidates
    groups = (
        ("DF candidate, not simulated", [c for c in cands if not c.simulated],
         dict(marker="o", mfc="none", mec="0.6", ls="", ms=4)),
        ("simulated, not realisable", [c for c in cands if c.simulated and not c.realisable],
         dict(marker="x", color="tab:red", ls="", ms=7)),
        ("realisable on the family", [c for c in cands if c.realisable],
         dict(marker="o", color="tab:green", ls="", ms=7)),
    )
    for label, cs, st in groups:
        if not cs:
            continue
        ax_g.plot([c.low_frequency_gain_db for c in cs], [c.phase_slope for c in cs],
                  label=f"{label} ({len(cs)})", **st)
        sim = [c for c in cs if c.simulated and c.peak_command is not None]
        if sim:
            ax_u.plot([c.peak_command for c in sim], [c.phase_slope for c in sim], **st)
    c = design.chosen
    if c is not None:
        if c.peak_command is not None:
            ax_u.plot([c.peak_command], [c.phase_slope], "s", mfc="none", mec="k", mew=2,
                      ms=12, zorder=5)
        ax_g.plot([c.low_frequency_gain_db], [c.phase_slope], "s", mfc="none", mec="k", mew=2,
                  ms=12, label="chosen", zorder=5)
    front = sorted((k for k in cands if k.on_front), key=lambda k: k.phase_slope)
    if front:
        ax_u.plot([k.peak_command for k in front], [k.phase_slope for k in front], "-",
                  color="0.3", lw=0.8, label="Pareto front (simulated)")
    for a in axes:
        if design.target_slope is not None:
            a.axhline(design.target_slope, color="tab:blue", ls="--", lw=1,
                      label=f"target {design.target_slope:g} deg/dec" if a is ax_u else None)
        a.set_ylabel("DF phase slope at crossover (deg/dec)")
        _style.style_axes(a)
    if math.isfinite(design.limit):
        ax_u.axvline(design.limit, color="k", ls=":", lw=1,
                     label=f"command limit {design.limit:g}")
    ax_u.set_xscale("log")
    ax_u.set_xlabel("peak |command| over the Table II runs and plants")
    ax_g.set_xlabel(f"|L1| at {design.problem.design.low_frequency_hz:g} Hz (dB)")
    handles, labels = [], []
    for a in axes:
        h, lab = a.get_legend_handles_labels()
        handles += h
        labels += lab
    fig.legend(handles, labels, loc="lower center", ncol=4, fontsize=7, frameon=False)
    fig.suptitle(f"{design.problem.name}: design front on {design.experiment} "
                 f"({design.simulations} closed-loop simulations, {design.plants} plants)",
                 fontsize=9)
    fig.tight_layout(rect=(0, 0.12, 1, 1))
    return fig
