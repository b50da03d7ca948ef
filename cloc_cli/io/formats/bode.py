"""``cloc bode``'s tables: the long per-controller CSV and ``summary.csv``.

Built from :class:`cloc_cli.analysis.bode.BodeData` (SI, rad/s); written in Hz and the plant's
units (controller rows in e.g. ``command/um``, open-loop rows dimensionless, K_p per the plant's
output unit with ``kp_unit``).
"""

from __future__ import annotations

import numpy as np

BODE_COLUMNS = ("freq_hz", "harmonic", "loop", "mag_db", "phase_deg", "re", "im", "df_valid",
                "value_unit", "empty_reason")
SUMMARY_COLUMNS = ("name", "kp", "kp_unit", "crossover_hz", "phase_margin_deg", "gain_margin_db",
                   "gain_margin_freq_hz", "lower_gain_margin_db", "lower_gain_margin_freq_hz",
                   "gain_slope_db_per_dec", "phase_slope_deg_per_dec",
                   "third_harmonic_ratio_db", "base_linear_stable", "base_linear_margin_rad_s",
                   "base_linear_check", "plant", "kp_source")

#: ``empty_reason`` values of :func:`long_rows`.
EMPTY_REASONS = {
    "zero": "the value is exactly zero (even harmonics, harmonics of a linear controller)",
    "df_invalid": "the DF's assumptions fail at this frequency (no unique attracting periodic "
                  "response; df_valid = 0)",
    "outside_frf": "the harmonic's frequency n f lies outside the measured FRF (no "
                   "extrapolation)",
}

#: summary.csv column -> the printed table's short header (the table shows these columns).
TABLE_HEADERS = {"name": "name", "kp": "K_p", "crossover_hz": "f_c [Hz]",
                 "phase_margin_deg": "PM [deg]", "gain_margin_db": "GM [dB]",
                 "lower_gain_margin_db": "lower GM [dB]",
                 "gain_slope_db_per_dec": "slope [dB/dec]",
                 "phase_slope_deg_per_dec": "slope [deg/dec]",
                 "third_harmonic_ratio_db": "L3/L1 [dB]"}


def long_rows(data, freq_hz=None):
    """Rows of :data:`BODE_COLUMNS`: ``(freq_hz, harmonic, loop, mag_db, phase_deg, re, im,
    df_valid, value_unit, empty_reason)``.

    Frequencies ascending within each (loop, harmonic); ``freq_hz`` (shape (K,), in the order of
    ``data.controller.omega``) gives the frequencies as the user wrote them (``--freq 30``
    writes 30, not ``2 pi 30 / (2 pi)``). Controller rows are in the plant's units
    (``value_unit``, e.g. ``V/um``; empty without a plant), open-loop rows are dimensionless
    (``1``). ``mag_db``/``phase_deg`` are empty (None) where the value is zero and all four
    value cells where it is undefined; ``empty_reason`` says which (:data:`EMPTY_REASONS`).
    """
    loops = [("controller", data.controller_reported)]
    if data.open_loop is not None:
        loops.append(("open_loop", data.open_loop))
    order = np.argsort(data.controller.omega, kind="stable")
    given = None if freq_hz is None else np.asarray(freq_hz, dtype=float).reshape(-1)[order]
    for loop_name, resp in loops:
        # column by column, as python objects (the same floats/bools the cells are written
        # from), not cell by cell through numpy scalars
        freq = (resp.freq_hz[order] if given is None else given).tolist()
        valid = resp.valid[order]
        valid_list = valid.tolist()
        mags = resp.magnitude_db[order]
        phases = resp.phase_deg[order]
        for j, n in enumerate(resp.harmonics):
            vals = resp.values[order, j]
            finite = np.isfinite(vals)
            reasons = np.where(finite, np.where(vals == 0, "zero", ""),
                               np.where(~valid | (loop_name != "open_loop"), "df_invalid",
                                        "outside_frf")).tolist()
            yield from zip(freq, [int(n)] * len(freq), [loop_name] * len(freq),
                           _or_none(mags[:, j]), _or_none(phases[:, j]),
                           _or_none(vals.real, finite), _or_none(vals.imag, finite),
                           valid_list, [resp.unit] * len(freq), reasons, strict=True)


def _or_none(values: np.ndarray, keep: np.ndarray | None = None) -> list:
    """``values`` as python floats, None where not finite (or where ``keep`` is False)."""
    out = values.astype(object)
    out[~np.isfinite(values) if keep is None else ~keep] = None
    return out.tolist()


def summary_row(data) -> dict:
    """One row of :data:`SUMMARY_COLUMNS` (loop figures in Hz, K_p per the plant's output
    unit, base linear stability and how it was judged, where K_p came from)."""
    row = data.summary.as_row()
    row["base_linear_stable"] = data.base_linear_stable
    row["base_linear_margin_rad_s"] = data.base_linear_margin
    row["base_linear_check"] = data.base_linear_check
    row["plant"] = data.plant_name
    row["kp_source"] = data.kp_source
    return row


def summary_table(rows: list[dict]) -> tuple[list[str], list[list]]:
    """The printed summary: :data:`TABLE_HEADERS`' columns of ``summary.csv``; the K_p header
    carries the unit when all rows share one, else each cell does."""
    units = {r["kp_unit"] for r in rows}
    one_unit = len(units) == 1 and "" not in units
    headers = dict(TABLE_HEADERS)
    if one_unit:
        headers["kp"] = f"K_p [{units.pop()}]"
    table = []
    for r in rows:
        cells = []
        for key in headers:
            value = r[key]
            if key == "kp" and not one_unit:
                value = f"{value:.6g} {r['kp_unit']}".strip() if value is not None else "-"
            cells.append(value)
        table.append(cells)
    return list(headers.values()), table


__all__ = ["BODE_COLUMNS", "SUMMARY_COLUMNS", "EMPTY_REASONS", "TABLE_HEADERS", "long_rows",
           "summary_row", "summary_table"]
