"""The one model of a controller: a state-space reset system ``(A, B, C, D, A_R)``.

Conventions (see REFERENCE.md): ``xdot = A x + B e`` while ``e != 0``; ``x(t+) = A_R x`` at zero
crossings of the input ``e``; ``y = C x + D e``. ``A_R`` is diagonal and stored as the vector
``a_r`` of its diagonal: ``gamma_i`` on reset states, ``1`` elsewhere. SISO only.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, field

import numpy as np

from ..errors import SpecError


@dataclass(frozen=True, repr=False)
class ResetSystem:
    """A SISO reset system with diagonal reset matrix.

    Attributes
    ----------
    A : ndarray, shape (n, n)
        State matrix (rad/s).
    B : ndarray, shape (n,)
        Input vector.
    C : ndarray, shape (n,)
        Output vector.
    D : float
        Feed-through.
    a_r : ndarray, shape (n,)
        Diagonal of the reset matrix ``A_R``; 1 on states that are not reset.
    state_names : tuple of str
        One label per state, e.g. ``("cloc.reset[0]", "pi")``; used in reports.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: float
    a_r: np.ndarray
    state_names: tuple[str, ...] = field(default=())

    def __post_init__(self):
        A = np.atleast_2d(np.asarray(self.A, dtype=float))
        n = A.shape[0] if A.size else 0
        A = A.reshape(n, n)
        B = np.asarray(self.B, dtype=float).reshape(-1)
        C = np.asarray(self.C, dtype=float).reshape(-1)
        a_r = np.asarray(self.a_r, dtype=float).reshape(-1)
        D = float(np.asarray(self.D, dtype=float).reshape(-1)[0]) if np.size(self.D) else 0.0
        if A.shape != (n, n) or B.shape != (n,) or C.shape != (n,) or a_r.shape != (n,):
            raise SpecError(
                f"inconsistent shapes: expected A (n x n), B (n), C (n), a_rho (n); "
                f"found A {A.shape}, B {B.shape}, C {C.shape}, a_rho {a_r.shape}"
            )
        if not (np.all(np.isfinite(A)) and np.all(np.isfinite(B)) and np.all(np.isfinite(C))):
            raise SpecError("expected finite matrices; found NaN or inf")
        if np.any(a_r < -1) or np.any(a_r > 1) or not np.all(np.isfinite(a_r)):
            raise SpecError(f"expected reset factors in [-1, 1]; found {a_r.tolist()}")
        names = tuple(self.state_names) or tuple(f"x{i}" for i in range(n))
        if len(names) != n:
            raise SpecError(f"expected {n} state names; found {len(names)}")
        for k, v in (("A", A), ("B", B), ("C", C), ("a_r", a_r)):
            v.setflags(write=False)
            object.__setattr__(self, k, v)
        object.__setattr__(self, "D", D)
        object.__setattr__(self, "state_names", names)

    def __repr__(self) -> str:
        reset = [f"{n}: {g:g}" for n, g, r in zip(self.state_names, self.a_r, self.reset_mask,
                                                  strict=True) if r]
        shown = ", ".join(reset[:4]) + (", ..." if len(reset) > 4 else "")
        resets = f"{len(reset)} reset ({shown})" if reset else "linear"
        return f"ResetSystem({self.n_states} states, {resets}, D={self.D:.6g})"

    @property
    def n_states(self) -> int:
        return self.A.shape[0]

    @property
    def reset_mask(self) -> np.ndarray:
        """Boolean mask of states that are reset (``a_r != 1``), shape (n,)."""
        return self.a_r != 1.0

    @property
    def is_linear(self) -> bool:
        """True when no state is reset (``A_R = I``)."""
        return not bool(np.any(self.reset_mask))

    def base_linear(self):
        """The base linear system (reset ignored) as a python-control ``StateSpace`` (imports
        python-control: its object goes out)."""
        import control

        n = self.n_states
        if n == 0:
            return control.ss([], [], [], [[self.D]])
        return control.ss(self.A, self.B.reshape(n, 1), self.C.reshape(1, n), [[self.D]])

    def scaled(self, gain: float) -> ResetSystem:
        """The same system with its output multiplied by ``gain`` (reset instants unchanged)."""
        return ResetSystem(self.A, self.B, gain * self.C, gain * self.D, self.a_r, self.state_names)

    def with_a_r(self, a_r) -> ResetSystem:
        """The same base linear system with another reset diagonal."""
        return ResetSystem(self.A, self.B, self.C, self.D, a_r, self.state_names)

    def frequency_response(self, omega) -> np.ndarray:
        """Frequency response of the base linear system, shape like ``omega`` (rad/s)."""
        omega = np.asarray(omega, dtype=float)
        n = self.n_states
        if n == 0:
            return np.full(omega.shape, self.D, dtype=complex)
        s = 1j * omega.reshape(-1, 1, 1)
        M = s * np.eye(n) - self.A
        x = np.linalg.solve(M, np.broadcast_to(self.B.reshape(n, 1), M.shape[:-1] + (1,)))
        return (x[..., 0] @ self.C + self.D).reshape(omega.shape)


def series(*systems: ResetSystem) -> ResetSystem:
    """Connect systems in series, in signal order: ``e -> systems[0] -> systems[1] -> ... -> y``.

    The compiled system resets at zero crossings of its own input ``e`` (the controller input),
    which is the reset condition of every controller in the paper.
    """
    if not systems:
        return ResetSystem(np.zeros((0, 0)), [], [], 1.0, [])
    out = systems[0]
    for nxt in systems[1:]:
        n1, n2 = out.n_states, nxt.n_states
        A = np.zeros((n1 + n2, n1 + n2))
        A[:n1, :n1] = out.A
        A[n1:, :n1] = np.outer(nxt.B, out.C)
        A[n1:, n1:] = nxt.A
        B = np.concatenate([out.B, nxt.B * out.D])
        C = np.concatenate([nxt.D * out.C, nxt.C])
        D = nxt.D * out.D
        out = ResetSystem(
            A, B, C, D, np.concatenate([out.a_r, nxt.a_r]), out.state_names + nxt.state_names
        )
    return out


def is_control(obj, *kinds: str) -> bool:
    """True when ``obj`` is a python-control object of one of ``kinds`` (class names, e.g.
    ``"TransferFunction"``). Never imports python-control: an object of its types can only exist
    once it is imported, so the model layer needs it only where its objects come in or go out."""
    control = sys.modules.get("control")
    return control is not None and isinstance(obj, tuple(getattr(control, k) for k in kinds))


def from_linear(sys, name: str = "linear") -> ResetSystem:
    """Convert a python-control ``TransferFunction``/``StateSpace`` (SISO, proper) to a
    non-resetting :class:`ResetSystem`."""
    if isinstance(sys, ResetSystem):
        return sys
    if is_control(sys, "TransferFunction"):
        num = np.atleast_1d(np.squeeze(sys.num[0][0]))
        den = np.atleast_1d(np.squeeze(sys.den[0][0]))
        return linear_from_tf(num, den, name)
    if is_control(sys, "StateSpace"):
        if sys.ninputs != 1 or sys.noutputs != 1:
            raise SpecError(f"expected a SISO system; found {sys.ninputs} inputs, "
                            f"{sys.noutputs} outputs")
        if not sys.isctime(strict=False):
            raise SpecError("expected a continuous-time system; found a discrete-time one")
        n = sys.nstates
        return ResetSystem(np.asarray(sys.A), np.asarray(sys.B).reshape(n),
                           np.asarray(sys.C).reshape(n), float(np.asarray(sys.D).reshape(-1)[0]),
                           np.ones(n), tuple(f"{name}[{i}]" for i in range(n)))
    raise SpecError(f"expected a python-control TransferFunction or StateSpace; "
                    f"found {type(sys).__name__}")


def linear_from_tf(num, den, name: str = "tf") -> ResetSystem:
    """Observable-form realisation of ``num(s)/den(s)`` (coefficients, highest power first).

    Raises
    ------
    SpecError
        If the transfer function is improper or the denominator is zero.
    """
    num = np.trim_zeros(np.atleast_1d(np.asarray(num, dtype=float)), "f")
    den = np.trim_zeros(np.atleast_1d(np.asarray(den, dtype=float)), "f")
    if den.size == 0:
        raise SpecError("expected a non-zero denominator; found all zeros")
    if num.size == 0:
        num = np.zeros(1)
    if num.size > den.size:
        raise SpecError(
            f"expected a proper transfer function (numerator degree <= denominator degree); "
            f"found degrees {num.size - 1} > {den.size - 1}"
        )
    num = num / den[0]
    den = den / den[0]
    n = den.size - 1
    num = np.concatenate([np.zeros(n + 1 - num.size), num])
    d = num[0]
    if n == 0:
        return ResetSystem(np.zeros((0, 0)), [], [], d, [])
    # observable canonical form: y = x_n ... (scipy-free, exact for low orders)
    r = num[1:] - d * den[1:]
    A = np.zeros((n, n))
    A[:, -1] = -den[1:][::-1]
    A[1:, :-1] = np.eye(n - 1)
    B = r[::-1]
    C = np.zeros(n)
    C[-1] = 1.0
    return ResetSystem(A, B, C, d, np.ones(n), tuple(f"{name}[{i}]" for i in range(n)))
