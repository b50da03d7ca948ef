"""Fourth-order (snap-limited) point-to-point trajectories and scan references.

After Lambrechts, Boerlage and Steinbuch (2005), "Trajectory planning and feedforward design for
electromechanical motion systems", Control Engineering Practice 13: a rest-to-rest move over a
distance ``h`` whose snap (4th derivative) is piecewise constant in ``{-S, 0, +S}`` over 15
segments with durations

``t_s, t_j, t_s, t_a, t_s, t_j, t_s, t_v, t_s, t_j, t_s, t_a, t_s, t_j, t_s``

(snap, constant-jerk, constant-acceleration and constant-velocity phases). With these times the
peak jerk is ``J = S t_s``, the peak acceleration ``A = J (t_s + t_j)``, the peak velocity
``V = A (2 t_s + t_j + t_a)``, the distance ``h = V (4 t_s + 2 t_j + t_a + t_v)`` and the
duration ``T = 8 t_s + 4 t_j + 2 t_a + t_v``.

* :func:`profile_from_bounds` is Lambrechts' time-optimal algorithm (continuous time): the
  largest ``t_s``, then ``t_j``, ``t_a``, ``t_v`` allowed by the bounds ``(v, a, j, s)`` and ``h``.
* :func:`solve_bounds` is the inverse problem used for the paper's references: the bounds for
  which one scan takes a requested time, for a fixed profile *shape* (relative segment durations
  ``t_s : t_j : t_a : t_v``). Time scaling makes this exact: scaling time by ``lam`` scales every
  duration by ``lam`` and the bounds by ``lam^-1 .. lam^-4``, so fixing the shape leaves one
  unknown (the time unit), solved in closed form.
* :func:`scan_reference` composes moves into a back-and-forth scan with dwells.

Units are SI (metres, seconds) throughout.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import SpecError

# snap sign of each of the 15 segments of a positive move, and which duration it has
_SEG_KIND = ("s", "j", "s", "a", "s", "j", "s", "v", "s", "j", "s", "a", "s", "j", "s")
_SEG_SNAP = (1, 0, -1, 0, -1, 0, 1, 0, -1, 0, 1, 0, 1, 0, -1)


@dataclass(frozen=True)
class Bounds:
    """Bounds of a fourth-order move (absolute values, SI).

    Attributes
    ----------
    velocity : float  (m/s)
    acceleration : float  (m/s^2)
    jerk : float  (m/s^3)
    snap : float  (m/s^4)
    """

    velocity: float
    acceleration: float
    jerk: float
    snap: float

    def as_tuple(self) -> tuple[float, float, float, float]:
        return (self.velocity, self.acceleration, self.jerk, self.snap)


@dataclass(frozen=True)
class Profile:
    """Segment durations of one rest-to-rest fourth-order move.

    Attributes
    ----------
    distance : float
        Signed move length ``h`` (m).
    t_s, t_j, t_a, t_v : float
        Durations of the snap, constant-jerk, constant-acceleration and constant-velocity
        segments (s).
    snap : float
        Snap magnitude ``S`` (m/s^4) that makes the move cover exactly ``|h|``.
    """

    distance: float
    t_s: float
    t_j: float
    t_a: float
    t_v: float
    snap: float

    @property
    def duration(self) -> float:
        """Move time ``8 t_s + 4 t_j + 2 t_a + t_v`` (s)."""
        return 8 * self.t_s + 4 * self.t_j + 2 * self.t_a + self.t_v

    @property
    def peaks(self) -> Bounds:
        """Peak |velocity|, |acceleration|, |jerk|, |snap| reached by the move."""
        jerk = self.snap * self.t_s
        acc = jerk * (self.t_s + self.t_j)
        vel = acc * (2 * self.t_s + self.t_j + self.t_a)
        return Bounds(vel, acc, jerk, self.snap)

    def segments(self) -> tuple[np.ndarray, np.ndarray]:
        """Durations (15,) and signed snap values (15,) of the segments (zero-length kept)."""
        dur = {"s": self.t_s, "j": self.t_j, "a": self.t_a, "v": self.t_v}
        sign = 1.0 if self.distance >= 0 else -1.0
        durations = np.array([dur[k] for k in _SEG_KIND])
        snaps = sign * self.snap * np.array(_SEG_SNAP, dtype=float)
        return durations, snaps


def _check_positive(name: str, value: float) -> float:
    value = float(value)
    if not (math.isfinite(value) and value > 0):
        raise SpecError(f"expected a positive finite {name}; found {value!r}")
    return value


def profile_from_bounds(distance: float, bounds: Bounds) -> Profile:
    """Time-optimal fourth-order move for ``bounds`` (Lambrechts et al. 2005, Sect. 4).

    Parameters
    ----------
    distance : float
        Signed move length (m), non-zero.
    bounds : Bounds
        Velocity, acceleration, jerk and snap bounds (all positive).

    Returns
    -------
    Profile
        Durations chosen in the order ``t_s``, ``t_j``, ``t_a``, ``t_v``, each the largest the
        remaining bounds allow; the peaks of the result never exceed ``bounds``.
    """
    h = abs(float(distance))
    if not (math.isfinite(h) and h > 0):
        raise SpecError(f"expected a non-zero finite move distance; found {distance!r}")
    v, a, j, s = (_check_positive(n, x) for n, x in
                  zip(("velocity bound", "acceleration bound", "jerk bound", "snap bound"),
                      bounds.as_tuple(), strict=True))
    # t_s: jerk bound, or (with t_j = t_a = t_v = 0) acceleration, velocity, distance bounds
    t_s = min(j / s, math.sqrt(a / s), (v / (2 * s)) ** (1 / 3), (h / (8 * s)) ** 0.25)
    jerk = s * t_s
    # t_j: A = J (t_s + t_j) <= a;  V = J (t_s + t_j)(2 t_s + t_j) <= v;
    #      h = 2 J (t_s + t_j)(2 t_s + t_j)^2 (with t_a = t_v = 0)
    tj_a = a / jerk - t_s
    tj_v = (-3 * t_s + math.sqrt(t_s**2 + 4 * v / jerk)) / 2
    tj_h = _cubic_tj(h, jerk, t_s)
    t_j = max(0.0, min(tj_a, tj_v, tj_h))
    acc = jerk * (t_s + t_j)
    tau = 2 * t_s + t_j
    # t_a: V = A (tau + t_a) <= v;  h = A (tau + t_a)(2 tau + t_a) (with t_v = 0)
    ta_v = v / acc - tau
    ta_h = (-3 * tau + math.sqrt(tau**2 + 4 * h / acc)) / 2
    t_a = max(0.0, min(ta_v, ta_h))
    vel = acc * (tau + t_a)
    t_v = max(0.0, h / vel - (2 * tau + t_a))
    # snap that covers h exactly with these durations (absorbs rounding)
    unit_h = _distance_per_snap(t_s, t_j, t_a, t_v)
    return Profile(float(distance), t_s, t_j, t_a, t_v, h / unit_h)


def _distance_per_snap(t_s: float, t_j: float, t_a: float, t_v: float) -> float:
    """Distance covered per unit snap with the given durations (m per m/s^4)."""
    tau = 2 * t_s + t_j
    return t_s * (t_s + t_j) * (tau + t_a) * (2 * tau + t_a + t_v)


def _cubic_tj(h: float, jerk: float, t_s: float) -> float:
    """Largest ``t_j >= 0`` with ``2 J (t_s + t_j)(2 t_s + t_j)^2 <= h`` (monotone in t_j)."""
    # (t_s + x)(2 t_s + x)^2 = x^3 + 5 t_s x^2 + 8 t_s^2 x + 4 t_s^3
    roots = np.roots([1.0, 5 * t_s, 8 * t_s**2, 4 * t_s**3 - h / (2 * jerk)])
    real = roots[np.abs(roots.imag) <= 1e-9 * max(1.0, np.abs(roots).max())].real
    return float(real.max()) if real.size else 0.0


def solve_bounds(distance: float, scan_time: float, shape=(1.0, 1.0, 2.0, 16.0)) -> Bounds:
    """Bounds for which one move over ``distance`` takes ``scan_time``.

    Parameters
    ----------
    distance : float
        Move length (m), non-zero.
    scan_time : float
        Requested duration of the move (s).
    shape : sequence of 4 floats
        Relative durations ``t_s : t_j : t_a : t_v`` (``t_s > 0``, others ``>= 0``). The
        default ``1 : 1 : 2 : 16`` spends half the scan at constant velocity.

    Returns
    -------
    Bounds
        The peaks of the move with these durations. By the time-scaling property the problem
        has one unknown (the time unit ``T / (8 r_s + 4 r_j + 2 r_a + r_v)``), found exactly;
        :func:`profile_from_bounds` of the result gives back the same durations.
    """
    h = abs(float(distance))
    scan_time = _check_positive("scan time", scan_time)
    if not (math.isfinite(h) and h > 0):
        raise SpecError(f"expected a non-zero finite move distance; found {distance!r}")
    shape = np.asarray(shape, dtype=float).reshape(-1)
    if shape.size != 4 or not np.all(np.isfinite(shape)) or shape[0] <= 0 or np.any(shape < 0):
        raise SpecError(f"expected shape [t_s, t_j, t_a, t_v] with t_s > 0 and the others >= 0; "
                        f"found {shape.tolist()}")
    unit = scan_time / (8 * shape[0] + 4 * shape[1] + 2 * shape[2] + shape[3])
    t_s, t_j, t_a, t_v = (float(x) for x in unit * shape)
    snap = h / _distance_per_snap(t_s, t_j, t_a, t_v)
    return Profile(h, t_s, t_j, t_a, t_v, snap).peaks


@dataclass(frozen=True)
class Trajectory:
    """A piecewise-polynomial reference with constant snap on each piece.

    Attributes
    ----------
    knots : ndarray, shape (m + 1,)
        Segment start times (s), increasing; the last entry is the end time.
    state : ndarray, shape (m, 4)
        Position, velocity, acceleration, jerk at the start of each segment (SI).
    snap : ndarray, shape (m,)
        Snap on each segment (m/s^4).
    scan_starts : ndarray, shape (q,)
        Start time of every move (s).
    scan_duration : float
        Duration of one move (s).
    """

    knots: np.ndarray
    state: np.ndarray
    snap: np.ndarray
    scan_starts: np.ndarray
    scan_duration: float

    @property
    def duration(self) -> float:
        return float(self.knots[-1])

    def evaluate(self, t, order: int = 4) -> np.ndarray:
        """Position and derivatives at times ``t``.

        Parameters
        ----------
        t : array_like, shape (K,)
            Times (s); values past the end hold the final state.
        order : int
            Highest derivative returned (0..4).

        Returns
        -------
        ndarray, shape (order + 1, K)
            Rows: position (m), velocity, acceleration, jerk, snap.
        """
        t = np.asarray(t, dtype=float).reshape(-1)
        idx = np.clip(np.searchsorted(self.knots, t, side="right") - 1, 0, self.snap.size - 1)
        tau = np.clip(t - self.knots[idx], 0.0, None)
        end = t >= self.knots[-1]
        tau = np.where(end, self.knots[idx + 1] - self.knots[idx], tau)
        p0, v0, a0, j0 = self.state[idx].T
        s = self.snap[idx]
        rows = [
            p0 + tau * (v0 + tau * (a0 / 2 + tau * (j0 / 6 + tau * s / 24))),
            v0 + tau * (a0 + tau * (j0 / 2 + tau * s / 6)),
            a0 + tau * (j0 + tau * s / 2),
            j0 + tau * s,
            s,
        ]
        out = np.array(rows[: order + 1])
        if np.any(end):  # at rest after the end
            out[1:, end] = 0.0
        return out


def _build(pieces: list[tuple[float, float]], start_pos: float,
           rest_at: dict[int, float] | None = None) -> tuple[np.ndarray, ...]:
    """Integrate (duration, snap) pieces from rest at ``start_pos``.

    ``rest_at[i] = p`` sets the state at the start of piece ``i`` to rest at ``p`` exactly (the
    end of a move), so rounding does not accumulate from move to move.
    """
    rest_at = rest_at or {}
    durations = np.array([d for d, _ in pieces])
    snaps = np.array([s for _, s in pieces])
    state = np.zeros((len(pieces), 4))
    x = np.array([start_pos, 0.0, 0.0, 0.0])
    for i, (d, s) in enumerate(pieces):
        if i in rest_at:
            x = np.array([rest_at[i], 0.0, 0.0, 0.0])
        state[i] = x
        p, v, a, j = x
        x = np.array([
            p + d * (v + d * (a / 2 + d * (j / 6 + d * s / 24))),
            v + d * (a + d * (j / 2 + d * s / 6)),
            a + d * (j + d * s / 2),
            j + d * s,
        ])
    knots = np.concatenate([[0.0], np.cumsum(durations)])
    return knots, state, snaps


def scan_reference(distance: float, bounds: Bounds, cycles: int = 1, lead_in: float = 0.0,
                   dwell: float = 0.0) -> Trajectory:
    """Back-and-forth scan: ``lead_in`` at 0, then ``cycles`` times (0 -> distance, dwell,
    distance -> 0, dwell).

    Parameters
    ----------
    distance : float
        Scan range (m), positive.
    bounds : Bounds
        Bounds of each move (see :func:`solve_bounds`).
    cycles : int
        Number of back-and-forth cycles (>= 1).
    lead_in, dwell : float
        Rest before the first move and after every move (s, >= 0).
    """
    if int(cycles) != cycles or cycles < 1:
        raise SpecError(f"expected cycles >= 1 (an integer); found {cycles!r}")
    for name, val in (("lead-in", lead_in), ("dwell", dwell)):
        if not (math.isfinite(val) and val >= 0):
            raise SpecError(f"expected a non-negative finite {name} time; found {val!r}")
    prof = profile_from_bounds(distance, bounds)
    durations, snaps = prof.segments()
    pieces: list[tuple[float, float]] = []
    if lead_in > 0:
        pieces.append((lead_in, 0.0))
    starts = []
    rest_at: dict[int, float] = {}
    t = lead_in
    for _ in range(int(cycles)):
        for sign in (1.0, -1.0):
            starts.append(t)
            pieces.extend((d, sign * s) for d, s in zip(durations, snaps, strict=True) if d > 0)
            t += prof.duration
            rest_at[len(pieces)] = float(distance) if sign > 0 else 0.0
            if dwell > 0:
                pieces.append((dwell, 0.0))
                t += dwell
    knots, state, snap = _build(pieces, 0.0, rest_at)
    return Trajectory(knots, state, snap, np.array(starts), prof.duration)


def step_reference(amplitude: float, at: float, duration: float) -> Trajectory:
    """Unfiltered step of ``amplitude`` (m) at time ``at`` (s), held until ``duration`` (s)."""
    if not (math.isfinite(amplitude) and math.isfinite(at) and 0 <= at < duration):
        raise SpecError(f"expected a finite step amplitude and 0 <= step time < duration; "
                        f"found amplitude {amplitude!r}, time {at!r}, duration {duration!r}")
    if at == 0:
        state = np.array([[float(amplitude), 0, 0, 0]])
        knots = np.array([0.0, float(duration)])
    else:
        state = np.array([[0.0, 0, 0, 0], [float(amplitude), 0, 0, 0]])
        knots = np.array([0.0, float(at), float(duration)])
    return Trajectory(knots, state, np.zeros(len(state)), np.array([float(at)]), 0.0)


def constant_reference(value: float, duration: float) -> Trajectory:
    """Constant reference ``value`` (m) over ``duration`` (s)."""
    if not (math.isfinite(value) and math.isfinite(duration) and duration > 0):
        raise SpecError(f"expected a finite value and a positive duration; found {value!r}, "
                        f"{duration!r}")
    return Trajectory(np.array([0.0, float(duration)]), np.array([[float(value), 0, 0, 0]]),
                      np.zeros(1), np.array([0.0]), 0.0)


@dataclass(frozen=True)
class SineTrajectory:
    """``r(t) = offset + A sin(2 pi f (t - t0) + phi)`` for ``t >= t0`` (``offset + A sin(phi)``
    before ``t0``), over ``duration`` (s); SI.

    Attributes
    ----------
    amplitude : float (m)
    frequency : float (Hz)
    offset : float (m)
    phase : float (rad)
    start : float (s)
    duration : float (s)
    """

    amplitude: float
    frequency: float
    offset: float
    phase: float
    start: float
    duration: float

    def evaluate(self, t, order: int = 4) -> np.ndarray:
        """Position and its first ``order`` derivatives at ``t``, shape (order + 1, K)."""
        t = np.asarray(t, dtype=float).reshape(-1)
        w = 2 * math.pi * self.frequency
        arg = w * np.clip(t - self.start, 0.0, None) + self.phase
        moving = t >= self.start
        rows = [self.offset + self.amplitude * np.sin(arg)]
        for k in range(1, order + 1):  # d^k/dt^k sin = w^k sin(arg + k pi / 2)
            rows.append(np.where(moving, self.amplitude * w**k * np.sin(arg + k * math.pi / 2),
                                 0.0))
        return np.array(rows)


@dataclass(frozen=True)
class SampledTrajectory:
    """A reference given as samples ``(t_i, r_i)``, linearly interpolated (held before the
    first and after the last sample). Derivatives are not defined (``evaluate`` returns NaN
    rows for them): feedforward from analytic derivatives refuses it.

    Attributes
    ----------
    t : ndarray, shape (m,) (s), strictly increasing
    r : ndarray, shape (m,) (m)
    """

    t: np.ndarray
    r: np.ndarray

    @property
    def duration(self) -> float:
        return float(self.t[-1])

    def evaluate(self, t, order: int = 4) -> np.ndarray:
        t = np.asarray(t, dtype=float).reshape(-1)
        out = np.full((order + 1, t.size), np.nan)
        out[0] = np.interp(t, self.t, self.r)
        return out


def sine_reference(amplitude: float, frequency: float, duration: float, offset: float = 0.0,
                   phase: float = 0.0, start: float = 0.0) -> SineTrajectory:
    """A sine reference (SI); checks its arguments."""
    for name, v in (("amplitude", amplitude), ("offset", offset), ("phase", phase)):
        if not math.isfinite(v):
            raise SpecError(f"expected a finite sine {name}; found {v!r}")
    if not (math.isfinite(frequency) and frequency > 0):
        raise SpecError(f"expected a positive sine frequency; found {frequency!r}")
    if not (math.isfinite(start) and 0 <= start < duration):
        raise SpecError(f"expected 0 <= start < duration; found {start!r}, {duration!r}")
    return SineTrajectory(float(amplitude), float(frequency), float(offset), float(phase),
                          float(start), float(duration))


def sampled_reference(t, r) -> SampledTrajectory:
    """A reference from samples (s, m): at least 2, finite, times increasing from >= 0."""
    t = np.asarray(t, dtype=float).reshape(-1)
    r = np.asarray(r, dtype=float).reshape(-1)
    if t.size < 2 or t.size != r.size:
        raise SpecError(f"expected at least 2 (time, value) samples of equal count; found "
                        f"{t.size} times and {r.size} values")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(r))):
        bad = int(np.flatnonzero(~(np.isfinite(t) & np.isfinite(r)))[0])
        raise SpecError(f"expected finite samples; found {t[bad]!r}, {r[bad]!r} at row {bad + 1}")
    if t[0] < 0 or np.any(np.diff(t) <= 0):
        bad = int(np.flatnonzero(np.diff(t) <= 0)[0]) + 2 if t[0] >= 0 else 1
        raise SpecError(f"expected times from 0 on, strictly increasing; found a time out of "
                        f"order at row {bad}")
    return SampledTrajectory(t, r)
