"""The exact flow of a closed reset loop with the input's generator in the state.

The loop (:func:`cloc_cli.model.closedloop.close_loop`): ``x' = A x + b r(t)`` between resets,
error ``e = g r(t) + c_e x`` (``b = B_r``, ``g = 1`` for a reference; ``b = B_d``, ``g = 0``
for a plant-input disturbance), reset ``x+ = A_R x`` whenever ``e`` reaches zero. With the
input's generator in the state, ``z = [x; sin k w t; cos k w t; (1)]``, the flow between resets is
exactly ``z(t + s) = expm(M s) z(t)``.

:class:`Flow` uses one eigendecomposition of ``M`` (balanced) per frequency when its
eigenvectors are well conditioned, so that ``e`` on a grid, its zeros, Fourier coefficients and
integrals are closed-form sums; otherwise scipy's ``expm`` and Van Loan's block exponentials.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from ..errors import ParameterError
from ..model.closedloop import ClosedLoop

INPUTS = ("reference", "disturbance")
#: eigenvectors of the balanced augmented matrix better conditioned than this: closed-form flow
EIG_CONDITION_LIMIT = 1e8
#: points evaluated at a time on the closed-form path (memory: CHUNK x N complex)
CHUNK = 2**15
#: grid points per input period an orbit may need (16 per period of the loop's fastest mode,
#: at least ``points_per_period``): beyond, the work per orbit (about 1 us per point and state)
#: is refused up front (:func:`orbit_work`)
MAX_POINTS_PER_PERIOD = 2_000_000
#: the ladder after a reset, in grid steps (the one home of both): a reset's jump excites fast
#: real modes that decay within the first grid step, so ``e`` and ``u`` are probed at
#: ``2^-12 .. 2^-1`` steps (``NEAR_RESET``, peaks and zero scans) and ``e^2`` is integrated on
#: intervals with edges ``0, 2^-12, ..., 1`` step (``GEOMETRIC_EDGES``, then the uniform grid)
NEAR_RESET = 2.0 ** -np.arange(12, 0, -1)
GEOMETRIC_EDGES = 2.0 ** -np.arange(12, -1, -1)
#: a grid step on which every mode turns by at most this (``max |lam| step``) needs no
#: refinement after a reset: ``e^2`` is a sum of exponentials of exponents below ``2 x 0.25``
#: per step there, which the 6 Gauss-Legendre nodes on ``[0, step]`` integrate to ~1e-19
#: relative (their error term ``0.5^12 (6!)^4 / (13 (12!)^3)``), so the first step is one
#: interval (a chattering orbit's short segments: 13 intervals fewer each)
SMOOTH_STEP = 0.25


def _exp(x: np.ndarray) -> np.ndarray:
    """``exp`` of complex exponents with the real part floored at -700: ``e^-700`` is zero
    against every other term, and it spares the slow underflow path of fast modes."""
    return np.exp(np.maximum(x.real, -700.0) + 1j * x.imag)


def _phi1(x: np.ndarray) -> np.ndarray:
    """``(e^x - 1) / x`` (1 at 0), elementwise, complex."""
    small = np.abs(x) < 1e-8
    safe = np.where(small, 1.0, x)
    return np.where(small, 1.0 + x / 2, np.expm1(safe) / safe)


@dataclass(frozen=True)
class FourierInput:
    """A periodic input ``mean + sum_j amplitude_j sin(order_j omega t + phase_j)``.

    Attributes
    ----------
    orders : ndarray of int, shape (J,)
        Harmonic orders ``>= 1`` of the base frequency ``omega``.
    amplitude : ndarray, shape (J,)
        Amplitudes (input units, e.g. m).
    phase : ndarray, shape (J,)
        Phases (rad).
    mean : float
        Constant part.
    """

    orders: np.ndarray
    amplitude: np.ndarray
    phase: np.ndarray
    mean: float = 0.0

    def __post_init__(self):
        orders = np.asarray(self.orders, dtype=int).reshape(-1)
        amp = np.asarray(self.amplitude, dtype=float).reshape(-1)
        phase = np.asarray(self.phase, dtype=float).reshape(-1)
        if orders.size == 0 or orders.shape != amp.shape or orders.shape != phase.shape or \
                np.any(orders < 1) or not (np.all(np.isfinite(amp)) and
                                           np.all(np.isfinite(phase)) and
                                           np.isfinite(self.mean)):
            raise ParameterError("series", "expected matching finite orders (>= 1), amplitudes "
                                 f"and phases; found {orders.size}, {amp.size}, {phase.size}")
        object.__setattr__(self, "orders", orders)
        object.__setattr__(self, "amplitude", amp)
        object.__setattr__(self, "phase", phase)
        object.__setattr__(self, "mean", float(self.mean))

    def __call__(self, t, omega: float) -> np.ndarray:
        """The input at times ``t`` (s) for base frequency ``omega`` (rad/s)."""
        t = np.asarray(t, dtype=float)
        return self.mean + np.sin(np.multiply.outer(t, self.orders * omega) + self.phase) @ \
            self.amplitude


#: the loop's own parts of :class:`Flow` (balancing, the loop block's eigendecomposition, the
#: fastest mode), by loop: they do not depend on the frequency (a grid's orbits share them)
_LOOP_PARTS: dict = {}
_LOOP_PARTS_SIZE = 8
_LOOP_PARTS_LOCK = threading.Lock()  # dask workers run tasks in threads


def _loop_parts(loop: ClosedLoop):
    """``(d, fastest, lamA, VA, VAinv, eig_a)`` of ``loop``: the balancing scales of ``A``, the
    largest oscillation rate of its modes (rad/s) and the eigendecomposition of the balanced
    ``A`` (``eig_a``: finite and better conditioned than :data:`EIG_CONDITION_LIMIT`), computed
    once per loop (the same numbers as computed each time). The cache holds the loop's
    matrices and is checked against them (a new loop with equal matrices shares the entry)."""
    key = id(loop)
    with _LOOP_PARTS_LOCK:
        hit = _LOOP_PARTS.get(key)
    if hit is not None and hit[0] is loop.A and hit[1] is loop.a_r and \
            np.array_equal(hit[2], loop.A):
        return hit[3]
    _, (d, _) = scipy.linalg.matrix_balance(loop.A, permute=False, separate=True)
    fastest = float(np.max(np.abs(np.linalg.eigvals(loop.A).imag), initial=0.0))
    lamA, VA = np.linalg.eig(loop.A * d[None, :] / d[:, None])
    eig_a = bool(np.all(np.isfinite(lamA))) and np.linalg.cond(VA) < EIG_CONDITION_LIMIT
    parts = (d, fastest, lamA, VA, np.linalg.inv(VA) if eig_a else None, eig_a)
    for a in parts:
        if isinstance(a, np.ndarray):
            a.setflags(write=False)  # shared by every Flow of the loop
    with _LOOP_PARTS_LOCK:
        if len(_LOOP_PARTS) >= _LOOP_PARTS_SIZE:
            _LOOP_PARTS.pop(next(iter(_LOOP_PARTS)))
        _LOOP_PARTS[key] = (loop.A, loop.a_r, loop.A.copy(), parts)
    return parts


class Flow:
    """The loop with the input's generator in the state, in balanced coordinates
    ``x = d * x_b``: ``z = [x_b; g]``, ``g = [sin(k_j w t); cos(k_j w t); (1)]``."""

    def __init__(self, loop: ClosedLoop, omega: float, input: str, amplitude: float,
                 series: FourierInput | None = None):
        n = loop.n_states
        d, fastest_loop, lamA, VA, VAinv, eig_a = _loop_parts(loop)
        self.d = d
        self.n = n
        self.omega = float(omega)
        if series is None:
            series = FourierInput([1], [amplitude], [0.0])
        self.series = series
        self.k = series.orders.astype(float)
        J = self.k.size
        self.const = series.mean != 0.0
        G = 2 * J + int(self.const)
        # r = c_r g: sin(x + phi) = cos(phi) sin(x) + sin(phi) cos(x)
        c_r = np.concatenate([series.amplitude * np.cos(series.phase),
                              series.amplitude * np.sin(series.phase),
                              [series.mean] if self.const else []])
        b = loop.B_r if input == "reference" else loop.B_d
        g = 1.0 if input == "reference" else 0.0
        M = np.zeros((n + G, n + G))
        M[:n, :n] = loop.A * d[None, :] / d[:, None]
        M[:n, n:] = np.outer(b / d, c_r)
        idx = np.arange(J)
        M[n + idx, n + J + idx] = self.k * omega
        M[n + J + idx, n + idx] = -self.k * omega
        self.M = M
        self.h = np.concatenate([loop.C_e * d, g * c_r])  # e = h z
        self.hu = np.concatenate([loop.C_u * d, loop.D_c * g * c_r])  # u = hu z
        self.r = np.concatenate([loop.a_r, np.ones(G)])  # reset: z+ = r * z-
        self.reset_any = bool(np.any(loop.a_r != 1.0))
        self.period = 2 * np.pi / omega
        fastest = max(float(np.max(self.k)) * omega, fastest_loop)
        self.max_step = 2 * np.pi / (16 * fastest)
        self.rows = {"e": self.h, "u": self.hu, "de": self.h @ M}  # e, u and e' = h M z
        lam, V = np.linalg.eig(M)
        self.eig = bool(np.all(np.isfinite(lam))) and np.linalg.cond(V) < EIG_CONDITION_LIMIT
        if self.eig:
            self.lam, self.V, self.Vinv = lam, V, np.linalg.inv(V)
            self.rowsV = {key: row @ V for key, row in self.rows.items()}
        self.eig_a = eig_a
        if self.eig_a:
            self.lamA, self.VA, self.VAinv = lamA, VA, VAinv

    def gen_batch(self, t) -> np.ndarray:
        """Generator state at times ``t``: shape ``t.shape + (G,)``."""
        ph = np.multiply.outer(np.asarray(t, dtype=float), self.k * self.omega)
        parts = [np.sin(ph), np.cos(ph)]
        if self.const:
            parts.append(np.ones(ph.shape[:-1] + (1,)))
        return np.concatenate(parts, axis=-1)

    def gen_dot_batch(self, t) -> np.ndarray:
        """Time derivative of :meth:`gen_batch`."""
        kw = self.k * self.omega
        ph = np.multiply.outer(np.asarray(t, dtype=float), kw)
        parts = [kw * np.cos(ph), -kw * np.sin(ph)]
        if self.const:
            parts.append(np.zeros(ph.shape[:-1] + (1,)))
        return np.concatenate(parts, axis=-1)

    def points(self, span: float, points_per_period: int) -> int:
        """Grid intervals for a stretch of length ``span``: at least 16, ``points_per_period``
        per input period, and 16 per period of the loop's fastest oscillatory mode."""
        return max(16, int(np.ceil(points_per_period * span / self.period)),
                   int(np.ceil(span / self.max_step)))

    def points_many(self, spans: np.ndarray, points_per_period: int) -> np.ndarray:
        """:meth:`points` of every span, shape like ``spans`` (int64)."""
        return np.maximum(16, np.maximum(np.ceil(points_per_period * spans / self.period),
                                         np.ceil(spans / self.max_step))).astype(np.int64)

    # -- primitives ------------------------------------------------------------------------
    def expm(self, s: float) -> np.ndarray:
        if self.eig:
            return ((self.V * _exp(self.lam * s)) @ self.Vinv).real
        return scipy.linalg.expm(self.M * s)

    def propagate(self, Z: np.ndarray, spans) -> np.ndarray:
        """``expm(M s_i) z_i`` for rows ``z_i`` of ``Z`` (m, N) and ``spans`` (m,): (m, N).

        O(m N^2) with the eigendecomposition (the generator makes N large for a Fourier
        input; the full matrices would cost O(m N^3))."""
        Z = np.atleast_2d(Z)
        spans = np.broadcast_to(np.asarray(spans, dtype=float), (Z.shape[0],))
        if self.eig:
            W = (Z @ self.Vinv.T) * _exp(np.multiply.outer(spans, self.lam))
            return (W @ self.V.T).real
        return np.array([scipy.linalg.expm(self.M * s) @ z for s, z in zip(spans, Z,
                                                                           strict=True)])

    def expm_x_batch(self, spans: np.ndarray) -> np.ndarray:
        """The loop-state block ``expm(A s)`` (balanced) for every span: shape (m, n, n)."""
        if self.eig_a:
            return np.einsum("ij,mj,jk->mik", self.VA, _exp(np.multiply.outer(spans, self.lamA)),
                             self.VAinv).real
        n = self.n
        return np.array([scipy.linalg.expm(self.M[:n, :n] * s) for s in spans])

    def z(self, x: np.ndarray, t: float) -> np.ndarray:
        return np.concatenate([x, self.gen_batch(t)])

    def signal(self, z: np.ndarray, s: np.ndarray, which: str = "e") -> np.ndarray:
        """``e`` (``which="e"``), ``u`` or ``e'`` (``"de"``) at offsets ``s`` (s) along the
        flow from ``z``, shape like ``s``."""
        s = np.asarray(s, dtype=float)
        if self.eig:
            coef = self.rowsV[which] * (self.Vinv @ z)
            flat = s.ravel()
            out = np.empty(flat.size)
            for a in range(0, flat.size, CHUNK):  # bounded memory: (CHUNK, N) at a time
                out[a:a + CHUNK] = (_exp(np.multiply.outer(flat[a:a + CHUNK], self.lam))
                                    @ coef).real
            return out.reshape(s.shape)
        vec = self.rows[which]
        return np.array([vec @ (scipy.linalg.expm(self.M * si) @ z) for si in s.ravel()]
                        ).reshape(s.shape)

    def signals(self, z: np.ndarray, s: np.ndarray, which=("e", "de")) -> list:
        """Several signals at offsets ``s`` from one evaluation of the exponentials."""
        s = np.asarray(s, dtype=float)
        if not self.eig or s.size > CHUNK:
            return [self.signal(z, s, w) for w in which]
        ex = _exp(np.multiply.outer(s, self.lam))
        c = self.Vinv @ z
        return [(ex @ (self.rowsV[w] * c)).real for w in which]

    def along(self, z: np.ndarray, which: str = "e"):
        """The scalar function ``s -> e(s)`` (or ``u``, ``e'``) along the flow from ``z``."""
        if self.eig:
            coef = self.rowsV[which] * (self.Vinv @ z)
            lam = self.lam
            return lambda s: float((_exp(lam * s) @ coef).real)
        vec = self.rows[which]
        return lambda s: float(vec @ (scipy.linalg.expm(self.M * s) @ z))

    def grid(self, z: np.ndarray, span: float, count: int, which: str = "e") -> np.ndarray:
        """The signal at ``j span / count``, ``j = 0..count``, shape (count + 1,)."""
        if self.eig:
            return self.signal(z, span * np.arange(count + 1) / count, which)
        vec = self.rows[which]
        out = np.empty(count + 1)
        step = scipy.linalg.expm(self.M * (span / count))
        zz = z.copy()
        for j in range(count + 1):  # fallback path (ill-conditioned eigenvectors)
            out[j] = vec @ zz
            zz = step @ zz
        return out

    def integrals(self, z: np.ndarray, t0: float, span: float, harmonics: np.ndarray):
        """Fourier integrals ``int e e^{-j n w t}``, the same for ``u``, and ``int e^2``."""
        w = self.omega
        if self.eig:
            c = self.Vinv @ z
            a_e, a_u = self.rowsV["e"] * c, self.rowsV["u"] * c
            x = np.subtract.outer(self.lam, 1j * harmonics * w) * span  # (N, H)
            base = span * _phi1(x) * np.exp(-1j * harmonics * w * t0)[None, :]
            fe, fu = a_e @ base, a_u @ base
            energy = (a_e @ (span * _phi1(np.add.outer(self.lam, self.lam) * span)) @ a_e).real
            return fe, fu, float(energy)
        N = z.size
        fe = np.zeros(harmonics.size, dtype=complex)
        fu = np.zeros(harmonics.size, dtype=complex)
        for j, nh in enumerate(harmonics):
            big = np.zeros((N + 1, N + 1), dtype=complex)
            big[:N, :N] = (self.M - 1j * nh * w * np.eye(N)) * span
            big[:N, N] = z * span
            integral = scipy.linalg.expm(big)[:N, N] * np.exp(-1j * nh * w * t0)
            fe[j], fu[j] = self.h @ integral, self.hu @ integral
        big = np.zeros((2 * N, 2 * N))
        big[:N, :N] = -self.M * span
        big[:N, N:] = np.outer(z, z) * span
        big[N:, N:] = self.M.T * span
        Eb = scipy.linalg.expm(big)
        return fe, fu, float(self.h @ (Eb[N:, N:].T @ Eb[:N, N:]) @ self.h)




def fastest_rate(loop: ClosedLoop) -> float:
    """Largest oscillation rate (rad/s) of the base linear closed loop's modes."""
    return float(np.max(np.abs(np.linalg.eigvals(loop.A).imag), initial=0.0))


def orbit_points(loop: ClosedLoop, omega, points_per_period: int = 1024) -> np.ndarray:
    """Grid points per input period of the exact path at each ``omega`` (rad/s): what
    :meth:`Flow.points` gives for one period (16 per period of the fastest mode)."""
    omega = np.asarray(omega, dtype=float)
    fastest = np.maximum(fastest_rate(loop), omega)
    return np.maximum(max(16, int(points_per_period)), np.ceil(16 * fastest / omega))


def check_orbit_work(loop: ClosedLoop, omega, points_per_period: int = 1024,
                     name: str = "omega", scale: float = 1.0, unit: str = "rad/s") -> None:
    """Refuse, before any work, frequencies at which one orbit needs more than
    :data:`MAX_POINTS_PER_PERIOD` grid points (memory and time grow as ``1 / omega``).

    ``scale`` and ``unit`` express the frequencies of the message (``1 / 2 pi``, ``"Hz"``)."""
    omega = np.atleast_1d(np.asarray(omega, dtype=float))
    pts = orbit_points(loop, omega, points_per_period)
    bad = np.flatnonzero(pts > MAX_POINTS_PER_PERIOD)
    if bad.size:
        i = bad[np.argmin(omega[bad])]
        lowest = 16 * fastest_rate(loop) / MAX_POINTS_PER_PERIOD
        seconds = pts[i] * loop.n_states * 1e-6
        raise ParameterError(name, f"expected frequencies at which one exact orbit needs at "
                             f"most {MAX_POINTS_PER_PERIOD:.0e} grid points per period (16 per "
                             f"period of the loop's fastest mode, "
                             f"{fastest_rate(loop) * scale:.4g} {unit}), i.e. at least "
                             f"{lowest * scale:.3g} {unit}; found {omega[i] * scale:.3g} "
                             f"{unit}: {pts[i]:.3g} points per period (about {seconds:.3g} s "
                             "per orbit): raise the frequency or use the HOSISF alone "
                             "(method hosisf)")
