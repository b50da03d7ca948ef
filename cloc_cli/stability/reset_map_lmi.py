"""The reset-map LMI shared by the sampled (:mod:`.sampled`) and the continuous-time
(:mod:`.continuous_map`) certificates: transitions between checkpoints, each
``P_in - M' P_out M - E' U E >= t I`` with copositive multipliers, assembled as sparse conic data
for Clarabel (and the same problem through cvxpy, for tests)."""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass

import numpy as np

#: upper bound of every ``P`` (``I <= P <= P_MAX I``)
_P_MAX = 1e6
#: Clarabel statuses whose last iterate ``accept_unfinished`` returns (the caller verifies it)
_UNFINISHED = ("MaxIterations", "MaxTime", "NumericalError", "InsufficientProgress")

# ----------------------------------------------------------------------------------------------
# transitions and the LMI
# ----------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Transition:
    """One checkpoint-to-checkpoint transition (module docstring).

    Attributes
    ----------
    name : str
        ``"RR"``, ``"RT"``, ``"TR"``, ``"TT"``, ``"RZ"`` or ``"TZ"``.
    j : int
        Reset interval (samples) for ``RR``/``TR``, ``N`` for the tails, 0 for ``RZ``/``TZ``.
    kind_in, kind_out : str
        ``"R"`` or ``"T"``.
    M : ndarray, shape (n, n)
    rows : tuple of int
        Which sign rows are used (indices ``i`` of ``c Phi^i ...``; ``-1`` = the previous-sample
        row ``-c``; the sign-change row is always last and always used).
    E : ndarray, shape (m, n) or None
        Unit-norm sign rows (``E x >= 0``); None for the equality transitions.
    W : ndarray, shape (n, k) or None
        Orthonormal basis of the subspace the condition is restricted to (the hyperplane of an
        equality transition; the reset surface in continuous time); None: all of ``R^n``.
    S : tuple of ndarray, shape (n, n)
        Quadratic forms non-negative on the transition's set, each with its own non-negative
        multiplier in the S-procedure (continuous time: "the crossing lies in this cell").
    G : ndarray, shape (n, n) or None
        Robustness term ``G rho_out`` subtracted from the condition, ``rho_out`` a variable
        with ``rho_out I >= J' P_out J`` (continuous time: the flow between grid points).
    """

    name: str
    j: int
    kind_in: str
    kind_out: str
    M: np.ndarray
    rows: tuple
    E: np.ndarray | None
    W: np.ndarray | None = None
    S: tuple = ()
    G: np.ndarray | None = None

    @property
    def key(self) -> str:
        """Name of its sign-row selection (shared by the sources of one interval)."""
        return f"{self.name}{self.j}" if self.name in ("RR", "TR") else self.name

    @property
    def label(self) -> str:
        return self.key + (f" from {self.kind_in}" if self.kind_in not in ("R", "T") else "")


def _unit(E: np.ndarray) -> np.ndarray:
    nr = np.linalg.norm(E, axis=1, keepdims=True)
    return E / np.where(nr > 0, nr, 1.0)


def default_rows(j: int, k: int = 5) -> tuple:
    """Sparse first choice: ``k`` samples spread over ``0..j-1`` (always 0 and ``j - 1``)."""
    return tuple(int(i) for i in np.unique(np.linspace(0, j - 1, min(j, k)).round()))


@dataclass(frozen=True)
class _Solution:
    status: str
    t: float
    P: dict | None
    U: list
    duals: np.ndarray
    seconds: float


def _triu(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs ``(i, j)``, ``i <= j``, in Clarabel's PSD-triangle order (upper triangle,
    column by column)."""
    cols = np.concatenate([np.full(c + 1, c) for c in range(n)])
    rows = np.concatenate([np.arange(c + 1) for c in range(n)])
    return rows, cols


def _sym_basis_images(L: np.ndarray, R: np.ndarray) -> np.ndarray:
    """For every symmetric basis matrix ``S_ab`` (``a <= b``, ``S_aa = e_a e_a'``,
    ``S_ab = e_a e_b' + e_b e_a'``) the svec (Clarabel order, off-diagonal times sqrt 2) of
    ``L' S_ab R`` symmetrised, i.e. ``(L' S_ab R + R' S_ab L) / 2``. Shapes: ``L, R`` (k, m);
    returns (m(m+1)/2, k(k+1)/2): column ``ab``."""
    k, m = L.shape
    ia, ib = _triu(k)
    ii, jj = _triu(m)
    # (L' S_ab R)_{ij} = L[a,i] R[b,j] + L[b,i] R[a,j]  (a != b), L[a,i] R[a,j] (a == b)
    X = (L[ia][:, ii] * R[ib][:, jj] + L[ib][:, ii] * R[ia][:, jj])
    Y = (R[ia][:, ii] * L[ib][:, jj] + R[ib][:, ii] * L[ia][:, jj])
    G = 0.5 * (X + Y)
    G[ia == ib] *= 0.5
    scale = np.where(ii == jj, 1.0, np.sqrt(2.0))
    return (G * scale[None, :]).T


def _svec(S: np.ndarray) -> np.ndarray:
    ii, jj = _triu(S.shape[0])
    return S[ii, jj] * np.where(ii == jj, 1.0, np.sqrt(2.0))


def _solve_lmi(trs: list[Transition], n: int, p_max: float = _P_MAX,
               rho_map: np.ndarray | None = None, t_min: float | None = None,
               time_limit_s: float | None = None, max_iter: int = 400,
               accept_unfinished: bool = False) -> _Solution:
    """The LMI of the module docstring, assembled as sparse conic data for Clarabel directly
    (cvxpy's compilation of a few hundred small LMIs takes several times the solve;
    :func:`_solve_lmi_cvxpy` is the same problem through cvxpy, for tests).

    Variables: the upper triangle of every ``P`` (one per checkpoint kind), ``t``, and per
    transition the strictly upper triangle of ``U`` (its diagonal only tightens the
    condition), plus ``rho_k`` with ``rho_k I >= rho_map' P_k rho_map`` for every kind ``k``
    that ends a transition with a robustness term ``G``.

    ``t_min=None`` maximises ``t``; ``t_min = tau`` solves the feasibility problem ``t >= tau``
    (no objective: an interior-point method then stops at a well-centred feasible point instead
    of pushing ``t`` against the bounds of ``P``, where Clarabel ends in NumericalError).
    ``time_limit_s``: Clarabel's wall-time limit. ``accept_unfinished``: also return the
    iterate when Clarabel stops at ``max_iter`` or the time limit (status ``"unfinished
    (<Clarabel's status>)"``, e.g. ``"unfinished (NumericalError)"``;
    only for a caller that verifies the point independently)."""
    import clarabel
    import scipy.sparse as sp

    n_sym = n * (n + 1) // 2
    kinds = sorted({tr.kind_in for tr in trs} | {tr.kind_out for tr in trs})
    off = {k: i * n_sym for i, k in enumerate(kinds)}
    i_t = len(kinds) * n_sym
    rho_kinds = sorted({tr.kind_out for tr in trs if tr.G is not None})
    i_rho = {k: i_t + 1 + i for i, k in enumerate(rho_kinds)}
    n_var = i_t + 1 + len(rho_kinds)
    u_off = []
    for tr in trs:
        m = 0 if tr.E is None else tr.E.shape[0]
        u_off.append((n_var, m))
        n_var += m * (m - 1) // 2 + len(tr.S)
    eye_n = np.eye(n)
    blocks, rhs, cones = [], [], []

    def add_psd(cols: dict, b: np.ndarray, size: int):
        # s = b - A v in the PSD cone: A has -(coefficients)
        blocks.append(cols)
        rhs.append(b)
        cones.append(clarabel.PSDTriangleConeT(size))

    ident = _sym_basis_images(eye_n, eye_n)
    for kind in kinds:
        add_psd({off[kind]: ident}, -_svec(eye_n), n)              # P - I >= 0
        add_psd({off[kind]: -ident}, p_max * _svec(eye_n), n)      # p_max I - P >= 0
    for kind in rho_kinds:                                          # rho I - R' P R >= 0
        add_psd({off[kind]: -_sym_basis_images(rho_map, rho_map),
                 i_rho[kind]: _svec(eye_n)[:, None]}, np.zeros(n_sym), n)
    for tr, (u0, m) in zip(trs, u_off, strict=True):
        W = eye_n if tr.W is None else tr.W
        size = W.shape[1]
        cols = {off[tr.kind_in]: _sym_basis_images(W, W)}
        out = -_sym_basis_images(tr.M @ W, tr.M @ W)
        if tr.kind_in == tr.kind_out:
            cols[off[tr.kind_in]] = cols[off[tr.kind_in]] + out
        else:
            cols[off[tr.kind_out]] = out
        cols[i_t] = -_svec(np.eye(size))[:, None]
        n_pairs = m * (m - 1) // 2
        if m > 1:
            EW = tr.E @ W
            G = -_sym_basis_images(EW, EW)
            ia, ib = _triu(m)
            cols[u0] = G[:, ia != ib]
        if tr.S:
            cols[u0 + n_pairs] = -np.column_stack([_svec(W.T @ Sk @ W) for Sk in tr.S])
        if tr.G is not None:
            cols[i_rho[tr.kind_out]] = -_svec(W.T @ tr.G @ W)[:, None]
        add_psd(cols, np.zeros(size * (size + 1) // 2), size)
    n_u = n_var - (i_t + 1)          # multipliers (and rho) are non-negative
    # assemble A (rows = cone entries) from the column blocks
    rows_A = []
    for cols in blocks:
        height = next(iter(cols.values())).shape[0]
        r_idx, c_idx, vals = [], [], []
        for start, G in cols.items():
            G = np.atleast_2d(G)
            rr, cc = np.nonzero(G)
            r_idx.append(rr)
            c_idx.append(cc + start)
            vals.append(-G[rr, cc])
        rows_A.append(sp.coo_matrix((np.concatenate(vals), (np.concatenate(r_idx),
                                                            np.concatenate(c_idx))),
                                    shape=(height, n_var)))
    if t_min is None:
        A = sp.vstack(rows_A + [-sp.eye(n_var, format="csc")[i_t + 1:]], format="csc")
        b = np.concatenate(rhs + [np.zeros(n_u)])
        cones.append(clarabel.NonnegativeConeT(n_u))
    else:                            # t - t_min >= 0 joins the non-negative cone
        A = sp.vstack(rows_A + [-sp.eye(n_var, format="csc")[i_t:]], format="csc")
        b = np.concatenate(rhs + [[-float(t_min)], np.zeros(n_u)])
        cones.append(clarabel.NonnegativeConeT(n_u + 1))
    q = np.zeros(n_var)
    if t_min is None:
        q[i_t] = -1.0
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.max_iter = int(max_iter)
    if time_limit_s is not None:
        settings.time_limit = float(max(time_limit_s, 1e-3))
    t0 = time.perf_counter()
    solver = clarabel.DefaultSolver(sp.csc_matrix((n_var, n_var)), q, A, b, cones, settings)
    sol = solver.solve()
    dt = time.perf_counter() - t0
    status = str(sol.status)
    z = np.array(sol.z)
    # duals of the transition cones (after the four bounds on P): their traces
    duals = []
    pos = (2 * len(kinds) + len(rho_kinds)) * n_sym
    for tr in trs:
        size = n if tr.W is None else tr.W.shape[1]
        ln = size * (size + 1) // 2
        ii, jj = _triu(size)
        duals.append(float(np.sum(z[pos:pos + ln][ii == jj])))
        pos += ln
    unfinished = accept_unfinished and status in _UNFINISHED and \
        len(sol.x) == n_var and np.all(np.isfinite(sol.x))
    if status not in ("Solved", "AlmostSolved") and not unfinished:
        # an infeasibility certificate's z is the dual ray: its weights say what blocks; so
        # do, approximately, those of a solve that stalls (on the testbed's CLOC-PI 1 the
        # NumericalError iterate's kappa/tau grew 3 -> 106: an infeasibility certificate
        # forming, and the re-solve reported PrimalInfeasible)
        stalled = status in ("NumericalError", "InsufficientProgress")
        weights = (np.array(duals) if "Infeasible" in status or stalled
                   else np.zeros(len(trs)))
        return _Solution(status, -np.inf, None, [], np.abs(weights), dt)
    duals = np.array(duals)
    x = np.array(sol.x)

    def sym(vec, k):
        S = np.zeros((k, k))
        ii, jj = _triu(k)
        S[ii, jj] = vec
        S[jj, ii] = vec
        return S

    P = {k: sym(x[off[k]:off[k] + n_sym], n) for k in kinds}
    U = []
    for tr, (u0, m) in zip(trs, u_off, strict=True):
        n_pairs = m * (m - 1) // 2
        Uq = None
        if tr.E is not None:
            Uq = np.zeros((m, m))
            ia, ib = _triu(m)
            strict = ia != ib
            Uq[ia[strict], ib[strict]] = x[u0:u0 + n_pairs]
            Uq = Uq + Uq.T
        if tr.S:
            U.append((Uq, x[u0 + n_pairs:u0 + n_pairs + len(tr.S)].copy()))
        else:
            U.append(Uq)
    return _Solution("optimal" if status == "Solved" else
                     f"unfinished ({status})" if unfinished else "optimal_inaccurate",
                     float(x[i_t]), P, U, duals, dt)


def cvxpy_problem(trs: list[Transition], n: int, p_max: float | None = _P_MAX,
                  feasibility: bool = False):
    """The LMI of :func:`_solve_lmi` in cvxpy: ``(problem, P, U, t)``, ``P`` by kind, ``U``
    per transition (None without sign rows). ``p_max`` None: no upper bound on ``P``;
    ``feasibility``: find a point with ``t >= 1e-6`` instead of maximising ``t`` (the
    prototypes in docs/stability_forms solve it with SCS)."""
    import cvxpy as cp

    kinds = sorted({tr.kind_in for tr in trs} | {tr.kind_out for tr in trs})
    P = {k: cp.Variable((n, n), symmetric=True) for k in kinds}
    t = cp.Variable()
    eye = np.eye(n)
    cons = []
    for Pk in P.values():
        cons += [Pk >> eye] + ([] if p_max is None else [Pk << p_max * eye])
    Us = []
    for tr in trs:
        Q = P[tr.kind_in] - tr.M.T @ P[tr.kind_out] @ tr.M
        if tr.E is not None:
            m = tr.E.shape[0]
            U = cp.Variable((m, m), symmetric=True)
            cons += [U >= 0, cp.diag(U) == 0]
            Us.append(U)
            Q = Q - tr.E.T @ U @ tr.E
            size = n
        else:
            Us.append(None)
            Q = tr.W.T @ Q @ tr.W
            size = tr.W.shape[1]
        cons.append((Q + Q.T) / 2 - t * np.eye(size) >> 0)
    if feasibility:
        return cp.Problem(cp.Minimize(0), cons + [t >= 1e-6]), P, Us, t
    return cp.Problem(cp.Maximize(t), cons), P, Us, t


def _solve_lmi_cvxpy(trs: list[Transition], n: int, p_max: float = _P_MAX) -> _Solution:
    """:func:`_solve_lmi` written with cvxpy (the reference for tests; slow to compile)."""
    import cvxpy as cp

    prob, P, Us, t = cvxpy_problem(trs, n, p_max)
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        prob.solve(solver=cp.CLARABEL)
    return _Solution(str(prob.status), float(t.value),
                     {k: np.array(v.value) for k, v in P.items()},
                     [None if U is None else np.array(U.value) for U in Us],
                     np.zeros(len(trs)), time.perf_counter() - t0)


#: seconds per unit of :func:`lmi_work` for one Clarabel solve: 2.7e-7 to 4.1e-7 measured on
#: CgLp-PID, CLOC-PI 1 and 2 at 10 kHz (1.6e8-2.9e8 units, 44-119 s per solve) on the shared
#: 2-core machine at a load average near 10; a machine to itself is several times faster, so
#: the estimate is an upper-side guess good to about a factor 3
SECONDS_PER_WORK = 2e-7


def lmi_size(trs: list[Transition], n: int) -> dict:
    """Size of the LMI :func:`_solve_lmi` builds, before building it: ``variables`` (``P``
    triangles, ``t``, multipliers), ``psd_blocks``, ``psd_entries`` (rows of the conic matrix)
    and ``work`` (:func:`lmi_work`)."""
    n_sym = n * (n + 1) // 2
    kinds = {tr.kind_in for tr in trs} | {tr.kind_out for tr in trs}
    n_var = len(kinds) * n_sym + 1
    entries = 2 * len(kinds) * n_sym
    for tr in trs:
        m = 0 if tr.E is None else tr.E.shape[0]
        size = n if tr.W is None else tr.W.shape[1]
        n_var += m * (m - 1) // 2 + len(tr.S)
        entries += size * (size + 1) // 2
    return {"variables": int(n_var), "psd_blocks": len(trs) + 2 * len(kinds),
            "psd_entries": int(entries), "work": lmi_work(trs, n)}


def lmi_work(trs: list[Transition], n: int) -> float:
    """Cost model of one interior-point solve: every transition couples its block's entries
    (``s = size (size + 1) / 2``) with its multipliers ``u`` and the shared ``P`` triangles,
    so one factorisation costs about ``sum_q (s_q + u_q)^2 n_sym`` and Clarabel takes a few
    dozen of them."""
    n_sym = n * (n + 1) // 2
    total = 0.0
    for tr in trs:
        m = 0 if tr.E is None else tr.E.shape[0]
        size = n if tr.W is None else tr.W.shape[1]
        total += (size * (size + 1) / 2 + m * (m - 1) / 2) ** 2 * n_sym
    return float(total)


def estimate_seconds(trs: list[Transition], n: int) -> float:
    """Estimated wall time (s) of one solve (:data:`SECONDS_PER_WORK`)."""
    return SECONDS_PER_WORK * lmi_work(trs, n)
