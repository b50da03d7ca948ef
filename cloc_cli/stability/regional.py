"""Regional certificate of the sampled reset loop with a command limit: a sublevel set of the
sampled certificate's ``V`` from which every trajectory converges although the applied command
is ``sat(u)``.

**The region.** The sampled certificate (:mod:`.sampled`) proves ``V_out <= lambda V_in`` at
every checkpoint for the *unsaturated* loop. Write ``D_c = {x : V_k(x) <= c}`` for every
checkpoint kind ``k`` (``R``, ``R<j>``, ``T``). If from every checkpoint in ``D_c`` every command
the unsaturated loop computes before the next checkpoint satisfies ``|u| <= u0``
(``u0 = min(-lo, hi)`` of the limits ``[lo, hi]``), the saturation never acts on that stretch,
the stretch *is* the unsaturated one, the next checkpoint lies in ``D_(lambda c)`` and, by
induction, every trajectory from an initial state with ``V_T(x0) <= c`` stays unsaturated and
converges with the certificate's rate. The commands between two checkpoints are ``k_u x`` at

* after a ``T`` checkpoint ``x``: ``Phi^i x`` (``i = 0..N``) and ``J x`` (a reset at an exact
  zero at the checkpoint itself);
* after an ``R`` checkpoint ``v``: ``v`` and ``Phi^i J Phi v`` (``i = 0..N``),

so, with ``g = k_u M`` for each of these maps ``M``,
``max_{x' P_k x <= c} |k_u M x| = sqrt(c g P_k^-1 g')`` and the largest level is
``c* = u0^2 / max_g g P_k^-1 g'`` (over the kinds and maps). This is the generalised sector
condition of Tarbouriech et al. (``psi(u)' W (psi(u) - u + v) <= 0`` for the dead zone
``psi(u) = u - sat(u)`` wherever ``|v| <= u0``) with ``v = u``, where it forces ``psi = 0``; the
sector condition with a free ``v = H x`` is tried by :func:`sector_levels` (module notes there).

**Verification** (:func:`verify_region`, numpy only): every map rebuilt with
:func:`numpy.linalg.matrix_power` (the level uses repeated products and an eigendecomposition
of ``P``), ``g P^-1 g'`` by a Cholesky solve, the level checked against
``u0^2`` with a relative tolerance; then the saturated loop is simulated
(:func:`cloc_cli.stability.sampled_runs.simulate_sampled` with ``u_limits``, the applied command
of :func:`cloc_cli.simulation.loop.reference_step`) from the states on the boundary of ``D_c``
that reach ``|u| = u0`` (the maximisers) and from random boundary states: no command may clip
and ``V`` must shrink by ``lambda`` at every checkpoint.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import AnalysisError
from .sampled_check import check_trajectories
from .sampled_loop import SampledLoop
from .sampled_runs import simulate_sampled

#: relative tolerance of the level check ``c g P^-1 g' <= u0^2 (1 + tol)`` (rounding of a
#: Cholesky solve of an n x n form with cond(P) <= 1e6: below 1e-9)
LEVEL_TOL = 1e-9


@dataclass(frozen=True)
class RegionalCertificate:
    """A region of attraction of the sampled loop with the command limit.

    Attributes
    ----------
    level : float
        ``c``: every initial state with ``V_T(x) <= c`` converges (scaled coordinates of the
        certificate's ``P``; ``V`` is homogeneous, so ``c`` only compares with other levels of
        the same ``V``).
    u_limit : float
        ``u0`` (V): the symmetric part of the command limits.
    worst : str
        The map that sets the level (``"T: Phi^i"``, ``"R: Phi^i J Phi"``, ...).
    error_extent : float
        Largest ``|e|`` over ``V_T <= c`` (m).
    command_extent : float
        Largest ``|u|`` over ``V_T <= c`` at the checkpoint itself (V; <= ``u0``).
    state_extent : ndarray, shape (n,)
        Largest ``|x_i|`` over ``V_T <= c``, per state of the loop's own coordinates.
    lambda_factor : float
        Decrease of ``V`` per checkpoint inside the region (the certificate's).
    """

    level: float
    u_limit: float
    worst: str
    error_extent: float
    command_extent: float
    state_extent: np.ndarray = field(repr=False)
    lambda_factor: float = np.nan

    def extent_at(self, x: np.ndarray, P_T: np.ndarray) -> np.ndarray:
        """``V_T(x) / c`` for states ``x`` (shape (K, n), the certificate's coordinates): at
        most 1 inside the region."""
        x = np.atleast_2d(np.asarray(x, float))
        return np.einsum("ki,ij,kj->k", x, P_T, x) / self.level


def command_maps(loop: SampledLoop, N: int, iterative: bool = False) -> dict:
    """``{kind: [(label, M), ...]}``: every map from a checkpoint of kind ``"T"`` or ``"R"`` to a
    state whose command the loop computes before the next checkpoint (module docstring).
    ``iterative``: powers by repeated products (the level's path) instead of
    :func:`numpy.linalg.matrix_power` (the check's path)."""
    if iterative:
        pw = [np.eye(loop.n)]
        for _ in range(N):
            pw.append(loop.Phi @ pw[-1])
    else:
        pw = [np.linalg.matrix_power(loop.Phi, i) for i in range(N + 1)]
    JP = loop.J @ loop.Phi
    t_maps = [(f"T: Phi^{i}", pw[i]) for i in range(N + 1)] + [("T: J", loop.J)]
    r_maps = [("R: I", np.eye(loop.n))] + [(f"R: Phi^{i} J Phi", pw[i] @ JP)
                                          for i in range(N + 1)]
    return {"T": t_maps, "R": r_maps}


def _u0(u_limits) -> float:
    lo, hi = (float(v) for v in u_limits)
    if not lo < 0 < hi:
        raise AnalysisError(f"expected command limits lo < 0 < hi; found [{lo:g}, {hi:g}]")
    return min(-lo, hi)


def _gains(loop: SampledLoop, P: dict, N: int, check: bool = False
           ) -> list[tuple[str, str, float]]:
    """``(kind of P, label, g P^-1 g')`` for every command map: the level's path (repeated
    products, ``P^-1`` by an eigendecomposition) or, with ``check``, the check's
    (:func:`numpy.linalg.matrix_power`, Cholesky solves)."""
    if loop.k_u is None:
        raise AnalysisError("the loop carries no command row (k_u)")
    maps = command_maps(loop, N, iterative=not check)
    out = []
    for kind, Pk in P.items():
        Pk = (np.asarray(Pk, float) + np.asarray(Pk, float).T) / 2
        if check:
            L = np.linalg.cholesky(Pk)
        else:
            w_, V_ = np.linalg.eigh(Pk)
            Pi = (V_ / w_) @ V_.T
        for label, M in maps["T" if kind == "T" else "R"]:
            g = loop.k_u @ M
            if check:
                w = np.linalg.solve(L, g)
                q = float(w @ w)
            else:
                q = float(g @ Pi @ g)
            out.append((kind, label, q))
    return out


def linear_region(loop: SampledLoop, P: dict, N: int, u_limits, lambda_factor: float,
                  T: np.ndarray | None = None) -> RegionalCertificate:
    """The largest sublevel set of ``V`` on which the command never reaches the limit before
    the next checkpoint (module docstring).

    Parameters
    ----------
    loop : SampledLoop
        The loop in the coordinates of ``P`` (the certificate's ``z = T x``).
    P : dict of str to ndarray
        The certificate's forms per checkpoint kind.
    N : int
        The certificate's tail length (samples).
    u_limits : (float, float)
        Command limits (V).
    lambda_factor : float
        The certificate's verified decrease per checkpoint.
    T : ndarray, optional
        The scaling ``z = T x`` (for the extents in the loop's own state units); default I.
    """
    u0 = _u0(u_limits)
    gains = _gains(loop, P, N)
    kind, label, worst = max(gains, key=lambda g: g[2])
    c = u0 * u0 / worst
    PT = (P["T"] + P["T"].T) / 2
    PTi = np.linalg.inv(PT)
    e_ext = float(np.sqrt(c * loop.c @ PTi @ loop.c))
    u_ext = float(np.sqrt(c * loop.k_u @ PTi @ loop.k_u))
    Ti = np.eye(loop.n) if T is None else np.linalg.inv(T)
    X = Ti @ PTi @ Ti.T                 # x = T^-1 z: the ellipsoid in the loop's own states
    s_ext = np.sqrt(c * np.diag(X))
    return RegionalCertificate(float(c), float(u0), f"{label} (V_{kind})", e_ext, u_ext, s_ext,
                               float(lambda_factor))


@dataclass(frozen=True)
class RegionCheck:
    """Independent check of a :class:`RegionalCertificate`.

    Attributes
    ----------
    level_ratio : float
        ``c max_g g P^-1 g' / u0^2`` (at most ``1 + LEVEL_TOL``).
    max_command : float
        Largest ``|u|`` along the saturated simulations from the boundary (V).
    clipped : float
        Largest ``|u - sat(u)|`` along them (must be 0).
    trajectory_ratio : float
        Largest ``V_next / V_prev`` along them (at most ``lambda (1 + tol)``).
    n_runs : int
    passed : bool
    """

    level_ratio: float
    max_command: float
    clipped: float
    trajectory_ratio: float
    n_runs: int
    passed: bool


def boundary_states(loop: SampledLoop, P: dict, N: int, level: float, n_random: int,
                    seed: int, n_worst: int = 8) -> np.ndarray:
    """States on ``V_T = level``: the maximisers of the ``n_worst`` command maps from ``T``
    with the largest ``g P_T^-1 g'`` and ``n_random`` seeded random directions, both signs
    (shape (K, n))."""
    PT = (np.asarray(P["T"], float) + np.asarray(P["T"], float).T) / 2
    PTi = np.linalg.inv(PT)
    cand = []
    for _, M in command_maps(loop, N)["T"]:
        g = loop.k_u @ M
        x = PTi @ g
        q = float(g @ x)
        if q > 0:
            cand.append((q, x * np.sqrt(level / q)))
    cand.sort(key=lambda qx: -qx[0])
    xs = [x for _, x in cand[:n_worst]]
    rng = np.random.default_rng(seed)
    Z = rng.standard_normal((n_random, loop.n))
    L = np.linalg.cholesky(PT)
    Xr = np.linalg.solve(L.T, Z.T).T                  # V_T(Xr_k) = |Z_k|^2
    Xr *= np.sqrt(level) / np.linalg.norm(Z, axis=1)[:, None]
    X = np.vstack([np.array(xs).reshape(-1, loop.n), Xr])
    return np.vstack([X, -X])


def verify_region(loop: SampledLoop, P: dict, N: int, region: RegionalCertificate, u_limits,
                  classes: tuple = (), n_random: int = 32, seed: int = 0,
                  n_samples: int = 2000, tol: float = 1e-9) -> RegionCheck:
    """Recheck a region with numpy (:class:`RegionCheck`, module docstring): the level against
    the command maps rebuilt here, then saturated simulations from the boundary of the region
    (no command may clip, ``V`` must shrink by ``region.lambda_factor`` per checkpoint)."""
    u0 = _u0(u_limits)
    worst = max(g[2] for g in _gains(loop, P, N, check=True))
    ratio = region.level * worst / (u0 * u0)
    x0 = boundary_states(loop, P, N, region.level, n_random, seed)
    runs = simulate_sampled(loop, x0, n_samples, n_tail=N, classes=classes,
                            u_limits=u_limits)
    traj = check_trajectories(runs, P, region.lambda_factor, tol=tol)
    umax = 0.0
    for _kinds, states, _logs, _samples in runs.checkpoints:
        if states.size:
            umax = max(umax, float(np.max(np.abs(states @ loop.k_u))))
    passed = bool(ratio <= 1 + LEVEL_TOL and runs.max_clip == 0.0 and traj.passed)
    return RegionCheck(float(ratio), umax, float(runs.max_clip), traj.max_ratio,
                       int(x0.shape[0]), passed)
