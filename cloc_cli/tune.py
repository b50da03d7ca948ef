"""``A_rho`` tuning of CLOC filters (paper Section III-B) and CgLp corner design.

CLOC tuning
-----------
A tuning problem is a CLOC filter (reset lags at ``w_p,m``, linear part ``prod (1 + s/w_z,m) /
(1 + s/w~_p,m)``) and a complex-order target ``alpha + j beta`` over a band ``[f_l, f_h]``.
Its target slopes are ``S_g = 20 alpha`` dB/dec and ``S_p = beta ln(10)`` rad/dec (in deg/dec).

**Objective.** The filter's DF ``G`` (reset part by the Guo-Wang-Xie formula, times the FRF of
the linear part) is evaluated at ``M`` log-spaced frequencies ``f_k`` spanning ``[f_l, f_h]``
inclusive, spacing ``h = log10(f_h / f_l) / (M - 1)`` decades. On each of the ``M - 1``
intervals the slopes are exact finite differences::

    s_g,k = (20 log10|G(f_k+1)| - 20 log10|G(f_k)|) / h           (dB/dec)
    s_p,k = deg(arg(G(f_k+1) / G(f_k))) / h                        (deg/dec)

and the objective is the normalised RMS slope deviation::

    J = sqrt( (1 / (2 (M - 1))) sum_k [ ((s_g,k - S_g) / n_g)^2 + ((s_p,k - S_p) / n_p)^2 ] )

with ``n_g = |S_g|`` (20 dB/dec if ``alpha = 0``) and ``n_p = S_p``. ``J`` is a relative error:
``J = 0.05`` means the local slopes are off by 5 % of the target (RMS over both slopes and the
band); the band-average slopes then deviate by at most ``sqrt(2) J`` relative. Combinations whose
DF is invalid at some ``f_k`` (spectral radius of ``A_rho expm(pi A / w)`` not below 1) get
``J = +inf`` internally and NaN in stored landscapes; they are never reported.

**Search.** Every combination of ``gamma_i`` in ``-1 : step : 1`` (MATLAB range semantics) is
evaluated in fixed-size chunks of the flattened grid (``gamma_1`` varies slowest). Chunks run
inline (``workers=1``), on a local process pool, or on a dask.distributed cluster; the chunking
and the reduction do not depend on the engine, so the results are identical. Finished chunks are
checkpointed (one ``.npz`` each) so an interrupted run resumes. The ``top`` best grid points seed
a bounded L-BFGS-B refinement in ``[-1, 1]^N``; a refined point replaces its seed only if it is
better, so the refined optimum is never worse than the best grid point.

CgLp design
-----------
See :func:`design_cglp`: ``gamma`` from ``(w_r, w_ralpha)``, ``w_ralpha`` from ``gamma``, or
``gamma`` for a required DF phase lead at a given frequency.
"""

from __future__ import annotations

import copy
import hashlib
import io
import json
import math
import os
import shutil
import time
import zipfile
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
import scipy.linalg
import scipy.optimize
import yaml
from pydantic import Field

from . import cglp as cglp_lib
from .artifacts import safe_name, write_atomic
from .blocks import CLOC, CgLp, Finite, PositiveFloat
from .crone import band_from_centre, complex_order_response, crone_poles_zeros, target_slopes
from .df import describing_function, expm_grid, reset_relevant_states
from .errors import AnalysisError, SpecError
from .spec import ControllerFile, StrictModel, load_yaml, validate
from .system import ResetSystem
from .tune_kernel import filter_response_batch, slope_objective_batch, slopes_from_response

TWO_PI = 2 * math.pi
DEFAULT_STEP = 0.05
DEFAULT_POINTS = 21
DEFAULT_TOP = 5
DEFAULT_NONRESET_FACTOR = 10.0
#: Combinations per chunk (fixed: the chunking never depends on the worker count).
CHUNK_SIZE = 1 << 15
#: Runs with more combinations than this need an explicit confirmation (``--yes``).
LARGE_RUN_COMBINATIONS = 50_000_000
#: The full landscape is kept (checkpointed and written to the npz) up to this many combinations.
LANDSCAPE_LIMIT = 20_000_000
_CHECKPOINT_VERSION = 1


# ----------------------------------------------------------------------------- spec


class ClocTuneSpec(StrictModel):
    """Tuning spec of a CLOC filter (``kind: cloc``); see docs/tune.md."""

    kind: Literal["cloc"]
    name: str | None = None
    description: str = ""
    controller: str | None = Field(default=None, description="Controller spec whose CLOC block "
                                   "is tuned (relative to this file)")
    block: int | None = Field(default=None, description="Index of the CLOC block in it")
    alpha: Finite | None = None
    beta: Finite | None = None
    n: int | None = None
    band_hz: list[Finite] | None = None
    centre_hz: Finite | None = None
    decades: Finite | None = None
    poles_hz: list[PositiveFloat] | None = None
    zeros_hz: list[PositiveFloat] | None = None
    nonreset_poles_hz: list[PositiveFloat] | None = None
    nonreset_factor: PositiveFloat | None = None
    slope_band_hz: list[Finite] | None = Field(default=None, description="Sub-band the "
                                               "objective is evaluated on (default: the band)")
    step: Finite | None = None
    points: int | None = None
    top: int | None = None


class CglpTuneSpec(StrictModel):
    """Design spec of a CgLp (``kind: cglp``); exactly one of ``f_ralpha_hz``, ``gamma`` or
    ``phase_lead_deg`` (with ``at_hz``)."""

    kind: Literal["cglp"]
    name: str | None = None
    description: str = ""
    order: Literal[1, 2]
    f_r_hz: PositiveFloat
    f_ralpha_hz: PositiveFloat | None = None
    gamma: Annotated[float, Field(gt=-1, le=1, allow_inf_nan=False)] | None = None
    phase_lead_deg: Finite | None = None
    at_hz: PositiveFloat | None = None
    f_f_hz: PositiveFloat | None = None
    crossover_hz: PositiveFloat | None = None
    damping: PositiveFloat = 1.0


TuneSpec = Annotated[ClocTuneSpec | CglpTuneSpec, Field(discriminator="kind")]


@dataclass(frozen=True)
class ClocProblem:
    """A validated CLOC tuning problem (Hz at this boundary).

    Attributes
    ----------
    name : str
        Output folder name (``DIR/tune/<name>/``).
    alpha, beta : float
        Target order ``alpha + j beta``; ``beta ln 10 > 0``.
    band_hz : tuple of float
        ``(f_l, f_h)`` over which the slopes are matched.
    poles_hz, zeros_hz, nonreset_hz : ndarray, shape (N,)
        Reset-lag poles (in series order), linear zeros and non-reset poles.
    reference_a_rho : ndarray, shape (N,) or None
        ``a_rho`` of the referenced controller's block (e.g. Table I), for comparison.
    controller_path : Path or None
        Controller spec whose block is tuned; ``block`` is its index.
    """

    name: str
    description: str
    alpha: float
    beta: float
    band_hz: tuple[float, float]
    poles_hz: np.ndarray
    zeros_hz: np.ndarray
    nonreset_hz: np.ndarray
    source: str | None = None
    reference_a_rho: np.ndarray | None = None
    controller_path: Path | None = None
    block: int | None = None
    crone: dict | None = None
    slope_band_hz: tuple[float, float] | None = None
    step: float = DEFAULT_STEP
    points: int = DEFAULT_POINTS
    top: int = DEFAULT_TOP

    @property
    def n(self) -> int:
        return int(self.poles_hz.size)

    @property
    def objective_band_hz(self) -> tuple[float, float]:
        """Band the slope objective is evaluated on (``slope_band_hz`` or the band)."""
        return self.slope_band_hz if self.slope_band_hz is not None else self.band_hz

    @property
    def target_slopes(self) -> tuple[float, float]:
        """``(20 alpha dB/dec, beta ln10 in deg/dec)``."""
        g, p = target_slopes(self.alpha, self.beta)
        return float(g), float(p)

    def cloc_block(self, a_rho) -> CLOC:
        """The CLOC block spec with explicit lists and the given ``a_rho``."""
        return CLOC(type="cloc", poles_hz=[float(v) for v in self.poles_hz],
                    zeros_hz=[float(v) for v in self.zeros_hz],
                    nonreset_poles_hz=[float(v) for v in self.nonreset_hz],
                    a_rho=[float(v) for v in a_rho], alpha=self.alpha, beta=self.beta,
                    band_hz=[float(self.band_hz[0]), float(self.band_hz[1])])

    def system(self, a_rho) -> ResetSystem:
        """The compiled CLOC filter (the core model) with reset factors ``a_rho``."""
        return self.cloc_block(a_rho).compile()


@dataclass(frozen=True)
class CglpProblem:
    """A validated CgLp design problem (see :func:`design_cglp`)."""

    name: str
    description: str
    spec: CglpTuneSpec
    source: str | None = None

    @property
    def mode(self) -> str:
        s = self.spec
        if s.f_ralpha_hz is not None:
            return "corner"
        if s.gamma is not None:
            return "gamma"
        return "phase_lead"


def check_step(step, key_path: str = "step", file: str | None = None) -> float:
    """Validate the grid step ``delta`` in (0, 2]."""
    if not isinstance(step, int | float) or not math.isfinite(step) or not 0 < step <= 2:
        raise SpecError(f"expected a grid step delta in (0, 2]; found {step!r}", file=file,
                        key_path=key_path)
    return float(step)


def check_points(points, key_path: str = "points", file: str | None = None) -> int:
    """Validate the number of band frequencies ``M >= 3``."""
    if isinstance(points, bool) or not isinstance(points, int) or points < 3:
        raise SpecError(f"expected an integer number of band frequencies >= 3; found {points!r}",
                        file=file, key_path=key_path)
    return points


def check_top(top, key_path: str = "top", file: str | None = None) -> int:
    if isinstance(top, bool) or not isinstance(top, int) or top < 1:
        raise SpecError(f"expected an integer >= 1; found {top!r}", file=file, key_path=key_path)
    return top


def _check_band(band, file, key_path="band_hz") -> tuple[float, float]:
    if band is None or len(band) != 2:
        found = "none" if band is None else f"{len(band)} entries"
        raise SpecError(f"expected a band [f_l, f_h] with 2 entries; found {found}", file=file,
                        key_path=key_path)
    f_l, f_h = float(band[0]), float(band[1])
    if not (math.isfinite(f_l) and math.isfinite(f_h) and f_l > 0):
        raise SpecError(f"expected positive finite band edges; found [{f_l}, {f_h}]", file=file,
                        key_path=key_path)
    if not f_l < f_h:
        raise SpecError(f"expected f_l < f_h; found [{f_l}, {f_h}]", file=file, key_path=key_path)
    return f_l, f_h


def _check_target(alpha, beta, file):
    if alpha is None:
        raise SpecError("expected the real part alpha of the target order; found it missing",
                        file=file, key_path="alpha")
    if beta is None:
        raise SpecError("expected the imaginary part beta of the target order; found it missing",
                        file=file, key_path="beta")
    if not beta > 0:
        raise SpecError(f"expected beta > 0 (a positive phase slope beta ln10 rad/dec); found "
                        f"beta = {beta} (phase slope {math.degrees(beta * math.log(10)):.6g} "
                        "deg/dec)", file=file, key_path="beta")


def load_tuning_spec(path: str | Path) -> ClocProblem | CglpProblem:
    """Load and validate a tuning spec (``kind: cloc`` or ``kind: cglp``).

    Raises
    ------
    SpecError
        On any invalid value, naming the file and key (``expected ...; found ...``).
    """
    path = Path(path)
    file = str(path)
    data = load_yaml(path)
    spec = validate(TuneSpec, data, file) if "kind" in data else None
    if spec is None:
        raise SpecError("expected this key (cloc or cglp); found it missing", file=file,
                        key_path="kind")
    name = safe_name(spec.name or path.stem, "tune")
    if isinstance(spec, CglpTuneSpec):
        return _cglp_problem(spec, name, file)
    return _cloc_problem(spec, name, path)


def _cglp_problem(spec: CglpTuneSpec, name: str, file: str) -> CglpProblem:
    given = [k for k in ("f_ralpha_hz", "gamma", "phase_lead_deg") if getattr(spec, k) is not None]
    if len(given) != 1:
        raise SpecError("expected exactly one of f_ralpha_hz, gamma or phase_lead_deg; found "
                        + (", ".join(given) if given else "none"), file=file)
    if spec.phase_lead_deg is not None:
        if spec.at_hz is None:
            raise SpecError("expected at_hz (the frequency of the required phase lead); found "
                            "it missing", file=file, key_path="at_hz")
        if not 0 < spec.phase_lead_deg < 90 * spec.order:
            raise SpecError(f"expected a phase lead in (0, {90 * spec.order}) deg; found "
                            f"{spec.phase_lead_deg}", file=file, key_path="phase_lead_deg")
    if spec.f_ralpha_hz is not None and spec.f_ralpha_hz > spec.f_r_hz:
        raise SpecError(f"expected f_ralpha_hz <= f_r_hz (the reset corner shifts upward); found "
                        f"{spec.f_ralpha_hz} > {spec.f_r_hz}", file=file, key_path="f_ralpha_hz")
    if spec.f_f_hz is None and spec.crossover_hz is None:
        raise SpecError("expected f_f_hz, or crossover_hz to default it from (10 x crossover); "
                        "found neither", file=file, key_path="f_f_hz")
    return CglpProblem(name=name, description=spec.description, spec=spec, source=file)


_FILTER_KEYS = ("n", "band_hz", "centre_hz", "decades", "poles_hz", "zeros_hz",
                "nonreset_poles_hz", "nonreset_factor")


def _cloc_problem(spec: ClocTuneSpec, name: str, path: Path) -> ClocProblem:
    file = str(path)
    step = check_step(spec.step if spec.step is not None else DEFAULT_STEP, "step", file)
    points = check_points(spec.points if spec.points is not None else DEFAULT_POINTS, "points",
                          file)
    top = check_top(spec.top if spec.top is not None else DEFAULT_TOP, "top", file)
    slope_band = None
    if spec.slope_band_hz is not None:
        slope_band = _check_band(spec.slope_band_hz, file, "slope_band_hz")
    common = dict(name=name, description=spec.description, source=file, step=step, points=points,
                  top=top, slope_band_hz=slope_band)
    if spec.controller is not None:
        clash = [k for k in _FILTER_KEYS if getattr(spec, k) is not None]
        if clash:
            raise SpecError(f"expected the filter from the controller file only; found {clash[0]}"
                            " here as well", file=file, key_path=clash[0])
        ctrl_path = (path.parent / spec.controller).resolve()
        if not ctrl_path.exists():
            raise SpecError(f"expected an existing controller spec; found no {ctrl_path}",
                            file=file, key_path="controller")
        ctrl = validate(ControllerFile, load_yaml(ctrl_path), str(ctrl_path))
        blocks = ctrl.controller.blocks
        cloc_idx = [i for i, b in enumerate(blocks) if b.type == "cloc"]
        if spec.block is None:
            if len(cloc_idx) != 1:
                raise SpecError(f"expected exactly one cloc block in {ctrl_path} (or give block:);"
                                f" found {len(cloc_idx)}", file=file, key_path="controller")
            idx = cloc_idx[0]
        else:
            idx = spec.block
            if idx not in cloc_idx:
                raise SpecError(f"expected the index of a cloc block (one of {cloc_idx}); found "
                                f"{idx}", file=file, key_path="block")
        blk: CLOC = blocks[idx]
        alpha = spec.alpha if spec.alpha is not None else blk.alpha
        beta = spec.beta if spec.beta is not None else blk.beta
        _check_target(alpha, beta, file)
        band = blk.band()
        if band is None:
            raise SpecError("expected a band (band_hz or centre_hz + decades) on the controller's "
                            "cloc block to match slopes over; found none", file=str(ctrl_path),
                            key_path=f"controller.blocks[{idx}]")
        band = _check_band(band, str(ctrl_path), f"controller.blocks[{idx}].band_hz")
        try:
            poles, zeros = blk.poles_zeros_hz()
            nonreset = blk.nonreset_poles()
        except SpecError as err:
            raise err.located(file=str(ctrl_path), prefix=f"controller.blocks[{idx}]") from None
        return ClocProblem(alpha=float(alpha), beta=float(beta), band_hz=band,
                           poles_hz=np.asarray(poles, float), zeros_hz=np.asarray(zeros, float),
                           nonreset_hz=np.asarray(nonreset, float),
                           reference_a_rho=np.asarray(blk.a_rho, float),
                           controller_path=ctrl_path, block=idx, **common)
    if spec.block is not None:
        raise SpecError("expected block only together with controller; found no controller",
                        file=file, key_path="block")
    _check_target(spec.alpha, spec.beta, file)
    if spec.band_hz is not None and spec.centre_hz is not None:
        raise SpecError("expected band_hz or centre_hz + decades, not both", file=file,
                        key_path="centre_hz")
    if spec.band_hz is not None:
        band = _check_band(spec.band_hz, file)
    elif spec.centre_hz is not None or spec.decades is not None:
        if spec.centre_hz is None or spec.decades is None:
            raise SpecError("expected both centre_hz and decades; found only one", file=file,
                            key_path="centre_hz" if spec.centre_hz is None else "decades")
        if not (spec.centre_hz > 0 and spec.decades > 0):
            raise SpecError(f"expected centre_hz > 0 and decades > 0 (a non-empty band); found "
                            f"{spec.centre_hz}, {spec.decades}", file=file, key_path="decades")
        band = _check_band(band_from_centre(spec.centre_hz, spec.decades), file)
    else:
        raise SpecError("expected band_hz, or centre_hz and decades; found neither", file=file,
                        key_path="band_hz")
    crone = None
    if spec.poles_hz is not None or spec.zeros_hz is not None:
        if spec.poles_hz is None or spec.zeros_hz is None:
            raise SpecError("expected both poles_hz and zeros_hz; found only one", file=file,
                            key_path="poles_hz" if spec.poles_hz is None else "zeros_hz")
        if len(spec.poles_hz) != len(spec.zeros_hz) or not spec.poles_hz:
            raise SpecError(f"expected as many zeros as poles (>= 1); found {len(spec.zeros_hz)} "
                            f"zeros and {len(spec.poles_hz)} poles", file=file, key_path="zeros_hz")
        if spec.n is not None and spec.n != len(spec.poles_hz):
            raise SpecError(f"expected n = {len(spec.poles_hz)} (the list length); found {spec.n}",
                            file=file, key_path="n")
        poles, zeros = np.asarray(spec.poles_hz, float), np.asarray(spec.zeros_hz, float)
    else:
        if spec.n is None or isinstance(spec.n, bool) or spec.n < 1 or spec.n > 12:
            raise SpecError(f"expected N, the number of pole/zero pairs, an integer in [1, 12]; "
                            f"found {spec.n!r}", file=file, key_path="n")
        poles, zeros = crone_poles_zeros(spec.alpha, band[0], band[1], spec.n)
        crone = {"alpha": float(spec.alpha), "n": int(spec.n)}
    n = poles.size
    if spec.nonreset_poles_hz is not None:
        if spec.nonreset_factor is not None:
            raise SpecError("expected nonreset_poles_hz or nonreset_factor, not both", file=file,
                            key_path="nonreset_factor")
        if len(spec.nonreset_poles_hz) != n:
            raise SpecError(f"expected {n} non-reset poles (one per pair); found "
                            f"{len(spec.nonreset_poles_hz)}", file=file,
                            key_path="nonreset_poles_hz")
        nonreset = np.asarray(spec.nonreset_poles_hz, float)
    else:
        factor = spec.nonreset_factor if spec.nonreset_factor is not None \
            else DEFAULT_NONRESET_FACTOR
        nonreset = np.full(n, factor * band[1])
    return ClocProblem(alpha=float(spec.alpha), beta=float(spec.beta), band_hz=band,
                       poles_hz=poles, zeros_hz=zeros, nonreset_hz=nonreset, crone=crone,
                       **common)


# ----------------------------------------------------------------------------- model


@dataclass(frozen=True)
class SlopeModel:
    """Everything about a problem's DF at the band frequencies that does not depend on
    ``A_rho`` (see :mod:`cloc_cli.tune_kernel` for the formulas).

    Attributes
    ----------
    omega : ndarray, shape (M,)
        Band frequencies (rad/s), log spaced over ``[w_l, w_h]`` inclusive.
    E : ndarray, shape (M, N, N)
    u : ndarray, shape (M, N)
    P : ndarray of complex, shape (M,)
    Q : ndarray of complex, shape (M, N)
    log10_step : float
        Grid spacing (decades).
    target_gain, target_phase : float
        ``20 alpha`` dB/dec and ``beta ln10`` in deg/dec.
    scale_gain, scale_phase : float
        Normalisers ``n_g``, ``n_p`` of the objective.
    """

    omega: np.ndarray
    E: np.ndarray
    u: np.ndarray
    P: np.ndarray
    Q: np.ndarray
    log10_step: float
    target_gain: float
    target_phase: float
    scale_gain: float
    scale_phase: float

    @property
    def n(self) -> int:
        return self.u.shape[1]

    @property
    def points(self) -> int:
        return self.omega.size


def build_model(problem: ClocProblem, points: int | None = None) -> SlopeModel:
    """Precompute the ``A_rho``-independent part of the filter DF at ``points`` band
    frequencies (default: the problem's).

    Works on the compiled CLOC filter (:meth:`ClocProblem.system`, the core model): its reset
    states ``x1`` (the series lags) and the linear rest ``x2`` (downstream, never reset). The DF
    is ``G = c(w)^T X1 + d(w)`` with ``c^T = C1 + C2 (jwI - A22)^-1 A21`` and
    ``d = D + C2 (jwI - A22)^-1 B2``; with ``r^T = c^T (jwI - A11)^-1`` and the Guo formula this is
    ``G = P + Q . g`` where only ``g = (I + A_rho E)^-1 A_rho u`` depends on ``A_rho``.
    """
    M = check_points(problem.points if points is None else points)
    f_l, f_h = problem.objective_band_hz
    omega = TWO_PI * np.logspace(math.log10(f_l), math.log10(f_h), M)
    system = problem.system(np.zeros(problem.n))  # structure only: every lag reset
    i1 = np.flatnonzero(system.reset_mask)
    i2 = np.flatnonzero(~system.reset_mask)
    if not np.array_equal(reset_relevant_states(system), system.reset_mask):
        raise AnalysisError("the fast tuning model needs the reset lags first in the chain")
    A, B, C = system.A[np.ix_(i1, i1)], system.B[i1], system.C[i1]
    if np.any(np.triu(A, 1)):
        raise AnalysisError("the fast tuning model needs lower-triangular reset dynamics")
    n = A.shape[0]
    eye = np.eye(n)
    jw = (1j * omega).reshape(-1, 1, 1)
    # downstream linear part seen from the reset states: c(w) (M, n) and d(w) (M,)
    A22 = system.A[np.ix_(i2, i2)]
    h = np.linalg.solve(np.swapaxes(jw * np.eye(i2.size) - A22, 1, 2),
                        np.broadcast_to(system.C[i2].astype(complex).reshape(-1, 1),
                                        (M, i2.size, 1)))[..., 0]
    c_eff = C + h @ system.A[np.ix_(i2, i1)]
    d_eff = system.D + h @ system.B[i2]
    E = np.tril(expm_grid(A, np.pi / omega))  # exact: A is lower triangular
    lam = omega.reshape(-1, 1, 1) ** 2 * eye + A @ A
    lb = np.linalg.solve(lam, np.broadcast_to(B.reshape(n, 1), (M, n, 1)))[..., 0]
    Delta = eye + E
    u = np.einsum("mij,mj->mi", Delta, lb)
    r = np.linalg.solve(np.swapaxes(jw * eye - A, 1, 2), c_eff[..., None])[..., 0]
    c1 = np.einsum("mi,mij->mj", r, Delta)
    kf = 2 * omega**2 / np.pi
    P = r @ B + d_eff + 1j * kf * np.einsum("mi,mi->m", c1, lb)
    Q = -1j * kf[:, None] * c1
    gain, phase = problem.target_slopes
    return SlopeModel(omega=omega, E=np.ascontiguousarray(E), u=np.ascontiguousarray(u),
                      P=P, Q=np.ascontiguousarray(Q),
                      log10_step=float(math.log10(f_h / f_l) / (M - 1)), target_gain=gain,
                      target_phase=phase, scale_gain=abs(gain) if gain != 0 else 20.0,
                      scale_phase=abs(phase))


@dataclass(frozen=True)
class BatchObjective:
    """Objective and band-average slopes of a batch of combinations, each shape (S,)."""

    objective: np.ndarray
    gain_slope: np.ndarray
    phase_slope: np.ndarray
    valid: np.ndarray


def evaluate(model: SlopeModel, gammas) -> BatchObjective:
    """Objective ``J`` (module docstring) of many combinations at once (numba kernel).

    Parameters
    ----------
    gammas : array_like, shape (S, N)
        Reset factors in [-1, 1], one combination per row.

    Returns
    -------
    BatchObjective
        ``objective`` is +inf where the DF is invalid.
    """
    gammas = np.ascontiguousarray(np.atleast_2d(np.asarray(gammas, dtype=float)))
    S = gammas.shape[0]
    obj = np.empty(S)
    gs = np.empty(S)
    ps = np.empty(S)
    ok = np.empty(S, dtype=np.bool_)
    slope_objective_batch(model.E, model.u, np.ascontiguousarray(model.P.real),
                          np.ascontiguousarray(model.P.imag), np.ascontiguousarray(model.Q.real),
                          np.ascontiguousarray(model.Q.imag), gammas, model.log10_step,
                          model.target_gain, model.target_phase, model.scale_gain,
                          model.scale_phase, obj, gs, ps, ok)
    obj = np.where(ok, obj, np.inf)
    return BatchObjective(obj, gs, ps, ok)


def objective_from_response(model: SlopeModel, G: np.ndarray) -> np.ndarray:
    """``J`` of responses ``G`` (S, M) at the model's frequencies (numpy path), shape (S,)."""
    sg, sp = slopes_from_response(np.atleast_2d(G), model.log10_step)
    eg = (sg - model.target_gain) / model.scale_gain
    ep = (sp - model.target_phase) / model.scale_phase
    return np.sqrt((np.sum(eg**2, axis=1) + np.sum(ep**2, axis=1)) / (2 * (model.points - 1)))


def _objective_of_responses(model: SlopeModel, G: np.ndarray, ok: np.ndarray) -> BatchObjective:
    """Objective and band-average slopes of responses ``G`` (S, M); ``ok`` (S,) valid DFs."""
    obj = np.where(ok, objective_from_response(model, G), np.inf)
    db = 20 * np.log10(np.abs(G))
    span = model.log10_step * (model.points - 1)
    dphi = np.degrees(np.angle(G[:, 1:] * np.conj(G[:, :-1])))
    return BatchObjective(obj, (db[:, -1] - db[:, 0]) / span, dphi.sum(axis=1) / span, ok)


def evaluate_numpy(model: SlopeModel, gammas) -> BatchObjective:
    """Same as :func:`evaluate` through the numpy batched response (vectorised reference)."""
    gammas = np.atleast_2d(np.asarray(gammas, dtype=float))
    G, ok = filter_response_batch(model.E, model.u, model.P, model.Q, gammas)
    return _objective_of_responses(model, G, ok)


def evaluate_reference(problem: ClocProblem, gammas, points: int | None = None
                       ) -> BatchObjective:
    """One combination at a time through the core :func:`cloc_cli.df.describing_function` of
    the compiled CLOC block (slow reference for tests and benchmarks)."""
    model = build_model(problem, points)
    responses = [describing_function(problem.system(g), model.omega)
                 for g in np.atleast_2d(np.asarray(gammas, dtype=float))]
    G = np.array([hr.harmonic(1) for hr in responses])
    ok = np.array([bool(np.all(hr.valid)) for hr in responses])
    return _objective_of_responses(model, G, ok)


# ----------------------------------------------------------------------------- grid sweep


def grid_values(step: float) -> np.ndarray:
    """``-1 : step : 1`` (MATLAB range semantics), shape (G,)."""
    step = check_step(step)
    count = int(math.floor(2.0 / step + 1e-9)) + 1
    # rounded so that e.g. -1 + 45 * 0.02 is written as -0.1, not -0.09999999999999998
    return np.minimum(np.round(-1.0 + step * np.arange(count), 12), 1.0)


@dataclass(frozen=True)
class SweepPlan:
    """Chunking of the flattened grid ``values^N`` (row-major, ``gamma_1`` slowest)."""

    n: int
    values: np.ndarray
    chunk_size: int = CHUNK_SIZE

    @property
    def total(self) -> int:
        return int(self.values.size) ** self.n

    @property
    def n_chunks(self) -> int:
        return -(-self.total // self.chunk_size)

    def chunk_range(self, chunk: int) -> tuple[int, int]:
        start = chunk * self.chunk_size
        return start, min(self.total, start + self.chunk_size)

    def gammas(self, flat_index: np.ndarray) -> np.ndarray:
        """Combinations for flat indices, shape (S, N)."""
        g = self.values.size
        digits = np.empty((flat_index.size, self.n), dtype=np.int64)
        rest = np.asarray(flat_index, dtype=np.int64)
        for m in range(self.n - 1, -1, -1):
            digits[:, m] = rest % g
            rest = rest // g
        return self.values[digits]


@dataclass(frozen=True)
class ChunkResult:
    """Result of one chunk: its ``top`` best points and (optionally) its landscape."""

    chunk: int
    index: np.ndarray        # (k,) int64 flat indices
    objective: np.ndarray    # (k,) float64, finite
    gain_slope: np.ndarray   # (k,)
    phase_slope: np.ndarray  # (k,)
    landscape: np.ndarray | None  # (S,) float32, NaN where invalid


def run_chunk(model: SlopeModel, plan: SweepPlan, chunk: int, top: int, keep_landscape: bool
              ) -> ChunkResult:
    """Evaluate one chunk of the grid (pure function of its arguments)."""
    start, stop = plan.chunk_range(chunk)
    idx = np.arange(start, stop, dtype=np.int64)
    res = evaluate(model, plan.gammas(idx))
    order = np.lexsort((idx, res.objective))[:top]
    order = order[np.isfinite(res.objective[order])]
    land = None
    if keep_landscape:
        land = np.where(res.valid, res.objective, np.nan).astype(np.float32)
    return ChunkResult(chunk, idx[order], res.objective[order], res.gain_slope[order],
                       res.phase_slope[order], land)


_WORKER: dict = {}


def _pool_init(model, plan, top, keep):
    _WORKER.update(model=model, plan=plan, top=top, keep=keep)


def _pool_chunk(chunk: int) -> ChunkResult:
    w = _WORKER
    return run_chunk(w["model"], w["plan"], chunk, w["top"], w["keep"])


def _save_chunk(directory: Path, res: ChunkResult) -> None:
    arrays = dict(index=res.index, objective=res.objective, gain_slope=res.gain_slope,
                  phase_slope=res.phase_slope)
    if res.landscape is not None:
        arrays["landscape"] = res.landscape
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    write_atomic(directory / f"chunk_{res.chunk:08d}.npz", buf.getvalue())


def _load_chunk(path: Path, chunk: int) -> ChunkResult | None:
    try:
        with np.load(path) as z:
            land = z["landscape"] if "landscape" in z.files else None
            return ChunkResult(chunk, z["index"], z["objective"], z["gain_slope"],
                               z["phase_slope"], land)
    except (OSError, ValueError, KeyError, zipfile.BadZipFile):
        return None


def checkpoint_key(model: SlopeModel, plan: SweepPlan, top: int, keep: bool) -> str:
    """Hash identifying a sweep (model arrays, grid, chunking, top, landscape flag)."""
    h = hashlib.sha256()
    h.update(json.dumps(dict(v=_CHECKPOINT_VERSION, n=plan.n, chunk=plan.chunk_size, top=top,
                             keep=keep, step=[float(plan.values[1] - plan.values[0])
                                              if plan.values.size > 1 else 0.0],
                             targets=[model.target_gain, model.target_phase, model.scale_gain,
                                      model.scale_phase, model.log10_step])).encode())
    for arr in (plan.values, model.omega, model.E, model.u, model.P, model.Q):
        h.update(np.ascontiguousarray(arr).tobytes())
    return h.hexdigest()


def _open_checkpoints(directory: Path, key: str, plan: SweepPlan) -> dict[int, ChunkResult]:
    directory.mkdir(parents=True, exist_ok=True)
    manifest = directory / "manifest.json"
    done: dict[int, ChunkResult] = {}
    try:
        same = json.loads(manifest.read_text()).get("key") == key
    except (OSError, ValueError):
        same = False
    if not same:
        for p in directory.glob("chunk_*.npz"):
            p.unlink()
        write_atomic(manifest, json.dumps({"key": key, "chunks": plan.n_chunks}).encode())
        return done
    for p in sorted(directory.glob("chunk_*.npz")):
        try:
            chunk = int(p.stem.split("_")[1])
        except (IndexError, ValueError):
            continue
        if 0 <= chunk < plan.n_chunks:
            res = _load_chunk(p, chunk)
            if res is not None:
                done[chunk] = res
    return done


def clear_checkpoints(directory: str | Path) -> None:
    """Delete a sweep's checkpoint folder (after its artifacts are written)."""
    shutil.rmtree(directory, ignore_errors=True)


ProgressFn = Callable[[int, int], None]


@dataclass(frozen=True)
class SweepResult:
    """Reduced result of a grid sweep.

    Attributes
    ----------
    values : ndarray, shape (G,)
        Grid of each ``gamma_i``.
    gammas, objective, gain_slope, phase_slope : ndarray
        The ``top`` best grid points, best first: shapes (K, N), (K,), (K,), (K,).
    landscape : ndarray of float32, shape (G,) * N, or None
        Objective on the whole grid (NaN where invalid); None above ``LANDSCAPE_LIMIT``.
    combinations, evaluations : int
        Grid size and DF evaluations (combinations x frequencies).
    resumed_chunks : int
        Chunks taken from checkpoints.
    """

    values: np.ndarray
    gammas: np.ndarray
    objective: np.ndarray
    gain_slope: np.ndarray
    phase_slope: np.ndarray
    landscape: np.ndarray | None
    combinations: int
    evaluations: int
    chunks: int
    resumed_chunks: int


def _iter_pool(chunks, model, plan, top, keep, workers):
    import concurrent.futures as cf
    import multiprocessing as mp

    ctx = mp.get_context("fork" if "fork" in mp.get_all_start_methods() else "spawn")
    with cf.ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_pool_init,
                                initargs=(model, plan, top, keep)) as ex:
        futures = [ex.submit(_pool_chunk, c) for c in chunks]
        try:
            for fut in cf.as_completed(futures):
                yield fut.result()
        except BaseException:
            for fut in futures:
                fut.cancel()
            raise


def connect_scheduler(address: str, timeout_s: float = 10.0):
    """A dask.distributed ``Client`` for ``address``; an unreachable scheduler is a
    :class:`SpecError` naming ``--scheduler`` (raised before any checkpoint is written)."""
    from distributed import Client

    try:
        return Client(address, set_as_default=False, timeout=f"{timeout_s}s")
    except (OSError, TimeoutError, ValueError) as err:
        raise SpecError(f"expected a reachable dask scheduler; found {address!r} ({err})",
                        key_path="--scheduler") from None


def _iter_dask(chunks, model, plan, top, keep, client):
    from distributed import as_completed

    model_f = client.scatter(model, broadcast=True)
    plan_f = client.scatter(plan, broadcast=True)
    futures = [client.submit(run_chunk, model_f, plan_f, c, top, keep, pure=False)
               for c in chunks]
    try:
        for fut in as_completed(futures, loop=client.loop):
            yield fut.result()
    finally:
        client.cancel(futures)


def sweep(model: SlopeModel, step: float, top: int = DEFAULT_TOP, workers: int = 1,
          scheduler: str | None = None, checkpoint_dir: str | Path | None = None,
          progress: ProgressFn | None = None, chunk_size: int = CHUNK_SIZE,
          keep_landscape: bool | None = None) -> SweepResult:
    """Evaluate every combination of ``gamma_i`` in ``-1 : step : 1`` and keep the best.

    Parameters
    ----------
    model : SlopeModel
    step : float
        Grid step ``delta`` in (0, 2].
    top : int
        Number of best grid points kept.
    workers : int
        Local processes (1 = in this process). Ignored when ``scheduler`` is given.
    scheduler : str, optional
        Address of a dask.distributed scheduler to run the chunks on.
    checkpoint_dir : path, optional
        Folder for per-chunk checkpoints; chunks found there (same sweep) are not recomputed.
    progress : callable, optional
        ``progress(done_chunks, total_chunks)`` after each chunk.
    keep_landscape : bool, optional
        Keep the whole objective landscape (default: if at most ``LANDSCAPE_LIMIT``
        combinations).

    Returns
    -------
    SweepResult
        Identical for any ``workers``/``scheduler`` and across resumes.
    """
    values = grid_values(step)
    top = check_top(top)
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise SpecError(f"expected workers >= 1; found {workers!r}", key_path="--workers")
    plan = SweepPlan(model.n, values, chunk_size)
    keep = plan.total <= LANDSCAPE_LIMIT if keep_landscape is None else bool(keep_landscape)
    client = connect_scheduler(scheduler) if scheduler is not None else None
    try:
        return _sweep(model, plan, top, keep, workers, client, checkpoint_dir, progress)
    finally:
        if client is not None:
            client.close()


def _sweep(model, plan, top, keep, workers, client, checkpoint_dir, progress) -> SweepResult:
    values = plan.values
    done: dict[int, ChunkResult] = {}
    ckpt = None
    if checkpoint_dir is not None:
        ckpt = Path(checkpoint_dir)
        done = _open_checkpoints(ckpt, checkpoint_key(model, plan, top, keep), plan)
    resumed = len(done)
    todo = [c for c in range(plan.n_chunks) if c not in done]
    if progress:
        progress(len(done), plan.n_chunks)
    if todo:
        if client is not None:
            results = _iter_dask(todo, model, plan, top, keep, client)
        elif workers > 1 and len(todo) > 1:
            evaluate(model, np.zeros((1, model.n)))  # compile once before forking
            results = _iter_pool(todo, model, plan, top, keep, min(workers, len(todo)))
        else:
            results = (run_chunk(model, plan, c, top, keep) for c in todo)
        for res in results:
            done[res.chunk] = res
            if ckpt is not None:
                _save_chunk(ckpt, res)
            if progress:
                progress(len(done), plan.n_chunks)
    parts = [done[c] for c in range(plan.n_chunks)]
    index = np.concatenate([p.index for p in parts])
    obj = np.concatenate([p.objective for p in parts])
    order = np.lexsort((index, obj))[:top]
    if order.size == 0:
        raise SpecError("expected at least one combination with a valid DF in the band; found "
                        "none")
    gs = np.concatenate([p.gain_slope for p in parts])[order]
    ps = np.concatenate([p.phase_slope for p in parts])[order]
    land = None
    if keep:
        land = np.concatenate([p.landscape for p in parts]).reshape((values.size,) * plan.n)
    return SweepResult(values=values, gammas=plan.gammas(index[order]), objective=obj[order],
                       gain_slope=gs, phase_slope=ps, landscape=land, combinations=plan.total,
                       evaluations=plan.total * model.points, chunks=plan.n_chunks,
                       resumed_chunks=resumed)


# ----------------------------------------------------------------------------- refinement


@dataclass(frozen=True)
class TunePoint:
    """One candidate ``A_rho`` with its objective and band-average slopes."""

    gammas: np.ndarray
    objective: float
    gain_slope: float
    phase_slope: float
    source: str  # "grid" | "refined" | "reference"

    def row(self) -> dict:
        out = {f"gamma_{i + 1}": float(g) for i, g in enumerate(self.gammas)}
        out.update(gain_slope_db_per_dec=self.gain_slope,
                   phase_slope_deg_per_dec=self.phase_slope, objective=self.objective,
                   source=self.source)
        return out


def point(model: SlopeModel, gammas, source: str) -> TunePoint:
    res = evaluate(model, np.asarray(gammas, float)[None, :])
    return TunePoint(np.asarray(gammas, float).copy(), float(res.objective[0]),
                     float(res.gain_slope[0]), float(res.phase_slope[0]), source)


@dataclass(frozen=True)
class Refinement:
    """Refined points (one per seed, never worse than its seed) and the DF evaluations used."""

    points: list[TunePoint]
    evaluations: int


def refine(model: SlopeModel, seeds, max_iter: int = 200) -> Refinement:
    """Bounded L-BFGS-B from each seed in ``[-1, 1]^N`` on the objective ``J``.

    Parameters
    ----------
    seeds : array_like, shape (K, N)

    Returns
    -------
    Refinement
        ``points[i]`` is the better of seed ``i`` and its local optimum (source ``refined``).
    """
    seeds = np.atleast_2d(np.asarray(seeds, float))
    n = seeds.shape[1]
    history: list[float] = []  # every objective evaluation, in order

    def fun(x):
        v = float(evaluate(model, x[None, :]).objective[0])
        history.append(v)
        return v if math.isfinite(v) else 1e6

    out = []
    for seed in seeds:
        start = len(history)
        res = scipy.optimize.minimize(fun, seed, method="L-BFGS-B", bounds=[(-1.0, 1.0)] * n,
                                      options=dict(maxiter=max_iter, ftol=1e-14, gtol=1e-10))
        f0 = history[start]  # L-BFGS-B evaluates the seed first
        x = np.clip(res.x, -1.0, 1.0) if res.fun < f0 else seed
        out.append(point(model, x, "refined"))
    # + one evaluation per seed in point(): all DF evaluations are counted
    return Refinement(out, (len(history) + len(out)) * model.points)


# ----------------------------------------------------------------------------- full tuning


@dataclass(frozen=True)
class LandscapeSlice:
    """Objective on the grid of ``gamma_i`` x ``gamma_j`` with the others at the grid optimum
    (``j = i`` for ``N = 1``: a 1-D curve). ``objective`` shape (G, G) or (G,), NaN invalid."""

    i: int
    j: int
    values: np.ndarray
    objective: np.ndarray


@dataclass(frozen=True)
class TuneResult:
    """Result of :func:`tune_cloc`.

    Attributes
    ----------
    best : list of TunePoint
        Top ``K`` of grid and refined points, best first (``best[0]`` is the best overall).
    best_grid, best_refined : TunePoint
    reference : TunePoint or None
        The referenced controller's ``a_rho`` (e.g. Table I) under the same objective.
    improvement : float
        Relative objective reduction of refinement over the best grid point.
    """

    problem: ClocProblem
    model: SlopeModel
    step: float
    sweep: SweepResult
    refinement: Refinement
    best: list[TunePoint]
    best_grid: TunePoint
    best_refined: TunePoint
    reference: TunePoint | None
    slices: list[LandscapeSlice] = field(default_factory=list)

    @property
    def improvement(self) -> float:
        g = self.best_grid.objective
        return (g - self.best_refined.objective) / g if g > 0 else 0.0

    @property
    def tuned_a_rho(self) -> np.ndarray:
        return self.best[0].gammas


@dataclass(frozen=True)
class RunEstimate:
    """Size and estimated duration of a sweep."""

    combinations: int
    evaluations: int
    chunks: int
    seconds: float
    large: bool


def estimate_run(problem: ClocProblem, step: float, points: int, workers: int = 1
                 ) -> RunEstimate:
    """Grid size and time estimate (from timing a small batch in this process)."""
    model = build_model(problem, points)
    plan = SweepPlan(problem.n, grid_values(step))
    probe = np.random.default_rng(0).uniform(-1, 1, size=(4096, problem.n))
    evaluate(model, probe[:2])  # compile
    t0 = time.perf_counter()
    evaluate(model, probe)
    rate = probe.shape[0] / max(time.perf_counter() - t0, 1e-9)
    seconds = plan.total / rate / max(1, workers)
    return RunEstimate(plan.total, plan.total * model.points, plan.n_chunks, seconds,
                       plan.total > LARGE_RUN_COMBINATIONS)


def landscape_slices(model: SlopeModel, values: np.ndarray, centre: np.ndarray,
                     landscape: np.ndarray | None = None) -> list[LandscapeSlice]:
    """Slices of the objective through ``centre`` (a grid point) along every pair of axes:
    cut from the sweep's ``landscape`` when it was kept, evaluated otherwise."""
    n = centre.size
    out = []
    if landscape is not None:
        at = [int(np.argmin(np.abs(values - c))) for c in centre]
        pairs = [(0, 0)] if n == 1 else [(i, j) for i in range(n) for j in range(i + 1, n)]
        for i, j in pairs:
            index = list(at)
            index[i] = slice(None)
            index[j] = slice(None)
            out.append(LandscapeSlice(i, j, values, np.asarray(landscape[tuple(index)], float)))
        return out
    if n == 1:
        res = evaluate(model, values[:, None])
        return [LandscapeSlice(0, 0, values, np.where(res.valid, res.objective, np.nan))]
    gi, gj = np.meshgrid(values, values, indexing="ij")
    for i in range(n):
        for j in range(i + 1, n):
            combos = np.repeat(centre[None, :], gi.size, axis=0)
            combos[:, i] = gi.ravel()
            combos[:, j] = gj.ravel()
            res = evaluate(model, combos)
            obj = np.where(res.valid, res.objective, np.nan).reshape(gi.shape)
            out.append(LandscapeSlice(i, j, values, obj))
    return out


def tune_cloc(problem: ClocProblem, step: float | None = None, points: int | None = None,
              top: int | None = None, workers: int = 1, scheduler: str | None = None,
              checkpoint_dir: str | Path | None = None, progress: ProgressFn | None = None,
              chunk_size: int = CHUNK_SIZE) -> TuneResult:
    """Grid sweep + refinement of ``A_rho`` for a CLOC problem (module docstring).

    ``step``, ``points``, ``top`` default to the problem's (spec) values.
    """
    step = check_step(problem.step if step is None else step, "--step")
    points = check_points(problem.points if points is None else points, "--points")
    top = check_top(problem.top if top is None else top, "--top")
    model = build_model(problem, points)
    sw = sweep(model, step, top=top, workers=workers, scheduler=scheduler,
               checkpoint_dir=checkpoint_dir, progress=progress, chunk_size=chunk_size)
    grid_points = [TunePoint(g, float(o), float(a), float(p), "grid")
                   for g, o, a, p in zip(sw.gammas, sw.objective, sw.gain_slope, sw.phase_slope,
                                         strict=True)]
    ref = refine(model, sw.gammas)
    refined: list[TunePoint] = []
    for p in ref.points:
        if not any(np.allclose(p.gammas, q.gammas, atol=1e-7, rtol=0) for q in refined):
            refined.append(p)
    candidates = grid_points + refined
    order = sorted(range(len(candidates)),
                   key=lambda k: (candidates[k].objective, candidates[k].source != "refined", k))
    best = [candidates[k] for k in order[:top]]
    best_refined = min(refined, key=lambda p: p.objective)
    reference = None
    if problem.reference_a_rho is not None:
        reference = point(model, problem.reference_a_rho, "reference")
    slices = landscape_slices(model, sw.values, grid_points[0].gammas, sw.landscape)
    return TuneResult(problem, model, step, sw, ref, best, grid_points[0], best_refined,
                      reference, slices)


# ----------------------------------------------------------------------------- outputs

BEST_COLUMNS_TAIL = ("gain_slope_db_per_dec", "phase_slope_deg_per_dec", "objective", "source")


def best_columns(n: int) -> list[str]:
    return [f"gamma_{i + 1}" for i in range(n)] + list(BEST_COLUMNS_TAIL)


SUMMARY_COLUMNS = ("quantity", "value")


def summary_rows(result: TuneResult) -> list[tuple[str, object]]:
    """Key figures of a tuning run (deterministic: no timings)."""
    p = result.problem
    g, ph = p.target_slopes
    rows: list[tuple[str, object]] = [
        ("alpha", p.alpha), ("beta", p.beta), ("f_l_hz", p.band_hz[0]), ("f_h_hz", p.band_hz[1]),
        ("n", p.n), ("step", result.step), ("points", result.model.points),
        ("target_gain_slope_db_per_dec", g), ("target_phase_slope_deg_per_dec", ph),
        ("combinations", result.sweep.combinations),
        ("grid_df_evaluations", result.sweep.evaluations),
        ("refine_df_evaluations", result.refinement.evaluations),
        ("best_grid_objective", result.best_grid.objective),
        ("best_refined_objective", result.best_refined.objective),
        ("refinement_improvement", result.improvement),
    ]
    for i, v in enumerate(result.tuned_a_rho):
        rows.append((f"tuned_gamma_{i + 1}", float(v)))
    if result.reference is not None:
        r = result.reference
        rows += [(f"reference_gamma_{i + 1}", float(v)) for i, v in enumerate(r.gammas)]
        rows += [("reference_objective", r.objective if math.isfinite(r.objective) else None),
                 ("reference_gain_slope_db_per_dec", r.gain_slope),
                 ("reference_phase_slope_deg_per_dec", r.phase_slope)]
    return rows


def _npy_bytes(arr: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.lib.format.write_array(buf, np.ascontiguousarray(arr), allow_pickle=False)
    return buf.getvalue()


def npz_bytes(arrays: dict[str, np.ndarray]) -> bytes:
    """A compressed ``.npz`` with fixed timestamps (byte-identical for identical arrays)."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for key, arr in arrays.items():
            info = zipfile.ZipInfo(f"{key}.npy", date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            zf.writestr(info, _npy_bytes(np.asarray(arr)))
    return buf.getvalue()


def landscape_arrays(result: TuneResult) -> dict[str, np.ndarray]:
    """Arrays of ``landscape.npz``: ``values`` (G,), ``objective`` (G,)*N float32 (NaN =
    invalid; absent above ``LANDSCAPE_LIMIT``), ``slice_i_j`` (G, G), ``best_grid``,
    ``best_refined`` (N,), ``target`` [dB/dec, deg/dec], ``freq_hz`` (M,)."""
    out = {"values": result.sweep.values}
    if result.sweep.landscape is not None:
        out["objective"] = result.sweep.landscape
    for s in result.slices:
        out[f"slice_{s.i + 1}_{s.j + 1}"] = s.objective
    out["best_grid"] = result.best_grid.gammas
    out["best_refined"] = result.best_refined.gammas
    out["target"] = np.array(result.problem.target_slopes)
    out["freq_hz"] = result.model.omega / TWO_PI
    return out


def tuned_controller(problem: ClocProblem, a_rho, header: str = "",
                     folder: str | Path | None = None) -> str:
    """``tuned.yaml``: a controller spec (loadable by ``cloc bode``/``simulate``) with the tuned
    ``a_rho``. A referenced controller file is copied with its CLOC block's ``a_rho`` replaced
    and its ``plant:`` rewritten relative to ``folder`` (where ``tuned.yaml`` is written), or
    absolute when no folder is given, so it resolves from there."""
    a_rho = [float(v) for v in a_rho]
    if problem.controller_path is not None:
        data = copy.deepcopy(load_yaml(problem.controller_path))
        data["controller"]["blocks"][problem.block]["a_rho"] = a_rho
        if data.get("plant") is not None:
            plant = (problem.controller_path.parent / data["plant"]).resolve()
            data["plant"] = (os.path.relpath(plant, Path(folder).resolve())
                             if folder is not None else str(plant))
        data["name"] = f"{data.get('name') or problem.controller_path.stem} (tuned)"
    else:
        block: dict = {"type": "cloc"}
        if problem.crone is not None:
            block.update(alpha=problem.alpha, beta=problem.beta, n=problem.crone["n"])
        else:
            block.update(poles_hz=[float(v) for v in problem.poles_hz],
                         zeros_hz=[float(v) for v in problem.zeros_hz], alpha=problem.alpha,
                         beta=problem.beta)
        block.update(band_hz=[float(problem.band_hz[0]), float(problem.band_hz[1])],
                     nonreset_poles_hz=[float(v) for v in problem.nonreset_hz], a_rho=a_rho)
        data = {"name": f"{problem.name} (tuned)",
                "description": problem.description or "CLOC filter tuned by cloc tune",
                "controller": {"blocks": [block]}}
    text = yaml.safe_dump(data, sort_keys=False, default_flow_style=None, width=100)
    return header + text


@dataclass(frozen=True)
class DfComparison:
    """DF of candidate filters and the ideal complex-order target on a frequency grid.

    ``responses`` maps a label to the DF (K,) complex; ``target`` is ``(j w)^(alpha + j beta)``
    scaled in gain and rotated in phase to equal the first response at the band centre."""

    freq_hz: np.ndarray
    responses: dict[str, np.ndarray]
    target: np.ndarray
    band_hz: tuple[float, float]
    target_label: str


def df_comparison(result: TuneResult, points: int = 400) -> DfComparison:
    """DF curves of the tuned filter, the best grid point, the reference (if any) and the linear
    CRONE filter over one decade beyond each band edge (core DF of the compiled block)."""
    p = result.problem
    f_l, f_h = p.band_hz
    freq = np.logspace(math.log10(f_l) - 1, math.log10(f_h) + 1, points)
    omega = TWO_PI * freq
    curves = {"tuned": result.tuned_a_rho, "best grid": result.best_grid.gammas}
    if result.reference is not None:
        curves["reference (spec a_rho)"] = result.reference.gammas
    curves["linear (A_rho = I)"] = np.ones(p.n)
    responses = {k: describing_function(p.system(g), omega).harmonic(1)
                 for k, g in curves.items()}
    centre = TWO_PI * math.sqrt(f_l * f_h)
    t = complex_order_response(omega, p.alpha, p.beta)
    t_c = complex_order_response(np.array([centre]), p.alpha, p.beta)[0]
    g_c = describing_function(p.system(result.tuned_a_rho), [centre]).harmonic(1)[0]
    target = t * (g_c / t_c)
    label = f"(j w)^({p.alpha:g} + {p.beta:g}j), aligned at {centre / TWO_PI:.4g} Hz"
    return DfComparison(freq, responses, target, (f_l, f_h), label)


# ----------------------------------------------------------------------------- CgLp


@dataclass(frozen=True)
class CglpDesign:
    """A CgLp designed by :func:`design_cglp` (Hz, degrees).

    ``phase_lead_deg`` is the DF phase of the whole CgLp at ``at_hz`` (None without ``at_hz``);
    ``hf_gain_ratio`` is ``M(gamma) = (w_r / w_ralpha)^order``; ``hf_phase_lead_deg`` is the
    asymptotic phase lead of the reset lag over its linear base."""

    name: str
    mode: str
    order: int
    f_r_hz: float
    f_ralpha_hz: float
    gamma: float
    f_f_hz: float
    damping: float
    at_hz: float | None
    phase_lead_deg: float | None
    hf_gain_ratio: float
    hf_phase_lead_deg: float

    def block(self) -> CgLp:
        return CgLp(type="cglp", order=self.order, f_r_hz=self.f_r_hz, gamma=self.gamma,
                    f_f_hz=self.f_f_hz, damping=self.damping)

    def system(self) -> ResetSystem:
        return self.block().compile()

    def row(self) -> dict:
        return dict(mode=self.mode, order=self.order, f_r_hz=self.f_r_hz,
                    f_ralpha_hz=self.f_ralpha_hz, gamma=self.gamma, f_f_hz=self.f_f_hz,
                    damping=self.damping, at_hz=self.at_hz, phase_lead_deg=self.phase_lead_deg,
                    hf_gain_ratio=self.hf_gain_ratio, hf_phase_lead_deg=self.hf_phase_lead_deg)


CGLP_COLUMNS = ("mode", "order", "f_r_hz", "f_ralpha_hz", "gamma", "f_f_hz", "damping", "at_hz",
                "phase_lead_deg", "hf_gain_ratio", "hf_phase_lead_deg")


def cglp_phase_deg(order: int, f_r_hz: float, gamma: float, f_f_hz: float, damping: float,
                   f_hz: float) -> float:
    """DF phase (deg) of the CgLp with ``gamma`` (corner from the correction) at ``f_hz``."""
    blk = CgLp(type="cglp", order=order, f_r_hz=f_r_hz, gamma=float(gamma), f_f_hz=f_f_hz,
               damping=damping)
    G = describing_function(blk.compile(), [TWO_PI * f_hz]).harmonic(1)[0]
    return float(np.degrees(np.angle(G)))


def design_cglp(problem: CglpProblem) -> CglpDesign:
    """Design a CgLp by one of three modes.

    * ``corner`` (``f_ralpha_hz`` given): ``gamma`` from ``(w_r, w_ralpha)`` by the corner
      correction ``(w_r / w_ralpha)^order = M(gamma)`` (GFORE closed form
      ``gamma = (4 - pi theta)/(4 + pi theta)``, ``theta = sqrt((w_r/w_ralpha)^2 - 1)``; GSORE:
      ``M`` = high-frequency DF gain of the reset double integrator, inverted numerically).
    * ``gamma`` (``gamma`` given): ``w_ralpha = w_r / M(gamma)^(1/order)``.
    * ``phase_lead`` (``phase_lead_deg`` at ``at_hz``): the ``gamma`` (with its corrected
      ``w_ralpha``) for which the DF phase of the whole CgLp (reset lag, lead, roll-off) at
      ``at_hz`` equals the required lead. ``gamma`` is scanned on (-1, 1] and bracketed roots are
      refined by Brent's method; of several roots the largest ``gamma`` (least reset, smallest
      higher harmonics) is taken.
    """
    s = problem.spec
    f_f = s.f_f_hz if s.f_f_hz is not None else 10.0 * s.crossover_hz
    mode = problem.mode
    if mode == "corner":
        try:
            gamma = cglp_lib.gamma_from_corner(s.f_r_hz, s.f_ralpha_hz, s.order)
        except SpecError as err:
            raise err.located(file=problem.source, prefix="f_ralpha_hz") from None
    elif mode == "gamma":
        gamma = float(s.gamma)
    else:
        target = float(s.phase_lead_deg)

        def lead(g):
            return cglp_phase_deg(s.order, s.f_r_hz, g, f_f, s.damping, s.at_hz) - target

        grid = np.linspace(-0.98, 1.0, 100)
        vals = np.array([lead(g) for g in grid])
        roots = [k for k in range(grid.size - 1) if np.sign(vals[k]) != np.sign(vals[k + 1])]
        if not roots:
            k = int(np.argmax(vals))
            raise SpecError(f"expected a phase lead the CgLp can give at {s.at_hz} Hz; found "
                            f"{target} deg > the maximum {vals[k] + target:.4g} deg "
                            f"(gamma = {grid[k]:.3g})", file=problem.source,
                            key_path="phase_lead_deg")
        k = roots[-1]
        gamma = float(scipy.optimize.brentq(lead, grid[k], grid[k + 1], xtol=1e-12))
    f_ralpha = (s.f_ralpha_hz if mode == "corner"
                else cglp_lib.omega_ralpha_from_gamma(s.f_r_hz, gamma, s.order))
    at = s.at_hz
    phase = None if at is None else cglp_phase_deg(s.order, s.f_r_hz, gamma, f_f, s.damping, at)
    return CglpDesign(problem.name, mode, s.order, float(s.f_r_hz), float(f_ralpha), gamma,
                      float(f_f), float(s.damping), at, phase,
                      cglp_lib.hf_gain_ratio(gamma, s.order),
                      cglp_lib.hf_phase_lead_deg(gamma, s.order))


def cglp_controller(design: CglpDesign, description: str = "", header: str = "") -> str:
    """``tuned.yaml`` of a CgLp design: a controller spec with one ``cglp`` block."""
    data = {"name": f"{design.name} (designed)",
            "description": description or f"CgLp designed by cloc tune ({design.mode} mode)",
            "controller": {"blocks": [{"type": "cglp", "order": design.order,
                                       "f_r_hz": design.f_r_hz, "gamma": design.gamma,
                                       "f_f_hz": design.f_f_hz, "damping": design.damping}]}}
    return header + yaml.safe_dump(data, sort_keys=False, default_flow_style=None, width=100)


@dataclass(frozen=True)
class CglpCurves:
    """DF of the designed CgLp and its linear base on a grid (Hz)."""

    freq_hz: np.ndarray
    df: np.ndarray
    linear: np.ndarray
    design: CglpDesign


def cglp_curves(design: CglpDesign, points: int = 400) -> CglpCurves:
    f0 = min(design.f_ralpha_hz, design.at_hz or design.f_r_hz) / 30
    f1 = max(design.f_f_hz, design.at_hz or 0) * 3
    freq = np.logspace(math.log10(f0), math.log10(f1), points)
    sys = design.system()
    df = describing_function(sys, TWO_PI * freq).harmonic(1)
    return CglpCurves(freq, df, sys.frequency_response(TWO_PI * freq), design)


__all__ = [
    "ClocProblem", "CglpProblem", "SlopeModel", "TuneResult", "TunePoint",
    "build_model", "evaluate", "evaluate_numpy", "evaluate_reference", "sweep", "refine",
    "tune_cloc", "estimate_run", "design_cglp", "load_tuning_spec", "grid_values",
]
