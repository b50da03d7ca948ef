"""Describing function (DF) and higher-order sinusoidal-input DFs (HOSIDF) of a reset system.

Formulas (Guo, Wang, Xie 2009; HOSIDF in the corrigendum form, REFERENCE.md)::

    Lambda   = w^2 I + A^2,  Delta = I + expm(pi A / w),  Delta_R = I + A_R expm(pi A / w)
    Gamma_R  = Delta_R^-1 A_R Delta Lambda^-1
    Theta_D  = -(2 w^2 / pi) Delta (Gamma_R - Lambda^-1)
    G_1      = C (j w I - A)^-1 (I + j Theta_D) B + D
    G_n      = C (j n w I - A)^-1 j Theta_D B          (odd n >= 3; 0 for even n)

Two evaluation paths of the same formulas:

* ``method="reduced"`` (default). States are split into the *reset-relevant* part ``x1`` (reset
  states and every state that feeds one) and the rest ``x2``, which is linear and driven by ``x1``
  and ``e``. Only ``x1`` needs ``expm`` (usually 1-3 states, done by one eigendecomposition for the
  whole frequency grid); the harmonics of ``x2`` follow from batched resolvent solves. Exact, not
  an approximation: ``x2`` never resets, so its periodic response is the linear response to the
  harmonics of ``x1``.
* ``method="full"``: the formulas on all states with batched ``expm`` (reference path).
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..errors import SpecError
from ._df_plan import (  # noqa: F401 (re-exported: the DF's names)
    _Plan,
    _plan,
    _resolvent_apply,
    _schur,
    reset_relevant_states,
    search_path_differs,
)
from .expm import _eig_or_none, _expm_2x2, _expm_grid, _expm_taylor, expm_grid  # noqa: F401
from .phase import reset_phase_deg, unwrap_deg
from .system import ResetSystem

# A periodic response is taken as unique and attracting when the spectral radius of
# A_R expm(pi A1 / w) is below 1 - RHO_MARGIN (shared with the tuning kernel).
RHO_MARGIN = 1e-9


@dataclass(frozen=True, repr=False)
class HarmonicResponse:
    """DF/HOSIDF of a system on a frequency grid.

    Attributes
    ----------
    omega : ndarray, shape (K,)
        Input angular frequencies (rad/s).
    harmonics : ndarray of int, shape (H,)
        Harmonic orders ``n``.
    values : ndarray of complex, shape (K, H)
        ``G_n(omega)`` in the convention of REFERENCE.md (input ``sin(w t)`` gives harmonic ``n``
        of the output ``|G_n| sin(n w t + arg G_n)``).
    valid : ndarray of bool, shape (K,)
        False where the DF's assumptions fail (no unique attracting periodic response).
    spectral_radius : ndarray, shape (K,)
        Spectral radius of ``A_R expm(pi A1 / w)`` on the reset-relevant states (0 if linear).
    system : ResetSystem, optional
        The system these are the DF/HOSIDF of; gives :attr:`phase_deg` its branch.
    branch_phase_deg : ndarray, shape (K, H), or callable returning one, optional
        The phase (deg) on its branch when it is known otherwise (open loops: controller plus
        plant phase; a callable is evaluated on first use); computed from ``system`` when
        omitted.
    unit : str
        Unit of ``values`` for reports and figure labels (``""``: not known, ``"1"``:
        dimensionless, e.g. ``"V/um"``); the values themselves are what the system computes
        (SI inside cloc).

    Python-control style views (``frequency`` in rad/s, ``magnitude`` absolute, ``phase`` in
    rad on the branch of the low-frequency asymptote; arrays (K,) when one harmonic was asked
    for, (K, H) otherwise): :attr:`frequency`, :attr:`magnitude`, :attr:`phase`,
    :attr:`complex`. Plotting is one layer up: ``cloc_cli.describing_function_response(...)
    .plot()`` or :func:`cloc_cli.plotting.bode.plot_hosidf` (the model never imports plotting).
    """

    omega: np.ndarray
    harmonics: np.ndarray
    values: np.ndarray
    valid: np.ndarray
    spectral_radius: np.ndarray
    system: ResetSystem | None = field(default=None, compare=False)
    branch_phase_deg: np.ndarray | Callable[[], np.ndarray] | None = field(
        default=None, compare=False, repr=False)
    unit: str = field(default="", compare=False)
    search: bool = field(default=False, compare=False, repr=False)
    #: how :meth:`exact` recomputes a search response (the same system, grid, harmonics,
    #: method and engine; for a product or a scaled response, the same product of the exact one)
    exact_fn: Callable[[], HarmonicResponse] | None = field(default=None, compare=False,
                                                             repr=False)

    def __repr__(self) -> str:
        f = self.freq_hz
        span = f"{f.min():.4g}-{f.max():.4g} Hz" if f.size else "no frequencies"
        bad = int((~self.valid).sum())
        unit = f", unit {self.unit}" if self.unit else ""
        return (f"HarmonicResponse({f.size} frequencies {span}, harmonics "
                f"{self.harmonics.tolist()}, {bad} where the DF fails{unit})")

    @property
    def freq_hz(self) -> np.ndarray:
        return self.omega / (2 * np.pi)

    def harmonic(self, n: int) -> np.ndarray:
        """Values of harmonic ``n``, shape (K,)."""
        return self.values[:, self.index(n)]

    def index(self, n: int) -> int:
        """Column of harmonic ``n`` in :attr:`values` (KeyError if it was not computed)."""
        idx = np.flatnonzero(self.harmonics == n)
        if idx.size == 0:
            raise KeyError(f"harmonic {n} was not computed (have {self.harmonics.tolist()})")
        return int(idx[0])

    def _phases(self):
        """``(phase_deg, reset_part_deg or None)``, computed once."""
        cached = self.__dict__.get("_phase_cache")
        if cached is None:
            if callable(self.branch_phase_deg):
                cached = (np.asarray(self.branch_phase_deg(), dtype=float), None)
            elif self.branch_phase_deg is not None:
                cached = (np.asarray(self.branch_phase_deg, dtype=float), None)
            elif self.system is not None:
                cached = reset_phase_deg(self.system, self.omega, self.harmonics, self.values,
                                         bls=_base_linear_at(self.system, self.omega,
                                                             self.harmonics))
            else:  # values of unknown origin: unwrapped along frequency from the lowest one
                order = np.argsort(self.omega, kind="stable")
                phase = np.empty(self.values.shape)
                phase[order] = unwrap_deg(self.values[order])
                cached = (phase, None)
            object.__setattr__(self, "_phase_cache", cached)
        return cached

    @property
    def phase_deg(self) -> np.ndarray:
        """Phase (deg), shape (K, H), on the branch of the low-frequency asymptote
        (:mod:`cloc_cli.model.phase`); NaN where a value is zero or undefined."""
        return self._phases()[0]

    @property
    def magnitude_db(self) -> np.ndarray:
        """``20 log10 |G_n|`` (dB), shape (K, H); NaN where a value is zero or undefined."""
        with np.errstate(divide="ignore", invalid="ignore"):
            mag = 20 * np.log10(np.abs(self.values))
        return np.where(np.isfinite(mag), mag, np.nan)

    def _squeezed(self, a: np.ndarray) -> np.ndarray:
        return a[:, 0] if self.harmonics.size == 1 else a

    @property
    def frequency(self) -> np.ndarray:
        """Input frequencies (rad/s), shape (K,): python-control's ``frequency``."""
        return self.omega

    @property
    def magnitude(self) -> np.ndarray:
        """``|G_n|``, shape (K,) for one harmonic else (K, H): python-control's ``magnitude``."""
        return self._squeezed(np.abs(self.values))

    @property
    def phase(self) -> np.ndarray:
        """Phase (rad) on the asymptote's branch, shape (K,) for one harmonic else (K, H)."""
        return self._squeezed(np.radians(self.phase_deg))

    @property
    def complex(self) -> np.ndarray:
        """``G_n``, shape (K,) for one harmonic else (K, H): python-control's ``complex``."""
        return self._squeezed(self.values)

    def reset_part_deg(self, n: int) -> np.ndarray | None:
        """``arg(G_n / G_bls(j n w))`` (deg) on its branch, shape (K,); None when unknown."""
        part = self._phases()[1]
        return None if part is None else part[:, self.index(n)]

    def on_branch_of(self, reference: HarmonicResponse) -> HarmonicResponse:
        """The same response with its phase's reset part put on the branch of ``reference``
        (the same system on another, usually denser, grid): phases that do not depend on the
        frequencies asked for."""
        if self.system is None:
            return self
        bls = _base_linear_at(self.system, self.omega, self.harmonics)
        ref = _branch_parts(reference, self.harmonics)
        if reference.search and not _turns_clear(self.omega, self.harmonics, self.values, bls,
                                                 ref, reference):
            ref = _branch_parts(reference.exact(), self.harmonics)
        phase, _ = reset_phase_deg(self.system, self.omega, self.harmonics, self.values, ref,
                                   bls)
        return dataclasses.replace(self, branch_phase_deg=phase)

    def exact(self) -> HarmonicResponse:
        """This response on the exact path (itself unless it came from a search,
        :func:`describing_function`'s ``search``), computed once."""
        if not self.search:
            return self
        cached = self.__dict__.get("_exact")
        if cached is None:
            cached = self.exact_fn() if self.exact_fn is not None else \
                describing_function(self.system, self.omega, self.harmonics)
            object.__setattr__(self, "_exact", cached)
        return cached

    def times(self, frf: np.ndarray,
              frf_phase_deg: np.ndarray | Callable[[], np.ndarray] | None = None,
              unit: str | None = None) -> HarmonicResponse:
        """Multiply harmonic ``n`` by ``frf(n omega)``; ``frf`` has shape (K, H).

        ``frf_phase_deg`` (K, H), or a callable returning it (evaluated when the product's
        phase is first asked for), is the phase of ``frf`` on its branch; the product's phase
        is then this response's plus it (without, the product's phase is unwrapped afresh).
        """
        if frf_phase_deg is None:
            phase = None
        elif callable(frf_phase_deg):
            phase = lambda: self.phase_deg + frf_phase_deg()  # noqa: E731
        else:
            phase = lambda: self.phase_deg + frf_phase_deg  # noqa: E731
        return HarmonicResponse(self.omega, self.harmonics, self.values * frf, self.valid,
                                self.spectral_radius, None, phase,
                                self.unit if unit is None else unit, search=self.search,
                                exact_fn=(lambda: self.exact().times(frf, frf_phase_deg, unit))
                                if self.search else None)

    def scaled(self, factor: float, unit: str) -> HarmonicResponse:
        """Values times a positive ``factor`` (a change of unit, e.g. per metre to per um), phase
        unchanged."""
        if not factor > 0:
            raise ValueError(f"expected a positive unit factor; found {factor}")
        return HarmonicResponse(self.omega, self.harmonics, self.values * factor, self.valid,
                                self.spectral_radius, None, self.phase_deg, unit,
                                search=self.search,
                                exact_fn=(lambda: self.exact().scaled(factor, unit))
                                if self.search else None)


def _branch_parts(reference: HarmonicResponse, harmonics: np.ndarray) -> dict:
    """``{n: (omega_ref, reset part (deg))}`` of ``reference`` for the harmonics it has."""
    ref = {}
    for n in harmonics.tolist():
        if n in reference.harmonics.tolist():
            part = reference.reset_part_deg(n)
            if part is not None:
                ref[n] = (reference.omega, part)
    return ref


#: Margin (turns for the branch choice, rad for a step of the reference's unwrapping) a
#: search reference must keep from a decision: its values agree with the exact ones to 4e-11
#: relative on the paper's grids (reset part 5e-10 deg) and 1e-8 at worst measured (reset
#: part 1.2e-7 deg = 3e-10 turns, model/expm.BATCHED_MIN_NORM): 3e3 times below it or more.
BRANCH_MARGIN = 1e-6


#: How close a search response's spectral radius may come to the validity bound
#: ``1 - RHO_MARGIN`` before its validity is taken from the exact path (the search values agree
#: with the exact ones to 4e-11 relative, at worst 1e-8 measured; the radius is of the reset
#: block alone, whose exponentials agree to about 1e-14).
SEARCH_RHO_MARGIN = 1e-11


def search_validity_clear(resp: HarmonicResponse) -> bool:
    """True when a search response's validity is the exact path's: no spectral radius within
    :data:`SEARCH_RHO_MARGIN` of the bound and no non-finite value where the DF holds (shared
    by the branch choice here and the loop searches, :func:`cloc_cli.analysis.loop`)."""
    if np.any(np.abs(resp.spectral_radius - (1 - RHO_MARGIN)) <= SEARCH_RHO_MARGIN):
        return False
    return not np.any(resp.valid[:, None] & ~np.isfinite(resp.values))


def _turns_clear(omega, harmonics, values, bls, ref: dict, reference: HarmonicResponse) -> bool:
    """True when a search ``reference`` puts every reset part of ``values`` (K, H) on the branch
    the exact one would: its own unwrapping, its validity and the whole turns chosen
    (:func:`cloc_cli.model.phase.reset_phase_deg`) all keep :data:`BRANCH_MARGIN` (turns; rad)
    from a decision."""
    if not search_validity_clear(reference):
        return False
    order = np.argsort(reference.omega, kind="stable")
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio_ref = (reference.values / _base_linear_at(reference.system, reference.omega,
                                                        reference.harmonics))[order]
    for j in range(ratio_ref.shape[1]):
        r = ratio_ref[:, j]
        r = r[np.isfinite(r) & (r != 0)]
        step = np.diff(np.angle(r))
        if np.any(np.abs(np.mod(step, 2 * np.pi) - np.pi) <= BRANCH_MARGIN):
            return False
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = values / bls
    for j, n in enumerate(np.asarray(harmonics).tolist()):
        if n not in ref:
            continue
        omega_ref, part_ref = ref[n]
        ok = np.isfinite(part_ref)
        if ok.sum() < 2:
            continue
        target = np.interp(np.log(omega), np.log(omega_ref[ok]), part_ref[ok])
        turns = (target - np.degrees(np.angle(ratio[:, j]))) / 360.0
        turns = turns[np.isfinite(turns)]
        if np.any(np.abs(turns - np.floor(turns) - 0.5) <= BRANCH_MARGIN):
            return False
    return True


def _base_linear_at(system: ResetSystem, omega: np.ndarray, harmonics: np.ndarray):
    """Base linear response ``C (j n w I - A)^-1 B + D`` (K, H) by the batched Schur solve (the
    compiled controllers have repeated poles, so no modal form)."""
    K, H, n = omega.size, harmonics.size, system.n_states
    if n == 0:
        return np.full((K, H), complex(system.D))
    s = (1j * np.multiply.outer(harmonics, omega)).reshape(-1)
    X = _resolvent_apply(system.A, np.repeat(system.B.astype(complex)[:, None], H * K, axis=1), s,
                         _plan(system, "reduced").schur_all)
    return (system.C @ X).reshape(H, K).T + system.D


def check_frequencies(omega, what: str = "frequency") -> np.ndarray:
    """Validate a frequency vector: finite and strictly positive. Returns a 1-D float array."""
    omega = np.atleast_1d(np.asarray(omega, dtype=float)).reshape(-1)
    if omega.size == 0:
        raise SpecError(f"expected at least one {what}; found none")
    bad = ~np.isfinite(omega) | (omega <= 0)
    if np.any(bad):
        raise SpecError(f"expected positive finite {what} values; found {float(omega[bad][0])!r}")
    return omega


def _check_harmonics(harmonics) -> np.ndarray:
    if type(harmonics) is tuple:  # the usual case, e.g. (1,) in every refinement step
        return _checked_tuple(harmonics)
    return _checked(harmonics)


@functools.lru_cache(maxsize=64)
def _checked_tuple(harmonics: tuple) -> np.ndarray:
    h = _checked(harmonics)
    h.setflags(write=False)
    return h


def _checked(harmonics) -> np.ndarray:
    h = np.atleast_1d(np.asarray(harmonics)).reshape(-1)
    if h.size == 0 or not np.all(np.equal(np.mod(h, 1), 0)) or np.any(h < 1):
        raise SpecError(f"expected harmonics as positive integers; found {h.tolist()}")
    return h.astype(int)


def _theta_b(A, B, a_r, omega, E, valid=None, A2=None):
    """``Theta_D(w) B`` for one reset system, shape (K, n); ``E = expm(pi A / w)`` (K, n, n).

    Where ``valid`` (K,) is False, ``I + A_R E`` may be singular (e.g. a reset integrator with
    ``a_r = -1``): it is replaced by ``I`` there and the caller discards those rows. ``A2``
    passes ``A @ A`` when it is known."""
    n = A.shape[0]
    K = omega.size
    eye = np.eye(n)
    Lam = omega.reshape(-1, 1, 1) ** 2 * eye + (A @ A if A2 is None else A2)
    Delta = eye + E
    Delta_R = eye + a_r.reshape(1, n, 1) * E
    if valid is not None and not np.all(valid):
        Delta_R = np.where(np.asarray(valid).reshape(-1, 1, 1), Delta_R, eye)
    lam_b = _solve_rows(Lam, np.broadcast_to(B.reshape(1, n, 1), (K, n, 1)))
    q = a_r.reshape(1, n, 1) * (Delta @ lam_b)
    g = _solve_rows(Delta_R, q)
    theta_b = -(2 * omega.reshape(-1, 1, 1) ** 2 / np.pi) * (Delta @ (g - lam_b))
    return theta_b[..., 0]


def _solve_rows(M, b):
    """``np.linalg.solve`` of a batch (K, n, n), (K, n, 1); a singular system gives a NaN row
    (the caller's invalid rows), as in the kernel (:func:`cloc_cli.model._df_kernel.theta_b`),
    instead of failing the whole batch (e.g. ``Lambda = A^2 + w^2 I`` at an undamped mode)."""
    try:
        return np.linalg.solve(M, b)
    except np.linalg.LinAlgError:
        out = np.full(np.broadcast_shapes(M.shape[:-2], b.shape[:-2]) + b.shape[-2:], np.nan)
        for k in range(out.shape[0]):
            try:
                out[k] = np.linalg.solve(M[k], b[k])
            except np.linalg.LinAlgError:
                pass
        return out


def _validity_from_expm(a_r, E):
    """Spectral radius of ``A_R E`` (K,) and validity (K,).

    ``rho(A_R E) < 1`` also makes ``Delta_R = I + A_R E`` invertible (its eigenvalues are
    ``1 + mu`` with ``|mu| < 1``), so no separate condition-number test is needed.
    """
    rho = np.max(np.abs(np.linalg.eigvals(a_r.reshape(1, -1, 1) * E)), axis=-1)
    return (rho < 1 - RHO_MARGIN) & np.isfinite(rho), rho


def periodic_validity(system: ResetSystem, omega):
    """Where the DF formulas hold: a unique attracting periodic response exists.

    Checked on the reset-relevant states ``x1`` (the rest is a linear filter of them that never
    resets and does not affect uniqueness of the reset cycle): spectral radius of
    ``A_R expm(pi A1 / w)`` below 1.

    Returns
    -------
    valid : ndarray of bool, shape (K,)
    spectral_radius : ndarray, shape (K,)
    """
    omega = check_frequencies(omega)
    i1 = np.flatnonzero(reset_relevant_states(system))
    if i1.size == 0:
        return np.ones(omega.size, dtype=bool), np.zeros(omega.size)
    E = expm_grid(system.A[np.ix_(i1, i1)], np.pi / omega)
    return _validity_from_expm(system.a_r[i1], E)


#: Frequency x harmonic evaluations from which ``engine="auto"`` uses the numba kernel
#: (:mod:`cloc_cli.model._df_kernel`): below it numpy is faster than numba's import.
KERNEL_MIN_EVALUATIONS = 20_000


def describing_function(system: ResetSystem, omega, harmonics=(1,), method: str = "reduced",
                        engine: str = "auto", search: bool = False) -> HarmonicResponse:
    """DF (``n = 1``) and HOSIDFs of a compiled reset system, vectorised over frequency.

    Parameters
    ----------
    system : ResetSystem
        The compiled controller (or any reset element).
    omega : array_like, shape (K,)
        Input angular frequencies (rad/s), positive and finite.
    harmonics : sequence of int, shape (H,)
        Harmonic orders; even orders give 0.
    method : {"reduced", "full"}
        Evaluation path (see module docstring); both give the same values.
    engine : {"auto", "numpy", "numba"}
        Who evaluates the resolvent solves: batched numpy passes, or one numba kernel
        (:mod:`cloc_cli.model._df_kernel`, same arithmetic); ``"auto"`` takes the kernel from
        :data:`KERNEL_MIN_EVALUATIONS` evaluations ``K H`` on.
    search : bool
        Values for a search only (their signs pick brackets; e.g. the loop summary's dense
        grid): a defective reset-relevant block's exponentials come from one batched Taylor
        series (:func:`_expm_taylor`) or a 2x2 closed form instead of scipy's matrix-by-matrix
        ``expm`` (scipy's where ``pi ||A|| / w`` is below ``expm.BATCHED_MIN_NORM``); values
        within 4e-11 relative of the exact ones on the paper's grids, 1e-8 at worst measured.
        No effect on a diagonalisable block.

    Returns
    -------
    HarmonicResponse
        Values of shape (K, H). Frequencies where the DF assumptions fail are flagged in
        ``valid``; their values are NaN.
    """
    omega = check_frequencies(omega)
    harmonics = _check_harmonics(harmonics)
    K, H = omega.size, harmonics.size
    if method not in ("reduced", "full"):
        raise ValueError(f"method must be 'reduced' or 'full', not {method!r}")
    if engine not in ("auto", "numpy", "numba"):
        raise ValueError(f"engine must be 'auto', 'numpy' or 'numba', not {engine!r}")
    plan = _plan(system, method)
    B = system.B
    i1, i_val = plan.i1, plan.i_val
    valid, rho = np.ones(K, dtype=bool), np.zeros(K)
    theta_b = np.zeros((0, K))
    use_kernel = engine == "numba" or (engine == "auto" and K * H >= KERNEL_MIN_EVALUATIONS)
    if i1.size:
        A11 = plan.A11
        E = _expm_grid(A11, plan.eig, np.pi / omega, kernel=use_kernel, batched=search)
        if i_val.size:
            pos = np.searchsorted(i1, i_val)
            valid, rho = _validity_from_expm(system.a_r[i_val],
                                             E[:, pos][:, :, pos] if method == "full" else E)
    if i1.size and use_kernel and np.isrealobj(E):
        from ._df_kernel import theta_b as theta_b_kernel

        theta_b = theta_b_kernel(plan.A11_sq, B[i1].astype(float),
                                 system.a_r[i1].astype(float), omega, np.ascontiguousarray(E),
                                 np.ascontiguousarray(valid))  # (n1, K)
    elif i1.size:
        theta_b = _theta_b(A11, B[i1], system.a_r[i1], omega, E, valid,
                           plan.A11_sq).T  # (n1, K)
    if use_kernel:  # NaN rows where not valid or not finite, done in the kernel's loop
        values, valid = _values_kernel(system, plan, theta_b, omega, harmonics, valid)
        return HarmonicResponse(omega, harmonics, values, valid, rho, system,
                                **_search_fields(search, system, omega, harmonics, method,
                                                 engine))
    values = _values_numpy(system, plan, theta_b, omega, harmonics)
    valid = valid & np.all(np.isfinite(values), axis=1)  # e.g. w so small that w^2 underflows
    values = np.where(valid[:, None], values, np.nan + 1j * np.nan)
    return HarmonicResponse(omega, harmonics, values, valid, rho, system,
                            **_search_fields(search, system, omega, harmonics, method, engine))


def _search_fields(search, system, omega, harmonics, method, engine) -> dict:
    """``search`` and ``exact_fn`` of a response: marked as a search only where the search path
    can differ, and recomputed exactly with the same method and engine."""
    if not (search and search_path_differs(system)):
        return {}
    return {"search": True, "exact_fn": functools.partial(
        describing_function, system, omega, harmonics, method, engine)}


def _values_numpy(system: ResetSystem, plan: _Plan, theta_b, omega, harmonics) -> np.ndarray:
    """``G_n(w_k)`` (K, H) from ``Theta_D B`` on the reset-relevant states (n1, K) by batched
    numpy resolvent solves (the plain reference of :func:`_values_kernel`)."""
    K, H = omega.size, harmonics.size
    B, C, D = system.B, system.C, system.D
    i1, i2 = plan.i1, plan.i2
    odd = harmonics % 2 == 1
    first = harmonics == 1
    s = (1j * np.multiply.outer(harmonics, omega)).reshape(-1)  # (H*K,), harmonic-major
    # complex harmonic amplitudes of the states, state-major: X[i, h*K + k]
    X = np.zeros((system.n_states, H * K), dtype=complex)
    if i1.size:
        rhs = np.tile(1j * theta_b, (1, H))
        rhs[:, np.repeat(first, K)] += B[i1][:, None]
        X1 = _resolvent_apply(plan.A11, rhs, s, plan.schur1)
        X1[:, np.repeat(~odd, K)] = 0.0
        X[i1] = X1
    if i2.size:
        drive = plan.A21 @ X[i1]
        drive[:, np.repeat(first, K)] += B[i2][:, None]
        X[i2] = _resolvent_apply(plan.schur2[0], drive, s, plan.schur2)
    return (C @ X).reshape(H, K).T + D * first[None, :]


def _values_kernel(system: ResetSystem, plan: _Plan, theta_b, omega, harmonics, valid):
    """:func:`_values_numpy` in one numba loop (:mod:`cloc_cli.model._df_kernel`): ``(values
    (K, H), valid (K,))``, ``valid`` narrowed to rows with every value finite, the other rows
    NaN."""
    from ._df_kernel import harmonic_values

    B, C = system.B, system.C
    i1, i2 = plan.i1, plan.i2
    T1, Q1 = plan.schur1
    T2, Q2 = plan.schur2
    Q1h, Q2h = Q1.conj().T, Q2.conj().T
    P = np.ascontiguousarray(Q1h @ theta_b)
    q1 = Q1h @ B[i1].astype(complex)
    M = np.ascontiguousarray(Q2h @ plan.A21 @ Q1)
    b2 = Q2h @ B[i2].astype(complex)
    g1 = C[i1].astype(complex) @ Q1
    g2 = C[i2].astype(complex) @ Q2
    return harmonic_values(np.ascontiguousarray(T1), P, q1, M.reshape(i2.size, i1.size), b2,
                           np.ascontiguousarray(T2), g1, g2, complex(system.D),
                           harmonics.astype(np.int64), omega.astype(float),
                           np.ascontiguousarray(valid, dtype=np.bool_))
