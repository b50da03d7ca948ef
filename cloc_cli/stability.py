"""Stability of the closed reset loop: eigenvalues, H_beta (LMI and frequency domain), a
reset-interval-dependent condition and simulation evidence, combined into one honest verdict.

Closed loop (``r = 0``) in the ``[x_p; x_nr; x_r]`` order of :meth:`ClosedLoop.ordered`:
``xdot = A x`` while ``e = -C_p x_p != 0``, ``x_r+ = A_rho x_r`` when ``e = 0``.

**H_beta** (Beker, Hollot, Chait, Han 2004, with the partial-reset extension; REFERENCE.md): there
are ``beta`` (``n_r``) and ``P_rho = P_rho^T > 0`` with ``H_beta(s) = [beta C_p, 0, P_rho]
(sI - A)^-1 [0; 0; I]`` strictly positive real and ``A_rho P_rho A_rho - P_rho <= 0``. KYP form
used here (homogeneous, so it is normalised by ``P >= I``)::

    find P = P^T >= I with P[:, r] = [C_p^T beta^T; 0; P_rho] and
         A^T P + P A + 2 sigma P <= 0,   A_rho P_rho A_rho - P_rho <= 0.

Feasibility at some ``sigma > 0`` gives the strict inequality ``A^T P + P A <= -2 sigma P < 0``
(so no extra epsilon is needed) and ``V = x^T P x`` decays at least as ``exp(-2 sigma t)``.
``hbeta_margin`` is the largest such ``sigma`` (rad/s, found by bisection; it is at most the base
linear margin ``-max Re eig A``). Negative means H_beta cannot hold; its value says how far.
The LMI is solved in diagonally balanced, time-scaled coordinates (a diagonal similarity keeps the
block structure and ``A_rho``; ``beta`` and ``P`` are mapped back).

**Independent verification** (numpy only, original coordinates): eigenvalues of ``P``, of
``A^T P + P A`` and of the reset block, the structure residual, and SPR of ``H_beta(j w)`` on a
dense grid (Hermitian part positive definite) with the strictly proper limit
``-He(C_0 A B_0) > 0`` and ``A`` Hurwitz.

**Frequency-domain check** (no SDP solver): the same SPR condition searched over ``beta, P_rho``
directly from ``H_beta(j w) = beta g(j w) + P_rho M(j w)``, which is affine in the unknowns.
The LMI implies SPR, so the frequency margin is never below the LMI margin; they coincide when
``(A + sigma I, [0; 0; I])`` is controllable and ``(A + sigma I, C_0)`` observable (KYP /
Meyer-Kalman-Yakubovich lemma). With weakly controllable modes the KYP ``P`` is ill-conditioned
and the solver certifies less than the frequency domain shows; that gap is reported, never
used to certify. For
``n_r = 1`` (``P_rho = 1`` w.l.o.g.) each frequency bounds ``beta`` from one side, so the feasible
set is an interval computed in closed form. For ``n_r > 1`` the concave function
``min_w lambda_min(He H_beta)`` is maximised by Kelley's cutting planes (LPs with
``scipy.optimize.linprog``), which returns a proven upper bound and a feasible lower bound.

**Reset-interval-dependent condition** (after Banos, Carrasco, Barreiro 2011, IEEE TAC,
"Reset times-dependent stability of reset control systems"): after-reset states live in
``S = A_R ker(C_e)``; between two resets ``x_{k+1}+ = A_R expm(A tau_k) x_k+`` with
``C_e expm(A tau_k) x_k+ = 0``. If ``V(z) = z^T Q z`` on ``S`` contracts by ``rho < 1`` for every
``tau`` in ``[tau_m, tau_M]`` (on the states back on the reset surface), every solution whose
reset intervals stay in that range converges (flows over bounded intervals are bounded). It can
hold with an unstable base linear loop, but it is *conditional*: the interval range is taken from
the simulations, not proven, so it never yields "certified".
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg

from .closedloop import ClosedLoop
from .df import expm_grid
from .errors import AnalysisError
from .stability_sim import SimulationEvidence, simulate_evidence

VERDICT_LINEAR = "certified stable (linear)"
VERDICT_HBETA = "certified stable (H_beta)"
VERDICT_SIM = "not certified; all simulations decay"
VERDICT_UNSTABLE = "unstable"
VERDICT_INCONCLUSIVE = "not certified; simulations inconclusive"

_BISECTION_TOL = 1e-4      # scaled units (fraction of the spectral radius)
_SPR_GRID = 4000


# ----------------------------------------------------------------------------------------------
# coordinates
# ----------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class OrderedLoop:
    """The loop in ``[x_p; x_nr; x_r]`` order, plus balanced, time-scaled coordinates.

    ``x = diag(scale) z`` and time ``t = t' / omega0``: ``A_s = diag(1/scale) A diag(scale) /
    omega0``.
    """

    A: np.ndarray
    C_p: np.ndarray
    a_rho: np.ndarray
    n_r: int
    n_p: int
    scale: np.ndarray
    omega0: float

    @property
    def n(self) -> int:
        return self.A.shape[0]

    @property
    def r_idx(self) -> np.ndarray:
        return np.arange(self.n - self.n_r, self.n)

    @property
    def A_s(self) -> np.ndarray:
        return self.A * self.scale[None, :] / self.scale[:, None] / self.omega0

    @property
    def C_p_s(self) -> np.ndarray:
        return self.C_p * self.scale

    @property
    def B0(self) -> np.ndarray:
        B = np.zeros((self.n, self.n_r))
        B[self.r_idx, np.arange(self.n_r)] = 1.0
        return B


def order_loop(cl: ClosedLoop) -> OrderedLoop:
    """Reorder ``cl`` to ``[x_p; x_nr; x_r]`` and choose balanced coordinates."""
    _, A, C_p, a_rho, n_r = cl.ordered()
    A = np.asarray(A, dtype=float)
    _, (scale, _) = scipy.linalg.matrix_balance(A, permute=False, separate=True)
    ev = np.linalg.eigvals(A)
    omega0 = float(np.max(np.abs(ev))) if ev.size and np.max(np.abs(ev)) > 0 else 1.0
    return OrderedLoop(A=A, C_p=np.asarray(C_p, float), a_rho=np.asarray(a_rho, float),
                       n_r=int(n_r), n_p=int(cl.n_plant), scale=np.asarray(scale),
                       omega0=omega0)


def hbeta_output(loop: OrderedLoop, beta, P_rho) -> np.ndarray:
    """The output matrix ``C0 = [beta C_p, 0, P_rho]`` of ``H_beta``, shape (n_r, n)."""
    n_r = loop.n_r
    beta = np.asarray(beta, float).reshape(n_r)
    C0 = np.zeros((n_r, loop.n))
    C0[:, : loop.n_p] = np.outer(beta, loop.C_p[: loop.n_p])
    C0[:, loop.r_idx] = np.asarray(P_rho, float).reshape(n_r, n_r)
    return C0


def spr_curve(loop: OrderedLoop, beta, P_rho, omega) -> np.ndarray:
    """``lambda_min He H_beta(j w)`` (K,): positive on ``omega`` where ``H_beta`` is SPR."""
    H = hbeta_response(loop, beta, P_rho, omega)
    return np.linalg.eigvalsh((H + np.conj(np.swapaxes(H, -1, -2))) / 2)[:, 0]


def hbeta_response(loop: OrderedLoop, beta, P_rho, omega, sigma: float = 0.0) -> np.ndarray:
    """``H_beta(j w - sigma)`` in original coordinates, shape (K, n_r, n_r) (``omega`` in rad/s).

    ``H_beta(s) = [beta C_p, 0, P_rho] (s I - A)^-1 [0; 0; I]``.
    """
    n, n_r = loop.n, loop.n_r
    C0 = hbeta_output(loop, beta, P_rho)
    s = 1j * np.asarray(omega, float).reshape(-1, 1, 1)
    M = s * np.eye(n) - (loop.A + sigma * np.eye(n))
    X = np.linalg.solve(M, np.broadcast_to(loop.B0, M.shape[:-1] + (n_r,)))
    return C0 @ X


def spr_grid(loop: OrderedLoop, n_points: int = _SPR_GRID) -> np.ndarray:
    """Dense frequency grid (rad/s) for SPR checks: 0, a log grid three decades beyond the loop's
    eigenvalue moduli on both sides, and the imaginary parts of the eigenvalues."""
    ev = np.linalg.eigvals(loop.A)
    mods = np.abs(ev[np.abs(ev) > 0])
    lo = (mods.min() if mods.size else 1.0) * 1e-3
    hi = (mods.max() if mods.size else 1.0) * 1e3
    grid = np.concatenate([[0.0], np.geomspace(lo, hi, n_points), np.abs(ev.imag)])
    return np.unique(grid)


# ----------------------------------------------------------------------------------------------
# H_beta LMI
# ----------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class CertificateCheck:
    """Independent (numpy) verification of an H_beta certificate, original coordinates.

    Attributes
    ----------
    min_eig_P : float
        ``lambda_min(P) / ||P||``; must be > 0.
    max_eig_lyapunov : float
        ``lambda_max(A^T P + P A) / (||A|| ||P||)``; must be < 0.
    structure_residual : float
        ``||P[:, r] - [C_p^T beta^T; 0; P_rho]|| / ||P||``; must be ~0.
    max_eig_reset : float
        ``lambda_max(A_rho P_rho A_rho - P_rho) / ||P_rho||``; must be <= ~0.
    spr_min : float
        ``min_w lambda_min(He H_beta(j w)) (1 + (w/omega0)^2) / ||P_rho||`` over the dense grid;
        must be > 0.
    spr_limit : float
        ``lambda_min(-He(C_0 A B_0)) / (omega0 ||P_rho||)`` (strictly proper SPR limit); > 0.
    hurwitz : bool
    passed : bool
    """

    min_eig_P: float
    max_eig_lyapunov: float
    structure_residual: float
    max_eig_reset: float
    spr_min: float
    spr_limit: float
    hurwitz: bool
    passed: bool


@dataclass(frozen=True)
class HbetaResult:
    """H_beta LMI result.

    Attributes
    ----------
    margin : float
        Largest ``sigma`` (rad/s) for which the LMI was solved feasibly (lower end of the final
        bisection bracket); ``> 0`` means H_beta holds (if the certificate verifies).
    feasible : bool
        ``margin > 0`` and the certificate passed the independent check.
    beta : ndarray, shape (n_r,) or None
        Original coordinates, from the certificate solve (at ``sigma_certificate``).
    P_rho : ndarray, shape (n_r, n_r) or None
    P : ndarray, shape (n, n) or None
        Lyapunov matrix in the ordered original coordinates.
    sigma_certificate : float
        Decay rate (rad/s) the returned ``P`` certifies (half the margin when feasible).
    check : CertificateCheck or None
    n_solves : int
    note : str
    """

    margin: float
    feasible: bool
    beta: np.ndarray | None
    P_rho: np.ndarray | None
    P: np.ndarray | None
    sigma_certificate: float
    check: CertificateCheck | None
    n_solves: int
    note: str = ""


class _HbetaLMI:
    """cvxpy problem with ``sigma`` as a parameter (compiled once, solved by Clarabel)."""

    def __init__(self, loop: OrderedLoop):
        import cvxpy as cp

        n, n_r, n_p = loop.n, loop.n_r, loop.n_p
        A = loop.A_s
        Cp = loop.C_p_s[:n_p]
        n_x = n - n_r
        self.X = cp.Variable((n_x, n_x), symmetric=True)
        self.beta = cp.Variable(n_r)
        self.P_rho = cp.Variable((n_r, n_r), symmetric=True)
        top = cp.vstack([cp.reshape(Cp, (n_p, 1), order="F") @ cp.reshape(self.beta, (1, n_r),
                                                                           order="F"),
                         np.zeros((n_x - n_p, n_r))]) if n_x > n_p else \
            cp.reshape(Cp, (n_p, 1), order="F") @ cp.reshape(self.beta, (1, n_r), order="F")
        P = cp.bmat([[self.X, top], [top.T, self.P_rho]])
        self.P = P
        self.sigma = cp.Parameter()
        lyap = A.T @ P + P @ A + 2 * self.sigma * P
        Ar = np.diag(loop.a_rho)
        reset = Ar @ self.P_rho @ Ar - self.P_rho
        cons = [P - np.eye(n) >> 0, -(lyap + lyap.T) / 2 >> 0, -(reset + reset.T) / 2 >> 0]
        self.problem = cp.Problem(cp.Minimize(cp.trace(P)), cons)

    def solve(self, sigma_s: float):
        import cvxpy as cp

        self.sigma.value = sigma_s
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)
                self.problem.solve(solver=cp.CLARABEL)
        except cp.error.SolverError:
            return None
        if self.problem.status != cp.OPTIMAL:
            return None
        return (np.array(self.P.value), np.array(self.beta.value).reshape(-1),
                np.array(self.P_rho.value))


def _to_original(loop: OrderedLoop, P_s, beta_s, P_rho_s):
    d = 1.0 / loop.scale
    P = P_s * d[:, None] * d[None, :]
    P = (P + P.T) / 2
    dr = d[loop.r_idx]
    return P, beta_s * dr, (P_rho_s * dr[:, None] * dr[None, :])


def verify_certificate(loop: OrderedLoop, P, beta, P_rho, omega=None) -> CertificateCheck:
    """Check an H_beta certificate with numpy only (see :class:`CertificateCheck`)."""
    A = loop.A
    n, n_r, n_p = loop.n, loop.n_r, loop.n_p
    P = np.asarray(P, float)
    nP = np.linalg.norm(P, 2)
    min_eig_P = float(np.linalg.eigvalsh((P + P.T) / 2).min() / nP)
    lyap = A.T @ P + P @ A
    max_lyap = float(np.linalg.eigvalsh((lyap + lyap.T) / 2).max()
                     / (np.linalg.norm(A, 2) * nP))
    expected = np.zeros((n, n_r))
    expected[:n_p] = np.outer(loop.C_p[:n_p], beta)
    expected[loop.r_idx] = P_rho
    structure = float(np.linalg.norm(P[:, loop.r_idx] - expected) / nP)
    Ar = np.diag(loop.a_rho)
    nPr = np.linalg.norm(P_rho, 2)
    reset = Ar @ P_rho @ Ar - P_rho
    max_reset = float(np.linalg.eigvalsh((reset + reset.T) / 2).max() / nPr)
    omega = spr_grid(loop) if omega is None else np.asarray(omega, float)
    weight = 1.0 + (omega / loop.omega0) ** 2
    spr_min = float(np.min(spr_curve(loop, beta, P_rho, omega) * weight) / nPr)
    lim = hbeta_output(loop, beta, P_rho) @ A @ loop.B0
    spr_limit = float(np.linalg.eigvalsh(-(lim + lim.T) / 2).min() / (loop.omega0 * nPr))
    hurwitz = bool(np.max(np.linalg.eigvals(A).real) < 0)
    passed = (min_eig_P > 0 and max_lyap < 0 and structure < 1e-8 and max_reset <= 1e-8
              and spr_min > 0 and spr_limit > 0 and hurwitz)
    return CertificateCheck(min_eig_P, max_lyap, structure, max_reset, spr_min, spr_limit,
                            hurwitz, bool(passed))


def hbeta_lmi(loop: OrderedLoop, tol: float = _BISECTION_TOL) -> HbetaResult:
    """Largest H_beta decay margin by bisection on ``sigma`` and a verified certificate.

    Bracket: ``sigma_lo = -lambda_max(He A_s)`` is feasible with ``P = I, beta = 0`` (by
    construction), ``sigma_hi = -max Re eig(A_s)`` cannot be exceeded.
    """
    if loop.n_r == 0:
        raise AnalysisError("H_beta needs at least one reset state; the loop is linear")
    A_s = loop.A_s
    hi = float(-np.max(np.linalg.eigvals(A_s).real))
    base_hurwitz = hi > 0
    lo = float(-np.linalg.eigvalsh((A_s + A_s.T) / 2).max())
    lmi = _HbetaLMI(loop)
    n_solves = 0
    best = None
    if lo >= hi:
        lo = hi - 1.0
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        sol = lmi.solve(mid)
        n_solves += 1
        if sol is None:
            hi = mid
        else:
            lo, best = mid, sol
    margin = lo * loop.omega0
    if margin <= 0:
        beta = P_rho = P = None
        if best is not None:
            P, beta, P_rho = _to_original(loop, *best)
        return HbetaResult(margin=margin, feasible=False, beta=beta, P_rho=P_rho, P=P,
                           sigma_certificate=lo * loop.omega0, check=None, n_solves=n_solves,
                           note="infeasible" + ("" if base_hurwitz else
                                                 " (base linear loop not Hurwitz)"))
    sigma_c = 0.5 * lo
    sol = lmi.solve(sigma_c)
    n_solves += 1
    if sol is None:
        sol, sigma_c = best, lo
    P, beta, P_rho = _to_original(loop, *sol)
    check = verify_certificate(loop, P, beta, P_rho)
    return HbetaResult(margin=margin, feasible=check.passed, beta=beta, P_rho=P_rho, P=P,
                       sigma_certificate=sigma_c * loop.omega0, check=check, n_solves=n_solves,
                       note="certificate verified" if check.passed else
                       "solver reported feasible but the certificate failed verification")


# ----------------------------------------------------------------------------------------------
# frequency-domain H_beta check (no SDP solver)
# ----------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class FrequencyCheck:
    """Frequency-domain search for ``beta, P_rho`` making ``H_beta`` SPR.

    Attributes
    ----------
    feasible : bool or None
        True: a (``beta``, ``P_rho``) with SPR on the grid was found; False: proven impossible on
        the grid (or ``A`` not Hurwitz); None: undecided (cutting planes did not converge).
    margin : float
        Largest ``sigma`` (rad/s) for which ``H_beta(s - sigma)`` can be made SPR with
        ``A + sigma I`` Hurwitz (bisection, same tolerance as the LMI).
    beta, P_rho : ndarray or None
        Best parameters at ``sigma = 0`` (original coordinates, ``P_rho`` normalised to trace 1
        in scaled coordinates); None when ``A`` is not Hurwitz.
    score : float
        ``max min_w lambda_min(He H_beta) weight`` found at ``sigma = 0`` (scaled units; > 0 means
        SPR on the grid).
    method : str
        ``"interval"`` (n_r = 1, closed form) or ``"cutting-plane"``.
    """

    feasible: bool | None
    margin: float
    beta: np.ndarray | None
    P_rho: np.ndarray | None
    score: float
    method: str


def _freq_pieces(loop: OrderedLoop, sigma_s: float, omega_s: np.ndarray):
    """Scaled ``g(jw)`` (K, n_r), ``M(jw)`` (K, n_r, n_r), weights (K,), and the limit terms."""
    n, n_r, n_p = loop.n, loop.n_r, loop.n_p
    A = loop.A_s + sigma_s * np.eye(n)
    Cp = loop.C_p_s[:n_p]
    s = 1j * omega_s.reshape(-1, 1, 1)
    R = np.linalg.solve(s * np.eye(n) - A, np.broadcast_to(loop.B0, (omega_s.size, n, n_r)))
    g = np.einsum("p,kpr->kr", Cp, R[:, :n_p, :])
    M = R[:, loop.r_idx, :]
    weight = 1.0 + omega_s ** 2
    # strictly proper limit: w^2 He H -> -He(C0 A B0), C0 A B0 = beta (Cp A[p, r]) + P_rho A[r, r]
    g_inf = Cp @ A[:n_p][:, loop.r_idx]
    M_inf = A[np.ix_(loop.r_idx, loop.r_idx)]
    return g, M, weight, g_inf, M_inf


def _interval_check(loop: OrderedLoop, sigma_s: float, omega_s: np.ndarray,
                    beta_box: float = 1e6):
    """n_r = 1 (``P_rho = 1``): every frequency (and the strictly proper limit) gives one affine
    constraint ``a_i beta + b_i > 0``, so the feasible ``beta`` form an interval. The score
    ``min_i (a_i beta + b_i)`` is concave and piecewise linear and is maximised by golden-section
    search on ``[-beta_box, beta_box]`` (scaled coordinates). Returns (feasible, beta, score);
    ``beta`` is the best one even when infeasible."""
    g, M, weight, g_inf, M_inf = _freq_pieces(loop, sigma_s, omega_s)
    a = np.concatenate([g[:, 0].real * weight, [-g_inf[0]]])
    b = np.concatenate([M[:, 0, 0].real * weight, [-M_inf[0, 0]]])

    def score(beta):
        return float(np.min(a * beta + b))

    # golden-section search: exact for a concave function up to the bracket resolution
    lo, hi = -beta_box, beta_box
    ratio = (np.sqrt(5.0) - 1.0) / 2.0
    x1, x2 = hi - ratio * (hi - lo), lo + ratio * (hi - lo)
    f1, f2 = score(x1), score(x2)
    for _ in range(300):
        if f1 < f2:
            lo, x1, f1 = x1, x2, f2
            x2 = lo + ratio * (hi - lo)
            f2 = score(x2)
        else:
            hi, x2, f2 = x2, x1, f1
            x1 = hi - ratio * (hi - lo)
            f1 = score(x1)
        if hi - lo < 1e-13 * max(1.0, abs(lo), abs(hi)):
            break
    beta = x1 if f1 >= f2 else x2
    best = max(f1, f2)
    return bool(best > 0), np.array([beta]), best


def _sym_basis(n_r: int):
    basis = []
    for i in range(n_r):
        for j in range(i, n_r):
            E = np.zeros((n_r, n_r))
            E[i, j] = E[j, i] = 1.0
            basis.append(E)
    return basis


def _cutting_plane_check(loop: OrderedLoop, sigma_s: float, omega_s: np.ndarray,
                         beta_box: float = 1e3, max_iter: int = 300, tol: float = 1e-7):
    """n_r > 1: Kelley cutting planes on ``max_{beta, P_rho: tr P_rho = 1} phi``,
    ``phi = min(min_w lambda_min(weight He H), lambda_min(P_rho), lambda_min(P_rho - A_rho P_rho
    A_rho))``. Returns (feasible or None, beta, P_rho, best lower bound)."""
    from scipy.optimize import linprog

    g, M, weight, g_inf, M_inf = _freq_pieces(loop, sigma_s, omega_s)
    n_r = loop.n_r
    basis = _sym_basis(n_r)
    n_theta = n_r + len(basis)
    Ar = np.diag(loop.a_rho)

    def He(X):
        return (X + np.conj(np.swapaxes(X, -1, -2))) / 2

    # linear maps theta -> Hermitian matrices, one per constraint family
    def matrices(theta):
        beta = theta[:n_r]
        P = sum(t * E for t, E in zip(theta[n_r:], basis, strict=True))
        Hs = weight[:, None, None] * He(beta[None, :, None] * g[:, None, :] + P @ M)
        lim = -He(np.outer(beta, g_inf) + P @ M_inf)
        return Hs, lim, P, P - Ar @ P @ Ar

    def unit_maps():
        """The LMI blocks at every unit vector ``theta = e_k`` (X is affine in theta)."""
        rows = []
        for k in range(n_theta):
            e = np.zeros(n_theta)
            e[k] = 1.0
            Hs, lim, P, R = matrices(e)
            rows.append((Hs, lim, P, R))
        return rows

    units = unit_maps()
    cuts_A, cuts_b = [], []

    def add_cut(family, idx, v, is_objective):
        coeff = np.empty(n_theta)
        for k, (Hs, lim, P, R) in enumerate(units):
            X = {"H": Hs[idx] if idx is not None else None, "lim": lim, "P": P, "R": R}[family]
            coeff[k] = float(np.real(np.conj(v) @ X @ v))
        # t <= coeff . theta  (objective)  or  0 <= coeff . theta (reset condition)
        row = np.concatenate([-coeff, [1.0 if is_objective else 0.0]])
        cuts_A.append(row)
        cuts_b.append(0.0)

    eye = np.eye(n_r)
    for i in range(n_r):
        add_cut("P", None, eye[i], True)
        add_cut("R", None, eye[i], False)
        add_cut("lim", None, eye[i], True)
    for idx in np.linspace(0, omega_s.size - 1, 24).astype(int):
        for i in range(n_r):
            add_cut("H", idx, eye[i], True)
    trace_row = np.zeros(n_theta + 1)
    for k, E in enumerate(basis):
        trace_row[n_r + k] = np.trace(E)
    bounds = [(-beta_box, beta_box)] * n_r + [(-1.0, 1.0)] * len(basis) + [(None, None)]
    c = np.zeros(n_theta + 1)
    c[-1] = -1.0
    best_lb, best_theta = -np.inf, None
    for _ in range(max_iter):
        res = linprog(c, A_ub=np.array(cuts_A), b_ub=np.array(cuts_b), A_eq=trace_row[None, :],
                      b_eq=[1.0], bounds=bounds, method="highs")
        if res.status != 0:
            return None, None, None, best_lb
        theta, ub = res.x[:n_theta], res.x[-1]
        Hs, lim, P, R = matrices(theta)
        wH, vH = np.linalg.eigh(Hs)
        wl, vl = np.linalg.eigh(lim)
        wP, vP = np.linalg.eigh(P)
        wR, vR = np.linalg.eigh(R)
        phi = min(wH[:, 0].min(), wl[0], wP[0])
        if wR[0] >= -1e-12 and phi > best_lb:
            best_lb, best_theta = phi, theta
        if ub < 0:
            return False, None, None, best_lb
        if best_lb > 0:
            break
        if ub - best_lb < tol:
            break
        worst = np.argsort(wH[:, 0])[:4]
        for idx in worst:
            add_cut("H", int(idx), vH[idx, :, 0], True)
        add_cut("lim", None, vl[:, 0], True)
        add_cut("P", None, vP[:, 0], True)
        if wR[0] < 0:
            add_cut("R", None, vR[:, 0], False)
    if best_theta is None:
        return None, None, None, best_lb
    beta = best_theta[:n_r]
    P = sum(t * E for t, E in zip(best_theta[n_r:], basis, strict=True))
    feasible = True if best_lb > 0 else None
    return feasible, beta, P, best_lb


def _freq_feasible(loop: OrderedLoop, sigma_s: float, omega_s: np.ndarray):
    if np.max(np.linalg.eigvals(loop.A_s).real) + sigma_s >= 0:
        return False, None, None, -np.inf
    if loop.n_r == 1:
        ok, beta, score = _interval_check(loop, sigma_s, omega_s)
        return ok, beta, np.ones((1, 1)), score
    return _cutting_plane_check(loop, sigma_s, omega_s)


def frequency_check(loop: OrderedLoop, tol: float = _BISECTION_TOL,
                    n_points: int = 1500) -> FrequencyCheck:
    """Solver-free frequency-domain H_beta check and its margin (see module docstring)."""
    if loop.n_r == 0:
        raise AnalysisError("H_beta needs at least one reset state; the loop is linear")
    omega_s = spr_grid(loop, n_points) / loop.omega0
    ok0, beta_s, P_s, score = _freq_feasible(loop, 0.0, omega_s)
    A_s = loop.A_s
    hi = float(-np.max(np.linalg.eigvals(A_s).real))
    lo = float(-np.linalg.eigvalsh((A_s + A_s.T) / 2).max())
    if lo >= hi:
        lo = hi - 1.0
    undecided = False
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        ok = _freq_feasible(loop, mid, omega_s)[0]
        if ok is None:
            undecided = True
            ok = False
        if ok:
            lo = mid
        else:
            hi = mid
    beta = P_rho = None
    if beta_s is not None:
        _, beta, P_rho = _to_original(loop, np.eye(loop.n), beta_s, P_s)
    method = "interval" if loop.n_r == 1 else "cutting-plane"
    if undecided and ok0 is not True:
        method += " (undecided at some sigma)"
    return FrequencyCheck(feasible=ok0, margin=lo * loop.omega0, beta=beta, P_rho=P_rho,
                          score=float(score), method=method)


# ----------------------------------------------------------------------------------------------
# reset-interval-dependent condition (conditional)
# ----------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class ResetIntervalResult:
    """Reset-interval-dependent contraction of ``V = z^T Q z`` on the after-reset subspace.

    Attributes
    ----------
    tau_range : tuple of float
        Reset-interval range assumed (s).
    rho : float
        Smallest contraction factor per reset found (``sqrt`` of the bisected ``rho^2``); < 1
        means every solution whose reset intervals stay in ``tau_range`` converges.
    holds : bool
        ``rho < 1`` and the check of ``Q`` with numpy passed on a grid twice as dense.
    max_violation : float
        Largest ``lambda_max(W^T (F^T Q F - rho^2 Q) W) / ||Q||`` on the dense check grid
        (``rho - 1`` when ``dim S = 1``).
    n_tau : int
        Interval grid points (1 when ``dim S = 1``: the single reset interval).
    """

    tau_range: tuple[float, float]
    rho: float
    holds: bool
    max_violation: float
    n_tau: int

    @property
    def method(self) -> str:
        return "reset-interval LMI (Banos et al. 2011)"

    def describe(self) -> str:
        lo, hi = (1e3 * t for t in self.tau_range)
        if self.holds:
            return (f"conditional: V contracts by {self.rho:.4g} per reset if every reset "
                    f"interval lies in [{lo:.4g}, {hi:.4g}] ms (range from the simulations, not "
                    f"proven)")
        if np.isfinite(self.rho) and self.rho < 1:
            return (f"no contraction: factor {self.rho:.4g} on the {self.n_tau}-point interval "
                    f"grid over [{lo:.4g}, {hi:.4g}] ms, but violated between grid points")
        best = f"best factor {self.rho:.4g}" if np.isfinite(self.rho) else "no bound below 1e3"
        return f"no contraction found for reset intervals in [{lo:.4g}, {hi:.4g}] ms ({best})"


def _reset_surface(loop: OrderedLoop):
    """``(ce, a_R, N)``: the error row ``e = ce x`` (``r = 0``), the reset diagonal and an
    orthonormal basis ``N`` of the after-reset states ``S = A_R ker(C_e)`` (scaled
    coordinates)."""
    n = loop.n
    ce = np.zeros(n)
    ce[: loop.n_p] = loop.C_p_s[: loop.n_p]
    ker = scipy.linalg.null_space(ce[None, :])
    a_R = np.ones(n)
    a_R[loop.r_idx] = loop.a_rho
    N = scipy.linalg.orth(a_R[:, None] * ker) if ker.size else np.zeros((n, 0))
    return ce, a_R, N


def _reset_maps(loop: OrderedLoop, surface, taus_s: np.ndarray):
    """Per ``tau`` (scaled time): ``F = N^T A_R expm(A tau) N``, the surface row
    ``c = C_e expm(A tau) N`` and an orthonormal basis ``W`` of ``ker c``. All ``expm`` at once
    (:func:`cloc_cli.df.expm_grid`)."""
    ce, a_R, N = surface
    E = expm_grid(loop.A_s, np.asarray(taus_s, dtype=float))
    EN = E @ N
    Fs = list(N.T @ (a_R[:, None] * EN))
    cs = list(ce @ EN)
    Ws = [scipy.linalg.null_space(c[None, :]) if N.shape[1] > 1 else np.zeros((1, 0))
          for c in cs]
    return Fs, cs, Ws


def _scalar_reset_factor(loop: OrderedLoop, surface, lo_s: float, hi_s: float,
                         n_grid: int = 4000):
    """``dim S = 1``: from any after-reset state the next reset comes after the first positive
    root ``tau_1`` of ``c(tau) = C_e expm(A tau) N`` (``c(0) = 0``), and the reset-to-reset map is
    the scalar ``F(tau_1)``. Returns ``(|F(tau_1)|, tau_1)`` (scaled time), ``(inf, nan)`` if
    ``c`` has no sign change up to ``hi_s``."""
    from scipy.optimize import brentq

    ce, a_R, N = surface
    taus = np.geomspace(min(lo_s, hi_s) * 1e-4, hi_s, n_grid)
    c = (ce @ expm_grid(loop.A_s, taus) @ N)[:, 0]
    change = np.flatnonzero(np.sign(c[:-1]) * np.sign(c[1:]) < 0)
    if change.size == 0:
        return np.inf, np.nan
    k = change[0]

    def c_at(t):
        return float(ce @ scipy.linalg.expm(loop.A_s * t) @ N[:, 0])

    tau1 = brentq(c_at, taus[k], taus[k + 1], xtol=1e-14 * taus[k + 1])
    F = N[:, 0] @ (a_R * (scipy.linalg.expm(loop.A_s * tau1) @ N[:, 0]))
    return float(abs(F)), float(tau1)


def reset_interval_condition(loop: OrderedLoop, tau_range: tuple[float, float],
                             n_tau: int = 60, tol: float = 1e-3) -> ResetIntervalResult:
    """Smallest per-reset contraction factor ``rho`` of some ``V = z^T Q z`` on ``S``.

    Condition (bisection on ``rho^2``, Clarabel): ``Q >= I`` and
    ``W^T (F^T Q F - rho^2 Q) W <= 0`` for ``tau`` on a log grid of ``tau_range`` (s), where ``W``
    spans the after-reset states that are back on ``e = 0`` after ``tau``. With ``dim S >= 2``
    ``W`` varies continuously with ``tau`` and ``Q`` is re-checked with numpy on a grid twice as
    dense at ``rho^2`` halfway to 1. With ``dim S = 1`` the reset interval is the first positive
    root of ``C_e expm(A tau) N`` and the factor is computed there exactly (it must lie in
    ``tau_range``).
    """
    import cvxpy as cp

    lo_t, hi_t = float(tau_range[0]), float(tau_range[1])
    if not (np.isfinite(lo_t) and np.isfinite(hi_t) and 0 < lo_t < hi_t):
        raise AnalysisError(f"expected a reset-interval range 0 < tau_m < tau_M; found "
                            f"{tau_range}")
    surface = _reset_surface(loop)
    m = surface[2].shape[1]
    if m == 0:
        # every after-reset state is zero: the first reset ends every solution
        return ResetIntervalResult((lo_t, hi_t), 0.0, True, 0.0, n_tau)
    if m == 1:
        rho, tau1 = _scalar_reset_factor(loop, surface, lo_t * loop.omega0, hi_t * loop.omega0)
        tau1 /= loop.omega0
        inside = bool(np.isfinite(tau1) and lo_t <= tau1 <= hi_t)
        return ResetIntervalResult((lo_t, hi_t), rho, bool(inside and rho < 1), rho - 1.0, 1)
    taus = np.geomspace(lo_t, hi_t, n_tau) * loop.omega0
    Fs, _, Ws = _reset_maps(loop, surface, taus)
    Q = cp.Variable((m, m), symmetric=True)
    rho2 = cp.Parameter(nonneg=True)
    cons = [Q - np.eye(m) >> 0]
    for F, W in zip(Fs, Ws, strict=True):
        X = W.T @ (F.T @ Q @ F - rho2 * Q) @ W
        cons.append(-(X + X.T) / 2 >> 0)
    prob = cp.Problem(cp.Minimize(cp.trace(Q)), cons)

    def feasible(r2):
        rho2.value = r2
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)
                prob.solve(solver=cp.CLARABEL)
        except cp.error.SolverError:
            return None
        return np.array(Q.value) if prob.status == cp.OPTIMAL else None

    lo, hi = 0.0, 1.0
    best = feasible(hi)
    if best is None:
        # report how far from a contraction the best bound is
        hi2 = 1.0
        while best is None and hi2 < 1e6:
            hi2 *= 4
            best = feasible(hi2)
        return ResetIntervalResult((lo_t, hi_t), float(np.sqrt(hi2)) if best is not None else
                                   np.inf, False, np.nan, n_tau)
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        sol = feasible(mid)
        if sol is None:
            lo = mid
        else:
            hi, best = mid, sol
    rho2_check = 0.5 * (hi + 1.0)
    Fc, _, Wc = _reset_maps(loop, surface, np.geomspace(lo_t, hi_t, 2 * n_tau) * loop.omega0)
    nQ = np.linalg.norm(best, 2)
    viol = -np.inf
    for F, W in zip(Fc, Wc, strict=True):
        X = W.T @ (F.T @ best @ F - rho2_check * best) @ W
        viol = max(viol, float(np.linalg.eigvalsh((X + X.T) / 2).max() / nQ))
    holds = bool(hi < 1.0 and viol <= 0 and np.linalg.eigvalsh(best).min() > 0)
    return ResetIntervalResult((lo_t, hi_t), float(np.sqrt(hi)), holds, viol, n_tau)


# ----------------------------------------------------------------------------------------------
# the report
# ----------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class StabilityReport:
    """Everything known about one loop, with the verdict.

    Attributes
    ----------
    name : str
    n_states, n_reset : int
    eigenvalues : ndarray of complex
        Base linear closed-loop eigenvalues (rad/s).
    base_margin : float
        ``-max Re eig(A_cl)`` (rad/s).
    hbeta : HbetaResult or None
        None for linear loops.
    frequency : FrequencyCheck or None
    agree : bool or None
        LMI and frequency check give the same H_beta verdict (feasible at ``sigma = 0`` or not);
        None for linear loops.
    margins_agree : bool or None
        Their margins also agree within the bisection tolerance (``2 tol omega0``).
    other : ResetIntervalResult or None
        Run when H_beta does not certify a reset loop and simulations give a reset-interval range.
    simulation : SimulationEvidence
    verdict : str
    """

    name: str
    n_states: int
    n_reset: int
    eigenvalues: np.ndarray
    base_margin: float
    hbeta: HbetaResult | None
    frequency: FrequencyCheck | None
    agree: bool | None
    margins_agree: bool | None
    other: ResetIntervalResult | None
    simulation: SimulationEvidence
    verdict: str
    loop: OrderedLoop = field(repr=False, default=None)

    @property
    def base_linear_stable(self) -> bool:
        return self.base_margin > 0

    def other_method(self) -> str:
        return self.other.method if self.other is not None else ""

    def other_method_result(self) -> str:
        if self.n_reset == 0:
            return "not needed (linear loop)"
        if self.hbeta is not None and self.hbeta.feasible:
            return "not needed (H_beta certified)"
        if self.other is None:
            return "not run (no reset intervals observed)"
        return self.other.describe()


def decide_verdict(n_reset: int, base_margin: float, hbeta: HbetaResult | None,
                   simulation: SimulationEvidence) -> str:
    """Verdict in plain words.

    * no reset states: eigenvalues decide ("certified stable (linear)" or "unstable");
    * a verified H_beta certificate: "certified stable (H_beta)";
    * some simulation grows by more than 1e3 with a negative rate: "unstable";
    * every simulation decays by more than 1e3 with a positive rate:
      "not certified; all simulations decay";
    * otherwise "not certified; simulations inconclusive".

    The reset-interval condition is conditional and never certifies on its own.
    """
    if n_reset == 0:
        return VERDICT_LINEAR if base_margin > 0 else VERDICT_UNSTABLE
    if hbeta is not None and hbeta.feasible:
        return VERDICT_HBETA
    if simulation.any_diverge:
        return VERDICT_UNSTABLE
    if simulation.all_decay:
        return VERDICT_SIM
    return VERDICT_INCONCLUSIVE


def analyse_stability(cl: ClosedLoop, name: str = "loop", seed: int = 0, samples: int = 128,
                      horizon: float | None = None, run_other: bool = True) -> StabilityReport:
    """All checks for one closed loop.

    Parameters
    ----------
    cl : ClosedLoop
    name : str
    seed : int
        Seed of the simulation evidence.
    samples : int
        Number of simulations (half random initial states, half disturbance pulses).
    horizon : float, optional
        Simulation length (s).
    run_other : bool
        Run the reset-interval condition when H_beta does not certify.
    """
    if samples < 2:
        raise AnalysisError(f"expected at least 2 simulation samples; found {samples}")
    loop = order_loop(cl)
    ev = cl.eigenvalues()
    base_margin = cl.stability_margin()
    n_init = samples // 2
    sim = simulate_evidence(cl, n_initial=n_init, n_pulses=samples - n_init, seed=seed,
                            horizon=horizon)
    hb = fc = other = None
    agree = margins_agree = None
    if loop.n_r > 0:
        hb = hbeta_lmi(loop)
        fc = frequency_check(loop)
        lmi_ok = hb.margin > 0
        freq_ok = fc.feasible is True
        agree = bool(lmi_ok == freq_ok)
        margins_agree = bool(abs(hb.margin - fc.margin)
                             <= 2 * _BISECTION_TOL * loop.omega0 * 1.01)
        lo, hi = sim.reset_interval_range
        if run_other and not hb.feasible and np.isfinite(lo) and np.isfinite(hi) and hi > lo > 0:
            other = reset_interval_condition(loop, (0.5 * lo, 1.5 * hi))
    verdict = decide_verdict(loop.n_r, base_margin, hb, sim)
    return StabilityReport(name=name, n_states=cl.n_states, n_reset=loop.n_r, eigenvalues=ev,
                           base_margin=base_margin, hbeta=hb, frequency=fc, agree=agree,
                           margins_agree=margins_agree, other=other, simulation=sim,
                           verdict=verdict, loop=loop)
