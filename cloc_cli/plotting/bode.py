"""Figures in the paper's style: Bode in Hz and degrees, log frequency axes, legends.

Each function takes result objects and optional axes, draws, and returns the figure. None saves:
writing is :mod:`cloc_cli.io.artifacts`' job. Phases are the result objects' own (on the branch
of the low-frequency asymptote); magnitudes are labelled with the results' units. The style
(labels, grids, bands) is :mod:`cloc_cli.plotting._style`'s.
"""

from __future__ import annotations

import numpy as np

from ..analysis.bode import BodeData, ComplexOrderComparison
from ..model.df import HarmonicResponse
from . import _style


def plot_hosidf(response: HarmonicResponse, title: str = "", ax=None):
    """DF and HOSIDFs of one system (paper Fig. 2 style), magnitude in ``response.unit``.

    Parameters
    ----------
    response : HarmonicResponse
        E.g. :attr:`BodeData.controller_reported` (in the plant's units).
    title : str
    ax : (Axes, Axes), optional
        Magnitude and phase axes; new ones when omitted.
    """
    fig, ax_mag, ax_ph = _style.bode_axes(ax)
    f = response.freq_hz
    order = np.argsort(f)
    mags, phases = response.magnitude_db[order], response.phase_deg[order]
    curves = []
    for j, n in enumerate(response.harmonics):
        vals = response.values[order, j]
        if not np.any(np.abs(vals[np.isfinite(vals)]) > 0):
            continue  # even harmonics and linear systems: identically zero
        label = "DF (n = 1)" if n == 1 else f"HOSIDF n = {n}"
        ax_mag.plot(f[order], mags[:, j], label=label, lw=1.6 if n == 1 else 1.0)
        ax_ph.plot(f[order], phases[:, j], label=label, lw=1.6 if n == 1 else 1.0)
        curves.append((f[order], mags[:, j]))
    invalid = ~response.valid[order]
    if invalid.any():
        ax_mag.plot(f[order][invalid], np.zeros(invalid.sum()), "rx", ms=3,
                    label="DF assumptions fail")
    _style.finish_bode(ax_mag, ax_ph, title, magnitude_unit=response.unit)
    _style.tight_frequency(ax_mag, *curves)
    return fig


def plot_open_loops(data: list[BodeData], ax=None, title: str = "Open loop (DF)"):
    """First-harmonic open loops of several controllers on one Bode plot (inside a measured
    FRF's range: no axis over frequencies without data), with each loop's margins marked:
    the crossover (a dot on 0 dB, the phase there with a bar from -180 deg: the phase margin)
    and the gain margins (a bar from the magnitude at each -180 deg crossing to 0 dB: the gain
    increase, or the gain reduction of a conditionally stable loop, that brings it to 0 dB)."""
    fig, ax_mag, ax_ph = _style.bode_axes(ax)
    curves = []
    for d in data:
        if d.open_loop is None:
            continue
        f = d.open_loop.freq_hz
        order = np.argsort(f)
        mag = d.open_loop.magnitude_db[order, d.open_loop.index(1)]
        phase = d.open_loop.phase_deg[order, d.open_loop.index(1)]
        (line,) = ax_mag.plot(f[order], mag, label=_margins_label(d))
        ax_ph.plot(f[order], phase, color=line.get_color())
        curves.append((f[order], mag))
        _mark_margins(ax_mag, ax_ph, d, f[order], phase, line.get_color())
    ax_mag.axhline(0.0, color="k", lw=0.6)
    ax_ph.axhline(-180.0, color="k", lw=0.6)
    _style.finish_bode(ax_mag, ax_ph, title)
    # above 0 dB past the crossover an open loop has no data: the legend goes there
    _style.legend(ax_mag, loc="upper right", fontsize="x-small")
    _style.tight_frequency(ax_mag, *curves)
    return fig


def _margins_label(d: BodeData) -> str:
    s = d.summary
    parts = []
    if s.crossover_hz is not None:
        parts.append(f"f_c {s.crossover_hz:.4g} Hz")
    if s.phase_margin_deg is not None:
        parts.append(f"PM {s.phase_margin_deg:.1f} deg")
    if s.gain_margin_db is not None:
        parts.append(f"GM {s.gain_margin_db:.1f} dB at {s.gain_margin_freq_hz:.4g} Hz")
    if s.lower_gain_margin_db is not None:
        parts.append(f"lower GM {s.lower_gain_margin_db:.1f} dB at "
                     f"{s.lower_gain_margin_freq_hz:.4g} Hz")
    return f"{d.name} ({', '.join(parts)})" if parts else d.name


def _mark_margins(ax_mag, ax_ph, d: BodeData, f, phase, color) -> None:
    """Crossover and phase margin, gain margins of one loop (see :func:`plot_open_loops`)."""
    s = d.summary
    if s.crossover_hz is not None and s.phase_margin_deg is not None:
        fc = s.crossover_hz
        ax_mag.plot([fc], [0.0], "o", color=color, ms=4)
        ok = np.isfinite(phase)
        if ok.sum() >= 2 and f[ok][0] <= fc <= f[ok][-1]:
            # the drawn phase at f_c (on its branch): -180 + PM plus whole turns
            ph_c = float(np.interp(np.log(fc), np.log(f[ok]), phase[ok]))
            ref = ph_c - s.phase_margin_deg
            ax_ph.plot([fc, fc], [ref, ph_c], "-", color=color, lw=2.0, alpha=0.7)
            ax_ph.plot([fc], [ph_c], "o", color=color, ms=4)
    for gm, fg in ((s.gain_margin_db, s.gain_margin_freq_hz),
                   (s.lower_gain_margin_db, s.lower_gain_margin_freq_hz)):
        if gm is not None and fg is not None:
            ax_mag.plot([fg, fg], [-gm, 0.0], "-", color=color, lw=2.0, alpha=0.7)
            ax_mag.plot([fg], [-gm], "s", color=color, ms=4)


def plot_third_harmonic(data: list[BodeData], ax=None,
                        title: str = "Open-loop third harmonic normalised by the first"):
    """``|L_3(w)| / |L_1(w)|`` in dB for several controllers (linear ones are omitted)."""
    if ax is None:
        fig, (ax,) = _style.new_figure(1, (7.5, 4.0))
    else:
        fig = ax.figure
    curves = []
    for d in data:
        if d.open_loop is None or 3 not in d.open_loop.harmonics:
            continue
        L1 = d.open_loop.harmonic(1)
        L3 = d.open_loop.harmonic(3)
        if not np.any(np.abs(L3[np.isfinite(L3)]) > 0):
            continue
        f = d.open_loop.freq_hz
        order = np.argsort(f)
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio_db = 20 * np.log10(np.abs(L3[order]) / np.abs(L1[order]))
        ax.plot(f[order], ratio_db, label=d.name)
        curves.append((f[order], ratio_db))
    _style.style_axes(ax)
    ax.set_xlabel(_style.FREQ_LABEL)
    ax.set_ylabel(_style.label("|L3| / |L1|", "dB"))
    if curves:
        _style.legend(ax)
        _style.tight_frequency(ax, *curves)
    else:
        ax.text(0.5, 0.5, "no reset controller: no third harmonic", ha="center",
                transform=ax.transAxes)
    ax.set_title(title)
    return fig


def plot_complex_order(cmp: ComplexOrderComparison, ax=None, title: str | None = None):
    """A CLOC filter's DF beside the ideal complex-order target (Fig. 1/4 style): the grey band
    is the filter's CRONE band, the dotted line the frequency where the target is aligned to the
    DF in gain and phase (the band's geometric centre)."""
    fig, ax_mag, ax_ph = _style.bode_axes(ax)
    f = cmp.filter.freq_hz
    order = np.argsort(f)
    mag, phase = cmp.filter.magnitude_db[order, 0], cmp.filter.phase_deg[order, 0]
    with np.errstate(divide="ignore"):
        tmag = 20 * np.log10(np.abs(cmp.target[order]))
    if cmp.target_phase_deg is not None:
        tphase = cmp.target_phase_deg[order]
    else:  # a comparison built by hand: the target on the filter's branch at the centre
        tphase = np.degrees(np.unwrap(np.angle(cmp.target[order])))
        k = int(np.nanargmin(np.abs(np.log(f[order] / np.sqrt(cmp.band_hz[0] * cmp.band_hz[1])))))
        tphase = tphase + 360.0 * np.round((phase[k] - tphase[k]) / 360.0)
    ax_mag.plot(f[order], mag, label=f"{cmp.name}: DF of the reset filter")
    ax_ph.plot(f[order], phase, label=f"{cmp.name}: DF of the reset filter")
    label = f"ideal s^({cmp.alpha:g}{cmp.beta:+g}j)"
    ax_mag.plot(f[order], tmag, "--", label=label)
    ax_ph.plot(f[order], tphase, "--", label=label)
    band = (f"CRONE band {_style.hz(cmp.band_hz[0])} - {_style.hz(cmp.band_hz[1])}")
    centre = cmp.centre_hz if np.isfinite(cmp.centre_hz) else np.sqrt(cmp.band_hz[0]
                                                                       * cmp.band_hz[1])
    for i, a in enumerate((ax_mag, ax_ph)):
        _style.mark_band(a, cmp.band_hz, band if i == 0 else None)
        _style.mark_frequency(a, centre, f"target aligned to the DF at {_style.hz(centre)}"
                              if i == 0 else None)
    _style.finish_bode(ax_mag, ax_ph, title or f"{cmp.name}: complex-order filter vs target",
                       magnitude_unit=cmp.filter.unit)
    _style.tight_frequency(ax_mag, (f[order], mag))
    return fig


def plot_plant(plant, omega, ax=None, title: str | None = None, overlay=()):
    """Bode plot of a plant (model or measured FRF) on ``omega`` (rad/s), in the spec's units
    (``output_unit`` per ``input_unit``, e.g. um/V), inside a measured FRF's range; ``overlay``
    adds other plants (e.g. the model a controller was designed on over the measured FRF),
    each in its own units converted to ``plant``'s."""
    fig, ax_mag, ax_ph = _style.bode_axes(ax)
    curves = []
    for i, p in enumerate([plant, *overlay]):
        lo, hi = p.omega_range
        w = np.asarray(omega, dtype=float)
        w = w[(w >= lo) & (w <= hi)]
        values = p.frequency_response(w) / plant.output_scale
        with np.errstate(divide="ignore"):
            mag = 20 * np.log10(np.abs(values))
        phase = p.phase_deg(w)
        f = w / (2 * np.pi)
        label = f"{p.name} ({'model' if p.is_model else 'measured FRF'})"
        style = "-" if i == 0 else "--"
        ax_mag.plot(f, mag, style, label=label)
        ax_ph.plot(f, phase, style, label=label)
        curves.append((f, mag))
    _style.finish_bode(ax_mag, ax_ph, title or f"Plant {plant.name}", magnitude_unit=plant.unit)
    _style.tight_frequency(ax_mag, *curves)
    return fig
