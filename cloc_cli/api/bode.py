"""``cloc bode`` as one library call: :func:`bode` -> :class:`BodeResult`.

Also :func:`describing_function_response`, python-control's ``*_response`` pattern for one
system: the DF/HOSIDF (or the open loop with a plant) with ``.plot()``.

Example::

    import cloc_cli as cloc
    result = cloc.bode(["configs/controllers/pid.yaml"], plant="configs/plant/spyder.yaml")
    result.rows()[0]["phase_margin_deg"]     # summary.csv as dicts
    result.plot()                            # the open-loop figure (margins marked)
    result.save("results")                   # what `cloc bode` writes, staged and atomic
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import ParameterError, SpecError
from ..model.grid import log_grid
from ._result import ArtifactMap, Result, csv, png

#: Memory a run may take (bytes): larger runs are refused before anything is computed.
MAX_RUN_BYTES = 4 * 2**30
#: Measured cost per (frequency x harmonic): about 96 B per state of the DF's working arrays,
#: and about 250 B per loop (controller, open loop) of CSV rows, their text and its bytes.
_BYTES_PER_STATE, _BYTES_PER_LOOP = 96, 250
#: Most grid points (``points``).
MAX_POINTS = 1_000_000
#: Most points per figure line: a 7.5-inch figure at 120 dpi is 900 pixels wide, so a denser
#: grid draws nothing more (the CSVs keep every point).
FIGURE_POINTS = 1000
_CONFIGS = Path(__file__).resolve().parents[2] / "configs"
#: The paper's plant spec: figures of loops around it carry the paper's figure numbers.
PAPER_PLANT = _CONFIGS / "plant" / "spyder.yaml"


def parse_harmonics(value) -> tuple[int, ...]:
    """``"1,3,5"`` or ``(1, 3, 5)`` -> ``(1, 3, 5)`` (duplicates dropped, order kept); raises
    :class:`ParameterError` naming ``harmonics``."""
    text = value if isinstance(value, str) else ",".join(str(v) for v in np.atleast_1d(value))
    try:
        values = tuple(int(t) for t in text.split(",") if t.strip())
    except ValueError:
        raise ParameterError("harmonics", "expected comma-separated positive integers; found "
                             f"{text!r}") from None
    if not values or any(v < 1 for v in values):
        raise ParameterError("harmonics", "expected comma-separated positive integers; found "
                             f"{text!r}")
    return tuple(dict.fromkeys(values))


def check_run_size(controllers, n_freq: int, n_grid: int, n_orders: int, n_plot_orders: int,
                   has_plant: bool) -> float:
    """Estimated memory (bytes) of a bode run; refused above :data:`MAX_RUN_BYTES`."""
    loops = 2 if has_plant else 1
    cells = n_freq * n_orders + n_grid * n_plot_orders
    states = sum(c.shape().n_states for c in controllers)
    estimate = float(cells) * (_BYTES_PER_STATE * states + _BYTES_PER_LOOP * loops
                               * len(controllers))
    if estimate > MAX_RUN_BYTES:
        raise ParameterError(
            "points/harmonics",
            f"expected a run needing at most {MAX_RUN_BYTES / 2**30:.0f} GiB; found "
            f"an estimated {estimate / 2**30:.3g} GiB ({n_freq:,} frequencies x "
            f"{n_orders} harmonics, {len(controllers)} controller(s) with {states} "
            "states): use fewer --points, --freq or --harmonics")
    return estimate


def _check_freq(freq_hz) -> np.ndarray | None:
    if freq_hz is None:
        return None
    f = np.atleast_1d(np.asarray(freq_hz, dtype=float)).reshape(-1)
    if f.size == 0:
        return None
    from ..model.grid import MAX_FREQ_HZ

    bad = ~np.isfinite(f) | (f <= 0) | (f > MAX_FREQ_HZ)
    if bad.any():
        raise ParameterError("freq_hz", "expected positive finite frequencies (Hz) at most "
                             f"{MAX_FREQ_HZ:g} Hz; found {float(f[bad][0])!r}")
    return f


def _as_plant(plant):
    if plant is None:
        return None
    if isinstance(plant, str | Path):
        from ..io.specs import load_plant

        return load_plant(plant)
    from ..model.plant import as_plant

    return as_plant(plant)


def _controllers(specs, plant, resolve_kp: bool):
    """``[(file_name, Controller)]`` from spec paths and/or Controller objects (the one loader,
    :func:`cloc_cli.io.loops.load_loops`)."""
    from ..io.loops import load_loops

    return [(n, c) for n, c, _ in load_loops(specs, plant, resolve_kp=resolve_kp)]


def _is_paper_plant(p) -> bool:
    try:
        return p is not None and p.source is not None and Path(p.source).resolve() == PAPER_PLANT
    except OSError:
        return False


def _is_paper_controller(c) -> bool:
    try:
        return c.source is not None and Path(c.source).resolve().parent == _CONFIGS / "controllers"
    except OSError:
        return False


@dataclass(repr=False)
class BodeResult(Result):
    """What :func:`bode` computed, and what ``cloc bode`` writes.

    Attributes
    ----------
    data : list of BodeData
        One per controller on the requested frequencies (``freq_hz`` or the grid).
    names : list of str
        File-safe names (``NAME.csv``, ``NAME.png``).
    controllers : list of Controller
    plant : Plant or None
        The ``plant`` given (the loops' plant for all controllers), else None.
    harmonics : tuple of int
    freq_hz : ndarray or None
        The exact frequencies asked for (written as given), else None (the grid).
    grid : ndarray
        The log grid (rad/s) of the CSVs without ``freq_hz``.
    figure_grid : ndarray
        The grid (rad/s) the figures are drawn on (at most :data:`FIGURE_POINTS` points).
    """

    command = "bode"
    main_table = "summary.csv"

    data: list = field(default_factory=list)
    names: list = field(default_factory=list)
    controllers: list = field(default_factory=list)
    plant: object = None
    harmonics: tuple = (1, 3, 5)
    freq_hz: np.ndarray | None = None
    grid: np.ndarray | None = None
    figure_grid: np.ndarray | None = None

    # -- figures' data, computed on first use ----------------------------------------------
    @property
    def figure_data(self) -> list:
        """Each controller's data on :attr:`figure_grid` with harmonics 1 and 3 at least (the
        third-harmonic figure's), computed on first use."""
        cached = self.__dict__.get("_figure_data")
        if cached is None:
            from ..analysis.bode import with_responses

            orders = tuple(sorted(set(self.harmonics) | {1, 3}))
            if (self.freq_hz is None and orders == self.harmonics
                    and self.figure_grid.size == self.grid.size):
                cached = list(self.data)
            else:
                cached = [with_responses(d, self.figure_grid, orders) for d in self.data]
            self.__dict__["_figure_data"] = cached
        return cached

    def loop_plant(self, i: int):
        """The plant of controller ``i``'s loop (:attr:`plant`, else its own), or None."""
        return self.plant if self.plant is not None else self.controllers[i].plant

    def _loop_plants(self) -> dict:
        """Plants with a figure: name -> (plant, design plants of other names overlaid, e.g.
        the model a controller was designed on over the measured FRF its loop is closed with)."""
        out = {}
        for i in range(len(self.controllers)):
            p = self.loop_plant(i)
            if p is not None and p.name not in out:
                out[p.name] = (p, [])
        for i, c in enumerate(self.controllers):
            p, d = self.loop_plant(i), c.design_plant
            if p is None or d is None or d.name in out:
                continue
            overlay = out[p.name][1]
            if all(o.name != d.name for o in overlay):
                overlay.append(d)
        return out

    @property
    def _paper(self) -> bool:
        return self.plant is not None and _is_paper_plant(self.plant) or (
            self.plant is None and bool(self.controllers)
            and all(_is_paper_plant(c.plant) for c in self.controllers))

    def _plan(self) -> list[tuple[str, str, object]]:
        """``(file name, kind, builder)`` of every output, in writing order; the names depend
        only on the specs (checked before anything is computed)."""
        from ..analysis.bode import cloc_blocks

        plan = []
        for name in self.names:
            plan.append((f"{name}.csv", "csv", name))
        plan.append(("summary.csv", "csv", None))
        for i, name in enumerate(self.names):
            plan.append((f"{name}.png", "png", ("hosidf", i)))
        from ..io.artifacts import safe_name

        for pname in self._loop_plants():
            plan.append((f"plant_{safe_name(pname)}.png", "png", ("plant", pname)))
        if any(self.loop_plant(i) is not None for i in range(len(self.controllers))):
            plan.append(("open_loop.png", "png", ("open_loop",)))
            if any(not c.shape().is_linear for c in self.controllers):
                plan.append(("third_harmonic.png", "png", ("third",)))
        for i, (c, name) in enumerate(zip(self.controllers, self.names, strict=True)):
            for j, _ in enumerate(cloc_blocks(c)):
                suffix = "" if j == 0 else f"_{j}"
                plan.append((f"complex_order_{name}{suffix}.png", "png", ("cloc", i, j)))
        return plan

    def check_names(self) -> None:
        """Refuse before computing when two outputs would share a file name (a controller
        named ``summary`` or ``open_loop``): one :class:`SpecError`."""
        seen: dict[str, str] = {}
        for fname, _, _ in self._plan():
            key = fname.casefold()
            if key in seen:
                raise SpecError(
                    f"expected distinct file names for every output of cloc bode; found "
                    f"{fname!r} twice (as {seen[key]!r}): rename the spec (its `name:`) so that "
                    "it does not equal another output's name", key_path="name")
            seen[key] = fname

    # -- the protocol ------------------------------------------------------------------------
    def artifacts(self) -> ArtifactMap:
        from ..io.formats.bode import BODE_COLUMNS, SUMMARY_COLUMNS, long_rows, summary_row

        out = ArtifactMap("cloc bode")
        by_name = dict(zip(self.names, self.data, strict=True))
        for fname, kind, what in self._plan():
            if kind == "csv" and what is None:
                out[fname] = csv(SUMMARY_COLUMNS, [summary_row(d) for d in self.data])
            elif kind == "csv":
                out[fname] = csv(BODE_COLUMNS, long_rows(by_name[what], self.freq_hz))
            else:
                out[fname] = png(self._figure_builder(what))
        return out

    def _figure_builder(self, what):
        def build():
            from ..plotting import bode as pb

            figs = self.figure_data
            paper = self._paper
            if what[0] == "hosidf":
                d = figs[what[1]]
                return pb.plot_hosidf(d.controller_reported, title=f"{d.name}: DF and HOSIDF")
            if what[0] == "plant":
                p, overlay = self._loop_plants()[what[1]]
                return pb.plot_plant(p, self.figure_grid, overlay=overlay,
                                     title=f"Plant {p.name}" + (" (Fig. 6)" if paper else ""))
            if what[0] == "open_loop":
                return pb.plot_open_loops(figs, title="Open loop (DF)"
                                          + (", Fig. 7" if paper else ""))
            if what[0] == "third":
                return pb.plot_third_harmonic(
                    figs, title="Open-loop third harmonic normalised by the first"
                    + (", Fig. 9" if paper else ""))
            from ..analysis.bode import cloc_blocks, complex_order_comparison

            c = self.controllers[what[1]]
            block = cloc_blocks(c)[what[2]]
            cmp = complex_order_comparison(block, self.figure_grid, name=c.name)
            title = f"{c.name}: complex-order filter vs target"
            return pb.plot_complex_order(cmp, title=title + (" (Fig. 1/4)"
                                                              if _is_paper_controller(c) else ""))
        return build

    def plot(self, ax=None):
        """The open-loop figure (margins marked) when there is a plant, else the first
        controller's DF/HOSIDF; ``ax`` a (magnitude, phase) pair."""
        from ..plotting import bode as pb

        figs = self.figure_data
        if any(d.open_loop is not None for d in figs):
            return pb.plot_open_loops(figs, ax=ax)
        d = figs[0]
        return pb.plot_hosidf(d.controller_reported, title=f"{d.name}: DF and HOSIDF", ax=ax)

    def _repr_fields(self) -> str:
        where = (f"{self.freq_hz.size} frequencies" if self.freq_hz is not None
                 else f"{self.grid.size}-point grid")
        plant = f", plant {self.plant.name!r}" if self.plant is not None else ""
        return (f"{len(self.data)} controllers [{', '.join(d.name for d in self.data)}], "
                f"{where}, harmonics {list(self.harmonics)}{plant}")

    def kp_lines(self) -> list[str]:
        """One printed line per controller: the K_p it used (per the plant's output unit) and
        where it came from, as every command prints it (``summary.csv``'s K_p cells)."""
        from ..io.formats.bode import summary_row
        from ..io.formats.kp import kp_lines

        return kp_lines((d.name, summary_row(d)) for d in self.data)

    @property
    def summaries(self) -> list:
        """Each controller's :class:`cloc_cli.analysis.loop.LoopSummary`."""
        return [d.summary for d in self.data]


def bode(specs, plant=None, harmonics="1,3,5", freq_hz=None, fmin_hz: float = 1.0,
         fmax_hz: float = 1.0e4, points: int = 600, resolve_kp: bool = False) -> BodeResult:
    """DF/HOSIDF of controllers (and their open loops with a plant): everything ``cloc bode``
    computes, as one :class:`BodeResult`.

    Parameters
    ----------
    specs : path, Controller, or a sequence of them
        Controller spec files (YAML) and/or :class:`cloc_cli.Controller` objects.
    plant : path, Plant or python-control system, optional
        The plant of every loop (``--plant``), overriding the specs' own.
    harmonics : str or sequence of int
        Harmonic orders (``--harmonics``), e.g. ``"1,3,5"`` or ``(1, 3, 5)``.
    freq_hz : float or sequence of float, optional
        Evaluate exactly at these frequencies (Hz; ``--freq``) instead of the grid in the
        CSVs; written as given.
    fmin_hz, fmax_hz : float
        Grid span (Hz; ``--fmin``, ``--fmax``).
    points : int
        Grid points, log spaced (``--points``); figures draw at most :data:`FIGURE_POINTS`.
    resolve_kp : bool
        Re-solve ``kp: auto`` on ``plant`` (``--resolve-kp``); by default a controller keeps
        the K_p solved on the plant it was designed on (its spec's own), and
        ``summary.csv``'s ``kp_source`` says which K_p was used and where it came from.

    Returns
    -------
    BodeResult
        Nothing is written until ``result.save(out)``; ``result.warnings`` holds the warnings.

    Raises
    ------
    ParameterError
        For an argument out of range (named by the argument), a run over
        :data:`MAX_RUN_BYTES` (estimated before computing).
    SpecError
        For a bad spec, or two outputs that would share a file name (checked before
        computing).
    """
    try:
        points = int(points)
    except (TypeError, ValueError):
        raise ParameterError("points", f"expected an integer; found {points!r}") from None
    if points > MAX_POINTS:
        raise ParameterError("points", f"expected at most {MAX_POINTS} points; found {points}")
    orders = parse_harmonics(harmonics)
    grid = log_grid(fmin_hz, fmax_hz, points)
    freq = _check_freq(freq_hz)
    omega = grid if freq is None else 2 * np.pi * freq
    the_plant = _as_plant(plant)
    loaded = _controllers(specs, the_plant, resolve_kp)
    # the computation modules (scipy) only now: options and specs are refused before
    from ..analysis.bode import bode_data
    names = [n for n, _ in loaded]
    controllers = [c for _, c in loaded]
    figure_grid = grid if grid.size <= FIGURE_POINTS else log_grid(fmin_hz, fmax_hz,
                                                                       FIGURE_POINTS)
    result = BodeResult(data=[], names=names, controllers=controllers, plant=the_plant,
                        harmonics=orders, freq_hz=freq, grid=grid, figure_grid=figure_grid)
    result.check_names()
    plot_orders = tuple(sorted(set(orders) | {1, 3}))
    has_plant = any(result.loop_plant(i) is not None for i in range(len(controllers)))
    check_run_size(controllers, omega.size, figure_grid.size, len(orders),
                   len(plot_orders) if (freq is not None or plot_orders != orders
                                        or figure_grid.size != grid.size) else 0, has_plant)
    result.data = [bode_data(c, omega, orders, the_plant) for c in controllers]
    result.warnings.extend(_warnings(result.data))
    return result


def _warnings(results) -> list[str]:
    """Sentences for unstable base linear loops, DF failures, values outside a measured FRF
    and base linear stability that could not be judged."""
    from ..analysis.bode import outside_frf_count

    out = []
    by_plant: dict[str, list] = {}
    for r in results:
        if r.plant is not None and not r.plant.is_model:
            by_plant.setdefault(r.plant.name, []).append(r)
    for name, rs in by_plant.items():
        lo, hi = (w / (2 * np.pi) for w in rs[0].plant.omega_range)
        n_out = sum(outside_frf_count(r) for r in rs)
        if n_out:
            out.append(f"plant {name}: {n_out} open-loop values lie outside the measured FRF "
                       f"({lo:.6g}-{hi:.6g} Hz) and are left empty (empty_reason = outside_frf); "
                       "figures stay inside the measured range")
        unjudged = [r for r in rs if r.nyquist is not None and r.nyquist.stable is None]
        if any(r.nyquist.open_loop_unstable_poles is None for r in unjudged):
            out.append(f"plant {name}: base linear stability cannot be judged from an FRF alone; "
                       "give the plant's open-loop unstable pole count (plant.unstable_poles in "
                       "its spec) to judge it by the Nyquist criterion")
        else:
            for r in unjudged:
                out.append(f"{r.name}: base linear stability {r.nyquist.reason}")
    for r in results:
        if r.base_linear_stable is False:
            how = (f"max Re eig = {-r.base_linear_margin:+.4g} rad/s"
                   if r.base_linear_margin is not None else
                   f"{r.nyquist.closed_loop_unstable_poles} unstable closed-loop poles by the "
                   "Nyquist criterion on the FRF")
            out.append(f"{r.name}: the base linear closed loop is unstable ({how}); DF results "
                       "say nothing about stability, see `cloc stability`")
        n_bad = int((~r.controller.valid).sum())
        if n_bad:
            out.append(f"{r.name}: DF assumptions fail at {n_bad} of {r.controller.omega.size} "
                       "frequencies (no unique attracting periodic response); those rows are "
                       "empty")
    return out


@dataclass(frozen=True, repr=False)
class DescribingFunctionResponse:
    """A DF/HOSIDF (or an open loop) with ``.plot()``: python-control's response pattern.

    Every attribute of the :class:`cloc_cli.model.df.HarmonicResponse` (``frequency``,
    ``magnitude``, ``phase``, ``complex``, ``omega``, ``values``, ``freq_hz``, ...) reads
    through; :attr:`response` is the response itself.
    """

    response: object
    title: str = ""

    def __getattr__(self, name):
        if name.startswith("__"):
            raise AttributeError(name)
        return getattr(self.response, name)

    def plot(self, ax=None, title: str | None = None):
        """Bode plot of the DF and HOSIDFs (``ax``: a (magnitude, phase) pair); returns the
        Figure (:func:`cloc_cli.plotting.bode.plot_hosidf`)."""
        from ..plotting.bode import plot_hosidf

        return plot_hosidf(self.response, title=self.title if title is None else title, ax=ax)

    def __repr__(self) -> str:
        return repr(self.response).replace("HarmonicResponse", "DescribingFunctionResponse", 1)


def describing_function_response(system, omega, harmonics=(1,), plant=None,
                                 title: str = "") -> DescribingFunctionResponse:
    """DF/HOSIDF of ``system`` (a :class:`ResetSystem` or :class:`Controller`) on ``omega``
    (rad/s), the open loop ``G_n P(j n w)`` when ``plant`` is given, with ``.plot()``::

        cloc.describing_function_response(ctrl, omega, (1, 3)).plot()
    """
    from ..analysis.loop import plant_times
    from ..model.controller import Controller
    from ..model.df import describing_function
    from ..model.plant import as_plant

    p = as_plant(plant)
    if isinstance(system, Controller):
        system = system.compile(p)
    resp = describing_function(system, omega, harmonics)
    if p is not None:
        resp = plant_times(resp, p)
    return DescribingFunctionResponse(resp, title)


__all__ = ["bode", "BodeResult", "describing_function_response", "DescribingFunctionResponse",
           "parse_harmonics", "check_run_size", "MAX_RUN_BYTES", "FIGURE_POINTS"]
