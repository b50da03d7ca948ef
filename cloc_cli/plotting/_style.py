"""One figure style for every plotting module: axis labels with units in brackets (``[Hz]``,
``[dB]``, ``[deg]``, ``[ms]``), Bode axes, grids, legends, marked bands and frequencies.

Use these instead of hand-written labels so all figures read alike::

    fig, ax_mag, ax_ph = bode_axes(ax)
    ...
    finish_bode(ax_mag, ax_ph, "title", magnitude_unit="V/um")
    mark_band(ax_ph, (f_l, f_h), "CRONE band 11.2-1124 Hz")
"""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
from matplotlib import rcParams
from matplotlib.artist import Artist
from matplotlib.collections import LineCollection
from matplotlib.ticker import FuncFormatter, NullLocator

BAND_COLOR = "0.88"
FREQ_LABEL = "Frequency [Hz]"
PHASE_LABEL = "Phase [deg]"
LEGEND_FONTSIZE = "small"


def label(quantity: str, unit: str) -> str:
    """``"Quantity [unit]"``: the one way every axis names its unit."""
    return f"{quantity} [{unit}]"


def magnitude_label(unit: str = "") -> str:
    """``Magnitude [dB]`` for dimensionless values, ``Magnitude [dB re 1 V/um]`` otherwise."""
    return label("Magnitude", "dB" if unit in ("", "1") else f"dB re 1 {unit}")


#: Margins of a new figure (inches): room for the y label and tick labels on the left, the
#: x label below, the title above. A fixed layout: matplotlib's constrained layout measured
#: every tick label at every draw, two thirds of the time of these figures (issue 23).
MARGINS_IN = {"left": 0.9, "right": 0.2, "bottom": 0.55, "top": 0.4}
#: Gap between stacked axes (inches): the upper one's x tick labels are hidden (shared x).
GAP_IN = 0.15


def new_figure(nrows: int = 1, figsize=(7.5, 4.0), sharex: bool = True):
    """``(figure, axes)``: ``nrows`` stacked axes on a fixed layout of :data:`MARGINS_IN`."""
    fig, axes = plt.subplots(nrows, 1, sharex=sharex, figsize=figsize, squeeze=False)
    w, h = figsize
    m = MARGINS_IN
    body = h - m["bottom"] - m["top"]
    fig.subplots_adjust(left=m["left"] / w, right=1 - m["right"] / w, bottom=m["bottom"] / h,
                        top=1 - m["top"] / h,
                        hspace=GAP_IN * nrows / max(body - GAP_IN * (nrows - 1), 1e-3))
    return fig, list(axes[:, 0])


def bode_axes(ax=None, figsize=(7.5, 6.0)):
    """``(figure, magnitude axes, phase axes)``: the given pair or a new shared-x figure."""
    if ax is None:
        fig, (ax_mag, ax_ph) = new_figure(2, figsize)
        return fig, ax_mag, ax_ph
    ax_mag, ax_ph = ax
    return ax_mag.figure, ax_mag, ax_ph


GRID = {"alpha": 0.3, "lw": 0.5}


class _MinorLogGrid(Artist):
    """The minor grid of a log x axis (2..9 x each decade of the current view) as one line
    collection: matplotlib's minor ticks build five artists per tick (marks, gridline, two
    labels), about 40 % of a Bode figure's drawing time (issue 23)."""

    def __init__(self, ax):
        super().__init__()
        self._ax = ax
        self.set_zorder(0.5)  # under the lines, like the grid
        self.set_in_layout(False)

    def draw(self, renderer):
        lo, hi = sorted(self._ax.get_xlim())
        if not (lo > 0 and np.isfinite(hi)) or not self.get_visible():
            return
        decades = np.arange(np.floor(np.log10(lo)), np.ceil(np.log10(hi)) + 1)
        x = (10.0 ** decades[:, None] * np.arange(2, 10)[None, :]).ravel()
        x = x[(x > lo) & (x < hi)]
        if x.size > 2000:  # a view over hundreds of decades: no minor grid
            return
        color = rcParams["grid.color"]
        lines = LineCollection([[(v, 0.0), (v, 1.0)] for v in x], colors=color,
                               linewidths=GRID["lw"], alpha=GRID["alpha"],
                               transform=self._ax.get_xaxis_transform())
        lines.set_figure(self._ax.figure)
        lines.draw(renderer)


_SUPERSCRIPT = str.maketrans("-0123456789", "\u207b\u2070\u00b9\u00b2\u00b3\u2074\u2075\u2076"
                             "\u2077\u2078\u2079")


def _log_tick_label(x: float, pos=None) -> str:
    """``10\u00b3``-style label of a decade in plain text (unicode superscripts: matplotlib's
    default log labels are mathtext, whose parser was a third of a Bode figure's drawing time,
    issue 23); ``%g`` for a tick that is not a decade."""
    if not (x > 0 and np.isfinite(x)):
        return ""
    k = round(float(np.log10(x)))
    if abs(x - 10.0 ** k) <= 1e-9 * x:
        return "10" + str(k).translate(_SUPERSCRIPT)
    return f"{x:g}"


def style_axes(ax, log_x: bool = True) -> None:
    """Log frequency axis (unless ``log_x`` is False) and the common grid: major lines from
    the ticks, the log axis' minor lines from one :class:`_MinorLogGrid` (no minor ticks),
    decade labels in plain text (:func:`_log_tick_label`)."""
    if log_x:
        ax.set_xscale("log")
        ax.xaxis.set_minor_locator(NullLocator())
        ax.xaxis.set_major_formatter(FuncFormatter(_log_tick_label))
        if not any(isinstance(a, _MinorLogGrid) for a in ax.artists):
            ax.add_artist(_MinorLogGrid(ax))
    ax.grid(True, which="major", **GRID)


def legend(ax, **kwargs) -> None:
    """The common legend (only when something is labelled)."""
    if ax.get_legend_handles_labels()[0]:
        ax.legend(**{"loc": "best", "fontsize": LEGEND_FONTSIZE, **kwargs})


def finish_bode(ax_mag, ax_ph, title: str = "", magnitude_unit: str = "") -> None:
    """Labels ``Magnitude [dB ...]``, ``Phase [deg]``, ``Frequency [Hz]``; log axes, grids, the
    legend on the magnitude axes and the title."""
    ax_mag.set_ylabel(magnitude_label(magnitude_unit))
    ax_ph.set_ylabel(PHASE_LABEL)
    ax_ph.set_xlabel(FREQ_LABEL)
    for a in (ax_mag, ax_ph):
        style_axes(a)
    legend(ax_mag)
    if title:
        ax_mag.set_title(title)


def tight_frequency(ax, *curves) -> None:
    """x limits to the frequencies where any of ``curves`` (pairs ``(f_hz, y)``) is finite:
    no axis extends over a range without data (e.g. outside a measured FRF)."""
    lo, hi = np.inf, -np.inf
    for f, y in curves:
        ok = np.isfinite(np.asarray(y, dtype=float))
        if ok.any():
            lo, hi = min(lo, float(np.min(f[ok]))), max(hi, float(np.max(f[ok])))
    if np.isfinite(lo) and hi > lo:
        ax.set_xlim(lo, hi)


def mark_band(ax, band_hz, text: str | None = None) -> None:
    """Grey band over ``band_hz = (f_lo, f_hi)``, in the legend as ``text``."""
    ax.axvspan(band_hz[0], band_hz[1], color=BAND_COLOR, zorder=0, label=text)


def mark_frequency(ax, f_hz: float, text: str | None = None, color: str = "0.35",
                   ls: str = ":") -> None:
    """Vertical line at ``f_hz``, in the legend as ``text``."""
    ax.axvline(f_hz, color=color, ls=ls, lw=1.0, label=text)


def hz(f_hz: float) -> str:
    """A frequency for a legend: ``150 Hz``, ``11.24 Hz``."""
    return f"{f_hz:.4g} Hz"
