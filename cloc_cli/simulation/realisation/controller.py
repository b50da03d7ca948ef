"""The discrete controller exactly as ``cloc simulate`` runs it, one sample at a time.

:func:`discrete_controller` takes the compiled :class:`~cloc_cli.model.system.ResetSystem` and
returns the controller part of :func:`~cloc_cli.simulation.discrete.discretise_loop` (the same
arrays, bit for bit) as a :class:`DiscreteController`: what ``cloc export`` writes as C, JSON and
MATLAB. One sample ``k`` with error ``e`` (the kernel's order, :mod:`cloc_cli.simulation.kernel`):

0. a non-finite ``e`` (NaN or infinite; ``e - e != 0``) is not used: the state, ``e_prev``,
   the clipped flag and the command stay those of the previous sample (the command 0 at rest),
   no reset happens and a fault is counted (the one rule of simulation and export);
1. reset, when the controller has reset states and ``e == 0`` or ``e * e_prev < 0``
   (``e_prev = 0`` before the first sample), except, when the experiment's saturation
   ``blocks_reset``, after a sample whose command was clipped: ``x <- R x + r_e e``;
2. output ``u_fb = D e + sum_i C[i] x[i]`` (summed in that order), ``v = u_fb + u_ff``,
   ``u = min(max(v, u_min), u_max)`` when the experiment saturates the command;
3. update ``x' = Phi x + Gamma e``, row ``i`` summed as ``Gamma[i] e + Phi[i, 0] x[0] + ...``;
   when ``u != v``, the experiment's anti-windup on the integrator states ``i`` with gains
   ``a_i`` (:mod:`cloc_cli.simulation.kernel`, step 5): clamping ``x'[i] <- x[i]`` when
   ``(x'[i] - x[i]) a_i (v - u) > 0``, back-calculation ``x'[i] <- x'[i] + a_i (u - v)``;
   ``x <- x'``, ``e_prev <- e``.

Only ``cloc export`` uses this module (and :mod:`.realisation_kernel`): it stays in
``simulation`` because it is the simulation kernel's controller step, computed from
:func:`~cloc_cli.simulation.discrete.discretise_loop` and
:func:`~cloc_cli.simulation.loop.anti_windup_gains` and recorded with
:func:`~cloc_cli.simulation.runs.run_controller`; the layer above (``io.export``) writes it.

Coordinates
-----------
``"simulation"`` are the kernel's (Tustin: the bilinear states ``x_d``; ZOH: the continuous
states). ``"cascade"`` keeps the compiled system's own coordinates, i.e. the cascade of its blocks:
for Tustin the state ``w = M x_d`` (``M = (I - A T/2)^-1``), so that ``u = C w + D_d e`` with the
continuous ``C``, ``Phi`` unchanged (it commutes with ``M``), ``Gamma_w = M Gamma`` and the reset
diagonal, ``w <- A_R w + (A_R - I) M B (T/2) e`` (from ``x = w + M B (T/2) e`` and
``x <- A_R x``). For ZOH both are the same. The two are the same controller in exact arithmetic;
they round differently, which matters in single precision (:func:`precision_error`).

:func:`~.replay.replay` runs a realisation on a given error sequence (numba kernel,
:mod:`.kernel`, in float64 or float32); :func:`~.replay.replay_reference` is the same in plain
Python (the specification, for tests).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ...errors import ParameterError
from ...model.plant import Plant
from ...model.system import ResetSystem
from ..discrete import DISCRETISATIONS, discretise_loop, tustin
from ..loop import ANTI_WINDUP, LoopOptions, anti_windup_gains

COORDINATES = ("simulation", "cascade")
PRECISIONS = {"double": np.float64, "single": np.float32}

# discretise_loop needs a plant; its controller part does not depend on it (a unit mass here)
_PLACEHOLDER_PLANT = Plant("placeholder", ResetSystem([[0.0, 1.0], [0.0, 0.0]], [0.0, 1.0],
                                                      [1.0, 0.0], 0.0, [1.0, 1.0]))


@dataclass(frozen=True)
class OperationCount:
    """Floating-point operations of one :class:`DiscreteController` step (dense, as written).

    Attributes
    ----------
    multiplies, additions, comparisons : int
        Per sample without a reset (additions include the finiteness test ``e - e``;
        comparisons: that test, the reset test, the saturation and the clipped test of
        anti-windup or blocked resets).
    reset_multiplies, reset_additions : int
        Extra on a sample with a reset.
    clipped_multiplies, clipped_additions : int
        Extra on a sample whose command was clipped (anti-windup).
    """

    multiplies: int
    additions: int
    comparisons: int
    reset_multiplies: int
    reset_additions: int
    clipped_multiplies: int = 0
    clipped_additions: int = 0

    @property
    def total(self) -> int:
        """Operations of a sample without a reset."""
        return self.multiplies + self.additions + self.comparisons

    @property
    def total_with_reset(self) -> int:
        """Operations of a sample with a reset."""
        return self.total + self.reset_multiplies + self.reset_additions


@dataclass(frozen=True)
class DiscreteController:
    """A controller at the sample rate, as the simulation kernel runs it.

    Attributes
    ----------
    name : str
        Display name (the controller spec's ``name``).
    sample_time : float
        Sample time (s).
    discretisation : {"tustin", "zoh"}
    coordinates : {"simulation", "cascade"}
        State coordinates (module docstring).
    phi : ndarray, shape (n, n); gam, c : ndarray, shape (n,); d : float
        ``x+ = phi x + gam e``, ``u_fb = c x + d e`` (command units, e in m).
    reset_matrix : ndarray, shape (n, n); reset_e : ndarray, shape (n,)
        Reset map ``x <- reset_matrix x + reset_e e``; identity and zero when ``has_reset`` is
        False (the kernel then never resets).
    has_reset : bool
    saturation : (u_min, u_max) or None
        Limits of the total command ``u_fb + u_ff`` (the experiment spec's ``saturation``).
    continuous : ResetSystem
        The compiled controller it was computed from.
    kp : float or None; source : str or None
        Provenance: the gain applied (command per metre) and the controller spec file.
    anti_windup : {"none", "clamping", "back_calculation"}
        The anti-windup in effect ("none" without saturation).
    aw_index : ndarray of int, shape (m,); aw_gain : ndarray, shape (m,)
        Integrator states and their gains ``a_i`` (module docstring, step 3).
    tracking_time : float or None
        Back-calculation tracking time (s).
    blocks_reset : bool
        No reset at a sample after a clipped command (only with saturation and resets).
    """

    name: str
    sample_time: float
    discretisation: str
    coordinates: str
    phi: np.ndarray
    gam: np.ndarray
    c: np.ndarray
    d: float
    reset_matrix: np.ndarray
    reset_e: np.ndarray
    has_reset: bool
    saturation: tuple[float, float] | None
    continuous: ResetSystem
    kp: float | None = None
    source: str | None = field(default=None, compare=False)
    anti_windup: str = "none"
    aw_index: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    aw_gain: np.ndarray = field(default_factory=lambda: np.zeros(0))
    tracking_time: float | None = None
    blocks_reset: bool = False

    @property
    def n_states(self) -> int:
        return self.c.size

    @property
    def sample_rate_hz(self) -> float:
        return 1.0 / self.sample_time

    def operation_count(self) -> OperationCount:
        """Per-step operation count of the dense step (what the generated code performs)."""
        n = self.n_states
        sat = 2 if self.saturation is not None else 0
        m = self.aw_index.size
        clip_test = 1 if (m or self.blocks_reset) else 0
        return OperationCount(
            multiplies=(n + 1) + (n * n + n),        # output (D e + C x), update (Gamma e + Phi x)
            additions=1 + n + 1 + n * n,              # e - e, output sum + u_ff, update sums
            comparisons=1 + (2 if self.has_reset else 0) + sat + clip_test
            + (1 if self.blocks_reset else 0),
            reset_multiplies=(n * n + n) if self.has_reset else 0,
            reset_additions=n * n if self.has_reset else 0,
            clipped_multiplies=(2 * m if self.anti_windup == "clamping" else m),
            clipped_additions=2 * m)

    def coefficients(self) -> int:
        """Number of stored coefficients (matrices, vectors and ``d``)."""
        n = self.n_states
        return (n * n + 2 * n + 1 + ((n * n + n) if self.has_reset else 0)
                + self.aw_gain.size)


def discrete_controller(system: ResetSystem, sample_time: float, discretisation: str = "tustin",
                        saturation: tuple[float, float] | None = None, name: str = "controller",
                        coordinates: str = "simulation", kp: float | None = None,
                        source: str | None = None, *, anti_windup: str = "none",
                        tracking_time: float | None = None,
                        blocks_reset: bool = False) -> DiscreteController:
    """The controller part of the simulated loop at ``sample_time``.

    Parameters
    ----------
    system : ResetSystem
        Compiled controller (``Controller.compile()``, ``K_p`` applied), input ``e`` in m.
    sample_time : float
        Sample time (s).
    discretisation : {"tustin", "zoh"}
    saturation : (u_min, u_max), optional
        Command limits (``Experiment.options.saturation``).
    name : str
    coordinates : {"simulation", "cascade"}
        ``"simulation"``: the arrays of :func:`~cloc_cli.simulation.discrete.discretise_loop`,
        bit for bit (what the kernel runs); ``"cascade"``: the compiled system's coordinates
        (module docstring).
    kp, source : provenance, stored as given.
    anti_windup : {"none", "clamping", "back_calculation"}
        The experiment's ``saturation.anti_windup`` (acts only with ``saturation``).
    tracking_time : float, optional
        Back-calculation tracking time (s; ``saturation.tracking_time_ms``).
    blocks_reset : bool
        The experiment's ``saturation.blocks_reset``.

    Raises
    ------
    ParameterError
        An argument out of its domain; anti-windup in ``"cascade"`` coordinates of a Tustin
        controller (it acts on the kernel's integrator states, so only ``"simulation"``
        coordinates reproduce it).
    SpecError
        Anti-windup for a controller without an integrator (``saturation.anti_windup``).

    Returns
    -------
    DiscreteController
    """
    if coordinates not in COORDINATES:
        raise ParameterError("coordinates", f"expected one of {COORDINATES}; found "
                             f"{coordinates!r}")
    if discretisation not in DISCRETISATIONS:
        raise ParameterError("discretisation", f"expected one of {DISCRETISATIONS}; found "
                             f"{discretisation!r}")
    if saturation is not None:
        lo, hi = (float(v) for v in saturation)
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise ParameterError("saturation", f"expected finite limits with min < max; "
                                 f"found {saturation!r}")
        saturation = (lo, hi)
    if anti_windup not in ANTI_WINDUP:
        raise ParameterError("anti_windup", f"expected one of {ANTI_WINDUP}; found "
                             f"{anti_windup!r}")
    if anti_windup == "back_calculation" and not (
            tracking_time is not None and math.isfinite(tracking_time) and tracking_time > 0):
        raise ParameterError("tracking_time", "expected a positive tracking time (s) for "
                             f"back-calculation; found {tracking_time!r}")
    loop = discretise_loop(_PLACEHOLDER_PLANT, system, sample_time, 0, discretisation)
    options = LoopOptions(saturation=saturation, anti_windup=anti_windup,
                          tracking_time=tracking_time, saturation_blocks_reset=blocks_reset)
    mode, aw_index, aw_gain = anti_windup_gains(loop, options)
    n = system.n_states
    if mode and coordinates == "cascade" and discretisation == "tustin":
        raise ParameterError("coordinates", f"expected simulation coordinates for the "
                             f"experiment's {anti_windup} anti-windup (it acts on the kernel's "
                             "integrator states, which only those coordinates have); found "
                             "cascade")
    phi, gam, c, d = loop.phi_c, loop.gam_c, loop.c_c, loop.d_c
    reset_matrix, reset_e = loop.reset_matrix, loop.reset_e
    if coordinates == "cascade" and discretisation == "tustin" and n:
        _, _, _, _, M = tustin(system.A, system.B, system.C, system.D, sample_time)
        gam = M @ gam
        c = system.C.copy()
        h = M @ system.B * (sample_time / 2)
        reset_matrix = np.diag(system.a_r)
        reset_e = (system.a_r - 1.0) * h
    if not loop.has_reset:  # never used by the kernel; exported as what they mean
        reset_matrix, reset_e = np.eye(n), np.zeros(n)
    arrays = [np.array(v, dtype=float) for v in (phi, gam, c, reset_matrix, reset_e)]
    for v in arrays:
        v.setflags(write=False)
    aw_index = np.array(aw_index, dtype=np.int64)
    aw_gain = np.array(aw_gain, dtype=float)
    for v in (aw_index, aw_gain):
        v.setflags(write=False)
    return DiscreteController(name, float(sample_time), discretisation, coordinates, arrays[0],
                              arrays[1], arrays[2], float(d), arrays[3], arrays[4],
                              bool(loop.has_reset), saturation, system, kp, source,
                              ANTI_WINDUP[mode], aw_index, aw_gain,
                              tracking_time if mode == 2 else None,
                              bool(blocks_reset and saturation is not None and loop.has_reset))
