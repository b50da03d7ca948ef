"""Loop analysis on top of the DF/HOSIDF: open loop, crossover, margins, slopes, base linear
stability from a frequency response.

All quantities are DF based (first harmonic) unless named otherwise. Functions take and return
frequencies in rad/s (python-control's ``omega``) and SI values; :class:`LoopSummary`, the
reporting object, speaks Hz and the plant's units (docs/api.md).
"""

from __future__ import annotations

import threading
from dataclasses import asdict, dataclass

import numpy as np

from ..errors import AnalysisError
from ..model.controller import first_harmonic_df
from ..model.df import (
    HarmonicResponse,
    check_frequencies,
    describing_function,
    search_path_differs,
    search_validity_clear,
)
from ..model.phase import asymptote_phase_deg, integrators, linear_phase_deg, unwrap_deg
from ..model.plant import Plant, as_plant
from ..model.roots import brent_root
from ..model.system import ResetSystem

TWO_PI = 2 * np.pi

#: Dense internal grid used for summaries whatever the user asks to evaluate (Hz).
SUMMARY_GRID_HZ = (0.1, 2.0e4, 6000)


def summary_grid() -> np.ndarray:
    """The dense log grid (rad/s) used for crossovers and margins, shape (6000,)."""
    f0, f1, n = SUMMARY_GRID_HZ
    return 2 * np.pi * np.logspace(np.log10(f0), np.log10(f1), n)


def open_loop(system: ResetSystem, plant: Plant, omega, harmonics=(1,),
              search: bool = False) -> HarmonicResponse:
    """Open-loop DF/HOSIDF ``L_n(w) = G_n(w) P(j n w)``, shape (K, H).

    ``omega`` in rad/s; ``plant`` a :class:`Plant` or a python-control system. The phase
    (:attr:`HarmonicResponse.phase_deg`) is the controller's plus the plant's, each on the branch
    of its low-frequency asymptote. For a measured FRF, harmonics whose frequency ``n w`` lies
    outside the measured range are NaN (``valid`` describes the controller's DF only).
    ``search``: values for a search only (:func:`cloc_cli.model.df.describing_function`).
    """
    plant = as_plant(plant)
    return plant_times(describing_function(system, omega, harmonics, search=search), plant)


def plant_times(ctrl: HarmonicResponse, plant: Plant) -> HarmonicResponse:
    """``ctrl`` (a controller's DF/HOSIDF) times ``P(j n w)``: the open loop, dimensionless,
    NaN where a measured FRF does not reach ``n w``. The plant's phase is evaluated when the
    product's phase is first asked for."""
    nw = np.multiply.outer(ctrl.omega, ctrl.harmonics)
    return ctrl.times(_plant_at(plant, nw, "response"),
                      lambda: _plant_at(plant, nw, "phase"), unit="1")


#: The plant's response and phase on the last few grids, by (plant, grid): every loop of a run
#: around one plant asks for the same grids (``cloc bode`` of five controllers: five times).
_PLANT_CACHE: list = []
_PLANT_CACHE_MAX = 8
_PLANT_CACHE_LOCK = threading.Lock()  # dask workers run tasks in threads


def _plant_at(plant: Plant, nw: np.ndarray, what: str) -> np.ndarray:
    """``plant.frequency_response(nw, outside="nan")`` (``what="response"``) or
    ``plant.phase_deg(nw, outside="nan")`` (``"phase"``), the same arrays when asked again
    for the same plant object and frequencies (read-only)."""
    key = (what, nw.shape, nw.tobytes())
    with _PLANT_CACHE_LOCK:
        for entry in _PLANT_CACHE:
            if entry[0] is plant and entry[1] == key:
                return entry[2]
    value = (plant.frequency_response(nw, outside="nan") if what == "response"
             else plant.phase_deg(nw, outside="nan"))
    value = np.asarray(value)
    value.setflags(write=False)
    with _PLANT_CACHE_LOCK:
        _PLANT_CACHE.insert(0, (plant, key, value))
        del _PLANT_CACHE[_PLANT_CACHE_MAX:]
    return value


def _refine_root(fun, lo: float, hi: float) -> float:
    """The root of ``fun`` in ``[lo, hi]`` (rad/s) by Brent's method in ``log w``, to 1e-13
    relative (:func:`cloc_cli.model.roots.brent_root`, scipy's ``brentq`` to the bit)."""
    return float(np.exp(brent_root(lambda u: fun(np.exp(u)), np.log(lo), np.log(hi),
                                   xtol=1e-13, rtol=1e-13)))


#: How close (dB for ``|L_1|``, deg for its phase, rad for a phase step) a search-grid value
#: may come to one of the searches' decisions (0 dB; -180 deg mod 360; a step of 180 deg;
#: a step of pi in the unwrapping) before the grid is evaluated on the exact path. The search
#: path's values agree with the exact ones to 4e-11 relative on the paper's grids and 1e-8 at
#: worst measured (tests/analysis/test_loop.py, model/expm.BATCHED_MIN_NORM), 1e2-1e5 times
#: less than this margin, so outside it the decisions, hence the brackets and the refined
#: roots, are those of the exact path, to the bit.
SEARCH_MARGIN = 1e-6


def _decisions_clear(L1: np.ndarray, resp: HarmonicResponse) -> bool:
    """True when every decision the crossover and phase-crossing searches take on ``L1`` (K,)
    lies farther than :data:`SEARCH_MARGIN` from its threshold (see there)."""
    if not search_validity_clear(resp):
        return False
    with np.errstate(divide="ignore", invalid="ignore"):
        mag_db = 20 * np.log10(np.abs(L1))
    ok = np.isfinite(L1) & np.isfinite(mag_db)
    if np.any(np.abs(mag_db[ok]) <= SEARCH_MARGIN):
        return False
    w = L1[np.isfinite(L1)]
    if w.size < 2:
        return True
    step = np.diff(np.angle(w))  # np.unwrap's decisions: a step at an odd multiple of pi
    if np.any(np.abs(np.mod(step, 2 * np.pi) - np.pi) <= SEARCH_MARGIN):
        return False
    d = np.mod(unwrap_deg(w) + 180.0, 360.0)  # phase_crossings' distance to -180 deg (mod 360)
    if np.any((np.abs(d) <= SEARCH_MARGIN) | (np.abs(d - 180.0) <= SEARCH_MARGIN)
              | (np.abs(d - 360.0) <= SEARCH_MARGIN)):
        return False
    d = np.where(d > 180, d - 360, d)
    return not np.any(np.abs(np.abs(np.diff(d)) - 180.0) <= SEARCH_MARGIN)


def _first_harmonic_open_loop(system: ResetSystem, plant: Plant, omega=None):
    """``(omega, L_1(omega), exact)`` on ``omega`` (default :func:`summary_grid`) where the
    plant is known: the search grid of the crossover and phase-crossing searches. Evaluated on
    the search path (:func:`cloc_cli.model.df.describing_function`'s ``search``) when that
    cannot change a decision (:func:`_decisions_clear`), else on the exact one; ``exact`` says
    whether the values are the exact path's (the two differ only for a defective reset
    block)."""
    omega = summary_grid() if omega is None else check_frequencies(omega)
    omega = _within(plant, omega)
    fast = open_loop(system, plant, omega, search=True)
    L1 = fast.harmonic(1)
    if not search_path_differs(system):
        return omega, L1, True
    if _decisions_clear(L1, fast):
        return omega, L1, False
    return omega, open_loop(system, plant, omega).harmonic(1), True


def crossover_frequency(system: ResetSystem, plant: Plant, omega=None, _grid=None
                        ) -> float | None:
    """Highest frequency (rad/s) where ``|L_1|`` falls through 0 dB; ``None`` if it never does.

    Located on ``omega`` (default: :func:`summary_grid`) and refined by Brent's method.
    """
    plant = as_plant(plant)
    omega, L1, _ = _grid or _first_harmonic_open_loop(system, plant, omega)
    mag_db = 20 * np.log10(np.abs(L1))
    ok = np.isfinite(mag_db)
    down = np.flatnonzero(ok[:-1] & ok[1:] & (mag_db[:-1] >= 0) & (mag_db[1:] < 0))
    if down.size == 0:
        return None
    k = down[-1]

    def f(w):
        return 20 * np.log10(abs(_open_loop_value(system, plant, w)))

    return _refine_root(f, omega[k], omega[k + 1])


def _open_loop_value(system: ResetSystem, plant: Plant, w: float) -> complex:
    """``L_1(w)``, one frequency (rad/s): the value the refinements search on."""
    return first_harmonic_df(system, w) * plant.frequency_response(np.array([w]))[0]


def _within(plant: Plant, omega: np.ndarray) -> np.ndarray:
    lo, hi = plant.omega_range
    inside = omega[(omega >= lo) & (omega <= hi)]
    if inside.size < 2:
        raise AnalysisError(f"plant {plant.name!r} is not known on the analysis grid")
    return inside


def phase_crossings(system: ResetSystem, plant: Plant, omega=None, _grid=None):
    """All frequencies (rad/s) where the DF open-loop phase crosses -180 deg (mod 360), refined
    by Brent's method, with ``|L_1|`` there.

    Returns
    -------
    omega_180 : ndarray, shape (C,)
    magnitude : ndarray, shape (C,)
    """
    plant = as_plant(plant)
    omega, L1, _ = _grid or _first_harmonic_open_loop(system, plant, omega)
    ok = np.isfinite(L1)
    w, L1 = omega[ok], L1[ok]
    if w.size < 2:
        return np.zeros(0), np.zeros(0)
    ph = unwrap_deg(L1)  # only the crossings of odd multiples of 180 deg matter here
    # distance to the nearest odd multiple of 180 deg, with sign changes at crossings
    d = np.mod(ph + 180.0, 360.0)
    d = np.where(d > 180, d - 360, d)
    idx = np.flatnonzero((np.sign(d[:-1]) != np.sign(d[1:])) & (np.abs(d[:-1] - d[1:]) < 180))
    out_w, out_mag = [], []
    for k in idx:
        # the odd multiple of 180 being crossed, exactly (``ph - d`` rounds it off by an ulp
        # where d < 0), on both paths: the search path's values then pick only the bracket,
        # never the function refined in it
        ref = 180.0 * (2.0 * np.floor((ph[k] - d[k]) / 360.0) + 1.0)

        seen: dict = {}  # L_1 at the points the refinement evaluated (the root is one)

        def f(x, ref=ref, seen=seen):
            val = seen[x] = _open_loop_value(system, plant, x)
            return np.mod(np.degrees(np.angle(val)) - ref + 180.0, 360.0) - 180.0

        try:
            w180 = _refine_root(f, w[k], w[k + 1])
        except ValueError:
            w180 = float(w[k])
        out_w.append(w180)
        value = seen.get(w180)
        if value is None:
            value = _open_loop_value(system, plant, w180)
        out_mag.append(abs(value))
    return np.array(out_w), np.array(out_mag)


def _margins(w: np.ndarray, mag: np.ndarray):
    """``(gm_db, w_gm, lower_gm_db, w_lower)`` from the -180 deg crossings (None where absent)."""
    gm = w_gm = lgm = w_lgm = None
    below, above = mag < 1, mag > 1
    if below.any():
        k = np.flatnonzero(below)[np.argmax(mag[below])]
        gm, w_gm = float(-20 * np.log10(mag[k])), float(w[k])
    if above.any():
        k = np.flatnonzero(above)[np.argmin(mag[above])]
        lgm, w_lgm = float(-20 * np.log10(mag[k])), float(w[k])
    return gm, w_gm, lgm, w_lgm


def gain_margin(system: ResetSystem, plant: Plant, omega=None):
    """DF gain margin ``(gain_margin_db, omega_180)``: the smallest gain *increase* that brings a
    -180 deg crossing with ``|L_1| < 1`` to 0 dB, or ``(None, None)`` if there is none."""
    return _margins(*phase_crossings(system, plant, omega))[:2]


def lower_gain_margin(system: ResetSystem, plant: Plant, omega=None):
    """Gain-*reduction* margin of a conditionally stable loop: ``(margin_db, omega_180)`` at the
    -180 deg crossing with ``|L_1| > 1`` closest to 0 dB (the margin is negative: reducing the gain
    by that much brings it to 0 dB), or ``(None, None)``."""
    return _margins(*phase_crossings(system, plant, omega))[2:]


def local_slopes(system: ResetSystem, omega: float, step_decades: float = 1e-3):
    """Gain slope (dB/dec) and phase slope (deg/dec) of the DF of ``system`` at ``omega``.

    Central difference in ``log10(omega)`` with the given step.
    """
    w = omega * 10.0 ** np.array([-step_decades, step_decades])
    G = describing_function(system, w).harmonic(1)
    mag = 20 * np.log10(np.abs(G))
    dph = np.degrees(np.angle(G[1] / G[0]))
    return float((mag[1] - mag[0]) / (2 * step_decades)), float(dph / (2 * step_decades))


@dataclass(frozen=True)
class LoopSummary:
    """DF-based figures of one loop (``None`` where undefined), for reports: frequencies in Hz,
    ``kp`` per the plant's output unit (``kp_unit``, e.g. ``V/um``; the controller's own units
    when there is no plant)."""

    name: str
    kp: float
    kp_unit: str
    crossover_hz: float | None
    phase_margin_deg: float | None
    gain_margin_db: float | None
    gain_margin_freq_hz: float | None
    lower_gain_margin_db: float | None
    lower_gain_margin_freq_hz: float | None
    gain_slope_db_per_dec: float | None
    phase_slope_deg_per_dec: float | None
    third_harmonic_ratio_db: float | None

    def as_row(self) -> dict:
        return asdict(self)


def _phase_margin_at(L1: complex) -> float:
    pm = float(np.mod(np.degrees(np.angle(L1)) + 180.0, 360.0))
    return pm - 360.0 if pm > 180.0 else pm


def loop_summary(name: str, system: ResetSystem, plant: Plant | None, kp: float) -> LoopSummary:
    """Summary of the loop ``system`` (with ``K_p`` already applied) and ``plant``.

    ``kp`` is the applied gain in SI (input units per metre); the summary reports it per the
    plant's ``output_unit``. Without a plant only ``kp`` is defined.
    """
    plant = as_plant(plant)
    if plant is None:
        return LoopSummary(name, kp, "", *([None] * 9))
    kp_user, kp_unit = kp * plant.output_scale, plant.controller_unit
    grid = _first_harmonic_open_loop(system, plant)  # one dense evaluation for both searches
    wc = crossover_frequency(system, plant, _grid=grid)
    if wc is None:
        return LoopSummary(name, kp_user, kp_unit, *([None] * 9))
    L = open_loop(system, plant, [wc], harmonics=(1, 3))
    L1, L3 = L.values[0]
    pm = _phase_margin_at(L1)
    gm_db, w180, lgm_db, lw180 = _margins(*phase_crossings(system, plant, _grid=grid))
    gs, ps = local_slopes(system, wc)
    ratio = float(20 * np.log10(abs(L3) / abs(L1))) if np.isfinite(L3) and abs(L3) > 0 else None
    return LoopSummary(name, kp_user, kp_unit, wc / TWO_PI, pm, gm_db,
                       None if w180 is None else w180 / TWO_PI, lgm_db,
                       None if lw180 is None else lw180 / TWO_PI, gs, ps, ratio)


@dataclass(frozen=True)
class StabilityMargins:
    """DF stability margins of a loop, python-control's ``margin`` style (rad/s, ratio, deg).

    Attributes
    ----------
    gain_margin : float or None
        ``1 / |L_1|`` at the -180 deg crossing closest to 0 dB (python-control's choice); below
        1 for a gain-reduction margin.
    phase_margin_deg : float or None
        At the gain crossover :attr:`omega_gain_crossover` (the highest one).
    omega_phase_crossover, omega_gain_crossover : float or None
        rad/s.
    gain_margin_db, lower_gain_margin_db : float or None
        The gain-increase and gain-reduction margins (dB) as in :class:`LoopSummary`.

    Unpacks as ``gm, pm, wpc, wgc`` like ``control.margin``.
    """

    gain_margin: float | None
    phase_margin_deg: float | None
    omega_phase_crossover: float | None
    omega_gain_crossover: float | None
    gain_margin_db: float | None
    lower_gain_margin_db: float | None

    def __iter__(self):
        return iter((self.gain_margin, self.phase_margin_deg, self.omega_phase_crossover,
                     self.omega_gain_crossover))


def stability_margins(system: ResetSystem, plant, omega=None) -> StabilityMargins:
    """DF gain and phase margins of ``system`` (``K_p`` applied) with ``plant`` (a
    :class:`Plant` or a python-control system), searched on ``omega`` (rad/s, default
    :func:`summary_grid`) and refined by Brent's method. For a linear controller these are
    python-control's ``margin(C * P)``."""
    plant = as_plant(plant)
    grid = _first_harmonic_open_loop(system, plant, omega)
    wc = crossover_frequency(system, plant, _grid=grid)
    pm = None
    if wc is not None:
        pm = _phase_margin_at(open_loop(system, plant, [wc]).values[0, 0])
    w180, mag = phase_crossings(system, plant, _grid=grid)
    gm = wpc = None
    if w180.size:
        k = int(np.argmin(np.abs(np.log(mag))))
        gm, wpc = float(1.0 / mag[k]), float(w180[k])
    gm_db, _, lgm_db, _ = _margins(w180, mag)
    return StabilityMargins(gm, pm, wpc, wc, gm_db, lgm_db)


def phase_margin(system: ResetSystem, plant, omega=None):
    """``(phase_margin_deg, omega_gain_crossover)`` (deg, rad/s) of the DF loop; ``(None,
    None)`` without a crossover. See :func:`stability_margins`."""
    m = stability_margins(system, plant, omega)
    return m.phase_margin_deg, m.omega_gain_crossover


NOT_JUDGED_FRF = ("not judged: measured FRF plant without plant.unstable_poles (stability "
                  "cannot be judged from an FRF alone)")


@dataclass(frozen=True)
class NyquistCheck:
    """Base linear closed-loop stability by the Nyquist criterion on a frequency response.

    Attributes
    ----------
    stable : bool or None
        None when it cannot be judged (``reason`` says why).
    closed_loop_unstable_poles : int or None
        ``Z = P + N``: open-loop unstable poles plus clockwise encirclements of -1.
    open_loop_unstable_poles : int or None
        ``P``: the plant's (computed for a model, from the spec for an FRF) plus the
        controller's.
    reason : str
        How it was judged (``"nyquist ..."``) or why it was not (``"not judged: ..."``).
    """

    stable: bool | None
    closed_loop_unstable_poles: int | None
    open_loop_unstable_poles: int | None
    reason: str


def base_linear_nyquist(system: ResetSystem, plant, omega=None) -> NyquistCheck:
    """Stability of the base linear closed loop (reset ignored) by the Nyquist criterion on the
    plant's frequency response: for measured FRF plants, whose poles are unknown (a model plant
    is judged exactly by its closed-loop eigenvalues, :func:`cloc_cli.close_loop`).

    With ``k`` integrators in the loop ``L = C P`` and ``P`` open-loop unstable poles, the
    closed loop has ``Z = P + k/2 - (a_inf - phi_0)/180`` unstable poles, where ``a`` is
    ``arg(1 + L(j w))`` (deg) followed continuously from ``w -> 0+``, where it is the
    asymptote's phase ``phi_0`` (``-90 k``, -180 more for a negative asymptotic gain), to
    ``w -> inf``, where it is a whole number of turns ``a_inf`` (``L`` strictly proper). On a
    measured FRF this is evaluated on the measured range, assuming ``|L| > 1`` below it (checked
    at its lowest frequency, unless the loop has no integrator and ``|L| < 1`` there) and
    ``|L| < 1`` above it (checked at its highest); the plant's phase is on the branch cloc
    reports (:func:`cloc_cli.model.phase.frf_phase_deg`).

    Parameters
    ----------
    system : ResetSystem
        The controller (``K_p`` applied); its base linear part is used.
    plant : Plant or python-control system
        An FRF plant needs ``unstable_poles`` (spec key ``plant.unstable_poles``).
    omega : array_like, optional
        Evaluation grid (rad/s); default the measured points and :func:`summary_grid` inside the
        plant's range.
    """
    plant = as_plant(plant)
    if plant.unstable_poles is None:
        return NyquistCheck(None, None, None, NOT_JUDGED_FRF)
    n_ctrl = int(np.sum(np.linalg.eigvals(system.A).real > 0)) if system.n_states else 0
    n_open = plant.unstable_poles + n_ctrl
    lo, hi = plant.omega_range
    if omega is None:
        grid = summary_grid()
        omega = grid[(grid >= lo) & (grid <= hi)]
        if plant.frf_omega is not None:
            omega = np.union1d(omega, plant.frf_omega)
    omega = _within(plant, np.sort(check_frequencies(omega)))
    c = system.frequency_response(omega)
    L = c * plant.frequency_response(omega)
    phase_L = linear_phase_deg(system, omega, c) + plant.phase_deg(omega)
    k = integrators(system) + plant.integrators
    phi0 = asymptote_phase_deg(system) + plant.asymptote_phase_deg
    f_lo, f_hi = omega[0] / TWO_PI, omega[-1] / TWO_PI
    if not np.all(np.isfinite(L)):
        return NyquistCheck(None, None, n_open, "not judged: the loop response is not finite "
                            "everywhere on the grid")
    if abs(L[-1]) >= 1:
        return NyquistCheck(None, None, n_open, f"not judged: |L| = {abs(L[-1]):.3g} >= 1 at the "
                            f"highest frequency ({f_hi:.6g} Hz)")
    if abs(L[0]) > 1:
        start = phase_L[0] + np.degrees(np.angle(1 + 1 / L[0]))
    elif k == 0:  # |L| < 1 down to w = 0 assumed: arg(1 + L) starts near 0
        start, phi0 = np.degrees(np.angle(1 + L[0])), 0.0
    else:
        return NyquistCheck(None, None, n_open, f"not judged: |L| = {abs(L[0]):.3g} <= 1 at the "
                            f"lowest frequency ({f_lo:.6g} Hz) of a loop with integrators")
    arg = np.degrees(np.unwrap(np.angle(1 + L)))
    end = 360.0 * np.round((start + arg[-1] - arg[0]) / 360.0)
    # phi0 = -90 k + 180 s with s in {0, -1}, end = 360 m: z = n_open - 2 m + s, an integer
    z_int = int(round(n_open + k / 2 - (end - phi0) / 180.0))
    if z_int < 0:
        return NyquistCheck(None, None, n_open, f"not judged: negative count {z_int} (the loop "
                            "is not on its asymptote at the lowest frequency)")
    how = "nyquist on the measured FRF" if not plant.is_model else "nyquist on the model"
    return NyquistCheck(z_int == 0, z_int, n_open,
                        f"{how} ({f_lo:.4g}-{f_hi:.4g} Hz, {n_open} open-loop unstable poles)")
