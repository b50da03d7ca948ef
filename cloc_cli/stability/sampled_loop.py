"""The sampled closed loop of a reset controller, exactly as ``cloc simulate`` runs it (``r = 0``,
no quantisation, noise or saturation): ``x[k+1] = Phi x[k]`` between resets, ``x <- J x`` at a
reset, ``e = c x`` (:mod:`cloc_cli.stability.sampled` for the certificate built on it)."""

from __future__ import annotations

import dataclasses
import warnings
from dataclasses import dataclass

import numpy as np
import scipy.linalg

# ----------------------------------------------------------------------------------------------
# the loop
# ----------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class SampledLoop:
    """The sampled closed loop with ``r = 0`` between and at resets.

    Attributes
    ----------
    Phi : ndarray, shape (n, n)
        One sample of the base linear loop, state ``[x_p; x_c]`` plus the past commands a
        (whole or fractional) command delay needs (:meth:`DiscreteLoop.base_linear_matrix`).
    J : ndarray, shape (n, n)
        Reset at a sample (identity on ``x_p`` and ``u_prev``).
    c : ndarray, shape (n,)
        Error row, ``e = c x`` (m per state unit).
    b_d : ndarray, shape (n,)
        One sample of a disturbance held on the plant input (for pulse initial states).
    sample_time : float
        (s)
    discretisation : str
        ``"tustin"`` or ``"zoh"`` (controller).
    delay : float
        Command delay (samples).
    n_plant, n_controller : int
    has_reset : bool
    k_u : ndarray, shape (n,), or None
        Command row: the controller's command at a sample is ``u = k_u x`` with ``x`` the state
        after that sample's reset (V per state unit).
    b_u : ndarray, shape (n,), or None
        Where the *applied* command enters: ``Phi = Phi_0 + outer(b_u, k_u)``, so with a
        command limit one sample is ``x+ = Phi x - b_u (u - sat(u))`` (the applied command is
        what the plant and the command history see, :func:`cloc_cli.simulation.loop.
        reference_step`).
    u_limits : (float, float) or None
        The experiment's command limits (command unit), for the regional certificate
        (:mod:`cloc_cli.stability.regional`); the sampled certificate itself ignores them.
    command_unit, output_unit : str
        The plant's input and output units (:attr:`cloc_cli.model.plant.Plant.input_unit`,
        ``output_unit``): what the report says the command limit and the error are in.
    """

    Phi: np.ndarray
    J: np.ndarray
    c: np.ndarray
    b_d: np.ndarray
    sample_time: float
    discretisation: str
    delay: float
    n_plant: int
    n_controller: int
    has_reset: bool
    k_u: np.ndarray | None = None
    b_u: np.ndarray | None = None
    u_limits: tuple | None = None
    command_unit: str = "command"
    output_unit: str = "m"

    @property
    def output_scale(self) -> float:
        """Metres per ``output_unit`` (:attr:`cloc_cli.model.plant.Plant.output_scale`)."""
        from ..model.plant import OUTPUT_UNITS

        return OUTPUT_UNITS[self.output_unit]

    @property
    def n(self) -> int:
        return self.Phi.shape[0]

    @classmethod
    def from_discrete(cls, dl, discretisation: str, delay: float | None = None) -> SampledLoop:
        """From a :class:`cloc_cli.simulation.discrete.DiscreteLoop` (the simulation's own
        matrices); ``delay`` (samples) as requested, default the loop's whole delay."""
        Phi = np.asarray(dl.base_linear_matrix(), dtype=float)
        n_p, n_c = dl.c_p.size, dl.c_c.size
        n = Phi.shape[0]
        J = np.eye(n)
        if dl.has_reset:
            # x_c <- R x_c + r_e e with e = -c_p x_p (r = 0, no quantisation or noise)
            J[n_p:n_p + n_c, n_p:n_p + n_c] = dl.reset_matrix
            J[n_p:n_p + n_c, :n_p] = -np.outer(dl.reset_e, dl.c_p)
        c = np.zeros(n)
        c[:n_p] = -dl.c_p
        b_d = np.zeros(n)
        b_d[:n_p] = dl.gam_p
        # the command row and where the applied command enters (DiscreteLoop.base_linear_matrix)
        k_u = np.zeros(n)
        k_u[:n_p] = -dl.d_c * dl.c_p
        k_u[n_p:n_p + n_c] = dl.c_c
        b_u = np.zeros(n)
        if dl.delay == 0:
            b_u[:n_p] = dl.gam_p
        if dl.history:
            b_u[n_p + n_c] = 1.0
        return cls(Phi, J, c, b_d, float(dl.sample_time), str(discretisation),
                   float(dl.delay if delay is None else delay),
                   int(n_p), int(n_c), bool(dl.has_reset), k_u, b_u)

    def transformed(self, T: np.ndarray) -> SampledLoop:
        """The same loop in coordinates ``z = T x``."""
        Ti = np.linalg.inv(T)
        return dataclasses.replace(self, Phi=T @ self.Phi @ Ti, J=T @ self.J @ Ti,
                                   c=self.c @ Ti, b_d=T @ self.b_d,
                                   k_u=None if self.k_u is None else self.k_u @ Ti,
                                   b_u=None if self.b_u is None else T @ self.b_u)


def sampled_loop(plant, controller, sample_time: float, delay: float = 0,
                 discretisation: str = "tustin", u_limits: tuple | None = None) -> SampledLoop:
    """The loop ``cloc simulate`` runs (:func:`cloc_cli.simulation.discrete.discretise_loop`).

    Parameters
    ----------
    plant : Plant
        Model plant (SI output).
    controller : ResetSystem
        Compiled controller.
    sample_time : float
        (s)
    delay : float
        Command delay (samples, whole or fractional, as the experiment spec's
        ``computation_delay_samples``).
    discretisation : {"tustin", "zoh"}
    u_limits : (float, float), optional
        Command limits (in the plant's input unit) of the experiment, kept for the regional
        certificate.
    """
    from ..simulation.discrete import discretise_loop

    dl = discretise_loop(plant, controller, sample_time, delay=delay, method=discretisation)
    loop = dataclasses.replace(SampledLoop.from_discrete(dl, discretisation, delay),
                               command_unit=plant.input_unit, output_unit=plant.output_unit)
    if u_limits is not None:
        loop = dataclasses.replace(loop, u_limits=(float(u_limits[0]), float(u_limits[1])))
    return loop


def lyapunov_scaling(Phi: np.ndarray, J: np.ndarray | None = None) -> np.ndarray:
    """``T`` with ``z = T x``: diagonal balancing, then ``T = chol(X)'`` with
    ``X = A' X A + I``, ``A = Phi_b / (1.01 rho(Phi))`` (REFERENCE.md, numerical notes).

    With the reset map ``J`` the diagonal balances ``|Phi| + |J|`` together (scipy's
    ``matrix_balance``): balancing ``Phi`` alone leaves ``||J|| = 42``, ``cond(J) = 1.8e4`` on
    CLOC-PI 1 at 10 kHz, where a certificate needs ``cond(P)`` of 5e7-2e8; balanced together,
    ``||J|| = 7.1``, ``cond(J) = 350`` (issue 21)."""
    n = Phi.shape[0]
    B = Phi if J is None else np.abs(Phi) + np.abs(J)
    _, (d, _) = scipy.linalg.matrix_balance(B, permute=False, separate=True)
    Pb = Phi * d[None, :] / d[:, None]
    rho = float(np.max(np.abs(np.linalg.eigvals(Pb))))
    A = Pb / (1.01 * max(rho, 1e-300))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", scipy.linalg.LinAlgWarning)
        X = scipy.linalg.solve_discrete_lyapunov(A.T, np.eye(n))
    X = (X + X.T) / 2
    L = np.linalg.cholesky(X)
    return L.T / d[None, :]


#: above this ``cond(J)`` in the balanced Lyapunov coordinates, :func:`certificate_scaling`
#: switches to :func:`joint_scaling`: measured on the voice-coil CgLp-PID (``cond(J) = 7.3e4``
#: -> 16.7; feasibility solve 29 Clarabel iterations against 52, verified margin 3.0e-6 against
#: 4.4e-9, run side by side); every paper loop on the exact model is below 400 and keeps its
#: coordinates (issue 21)
JOINT_SCALING_COND = 1e4


def joint_scaling(Phi: np.ndarray, J: np.ndarray, target: float = 0.9) -> np.ndarray:
    """``T`` with ``z = T x`` in which the flow and the reset are both well scaled: diagonal
    balancing of ``|Phi| + |J|``, then ``T = chol(X)'`` with
    ``X = I + (A' X A + (J_b A)' X (J_b A)) / (2 s)``, ``A = Phi_b``, ``s`` chosen so that the
    spectral radius of the operator is ``target`` (a joint Stein equation, solved as an
    ``n^2`` linear system). Then ``||A||_X^2 <= 2 s`` and ``||J_b A||_X^2 <= 2 s`` together."""
    n = Phi.shape[0]
    _, (d, _) = scipy.linalg.matrix_balance(np.abs(Phi) + np.abs(J), permute=False,
                                             separate=True)
    A = Phi * d[None, :] / d[:, None]
    JA = (J * d[None, :] / d[:, None]) @ A
    K = 0.5 * (np.kron(A.T, A.T) + np.kron(JA.T, JA.T))
    r = float(np.max(np.abs(np.linalg.eigvals(K))))
    X = np.linalg.solve(np.eye(n * n) - K * (target / max(r, 1e-300)),
                        np.eye(n).ravel()).reshape(n, n)
    L = np.linalg.cholesky((X + X.T) / 2)
    return L.T / d[None, :]


def certificate_scaling(Phi: np.ndarray, J: np.ndarray) -> np.ndarray:
    """The coordinates of the sampled certificate: :func:`lyapunov_scaling`, or
    :func:`joint_scaling` where that leaves ``cond(J)`` above :data:`JOINT_SCALING_COND` and
    the joint one is better conditioned."""
    T = lyapunov_scaling(Phi, J)
    cond = np.linalg.cond(T @ J @ np.linalg.inv(T))
    if cond <= JOINT_SCALING_COND:
        return T
    T2 = joint_scaling(Phi, J)
    return T2 if np.linalg.cond(T2 @ J @ np.linalg.inv(T2)) < cond else T


def spectral_radius_reset_maps(loop: SampledLoop, n_max: int) -> np.ndarray:
    """``rho(J Phi^j)`` for ``j = 1..n_max`` (shape (n_max,)): a reset-interval condition that must
    hold for every interval sequence in a range (Banos et al. 2011, sampled) needs
    ``rho(J Phi^j) < 1`` for every ``j`` in the range (constant sequences)."""
    out = np.empty(n_max)
    M = np.eye(loop.n)
    for j in range(n_max):
        M = loop.Phi @ M
        out[j] = np.max(np.abs(np.linalg.eigvals(loop.J @ M)))
    return out
