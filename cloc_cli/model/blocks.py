"""Controller blocks as validated specs, each compiling to a :class:`ResetSystem`.

Blocks speak Hz (``*_hz`` fields), like the YAML specs they are read from; :meth:`compile`
converts to rad/s, once. A controller is a chain of blocks in signal order starting from the
error ``e`` (see :mod:`cloc_cli.model.controller`).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from ..errors import SpecError
from ..schema import Finite, Gamma, PositiveFloat

if TYPE_CHECKING:
    import numpy as np

    from .system import ResetSystem

# numpy and the systems the blocks compile to are imported where a block is compiled (or a
# CLOC block's poles computed), not with the schema: a spec with a bad value is refused by
# pydantic alone (issue 23)


def _sys():
    from . import system

    return system

TWO_PI = 2 * math.pi


class CompileContext(BaseModel):
    """Controller-level values blocks may default from (rad/s)."""

    model_config = ConfigDict(extra="forbid")
    crossover: float | None = None


class _Block(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True)
    label: str | None = Field(default=None, description="Optional name used in state labels")

    def _name(self) -> str:
        return self.label or self.type  # type: ignore[attr-defined]


def _lag(omega: float, gamma: float, name: str) -> ResetSystem:
    """``1 / (1 + s/omega)`` with its state equal to its output, reset by ``gamma``."""
    return _sys().ResetSystem([[-omega]], [omega], [1.0], 0.0, [gamma], (name,))


def _lead(omega_z: float, omega_p: float, name: str) -> ResetSystem:
    """``(1 + s/omega_z) / (1 + s/omega_p)``, one state, not reset."""
    return _sys().ResetSystem([[-omega_p]], [omega_p], [1.0 - omega_p / omega_z],
                              omega_p / omega_z, [1.0], (name,))


def _second_order(omega: float, damping: float, gamma: float, name: str) -> ResetSystem:
    """``1 / ((s/omega)^2 + 2 damping s/omega + 1)``; states (position, velocity/omega)."""
    A = [[0.0, omega], [-omega, -2 * damping * omega]]
    return _sys().ResetSystem(A, [0.0, omega], [1.0, 0.0], 0.0, [gamma, gamma],
                              (f"{name}[0]", f"{name}[1]"))


def _second_order_lead(omega_z: float, damping_z: float, omega_p: float, damping_p: float,
                       name: str) -> ResetSystem:
    """``((s/wz)^2 + 2 dz s/wz + 1) / ((s/wp)^2 + 2 dp s/wp + 1)``, not reset."""
    num = [1 / omega_z**2, 2 * damping_z / omega_z, 1.0]
    den = [1 / omega_p**2, 2 * damping_p / omega_p, 1.0]
    return _sys().linear_from_tf(num, den, name)


class Gain(_Block):
    """Static gain ``k``."""

    type: Literal["gain"] = "gain"
    k: Finite

    def compile(self, ctx=None):
        import numpy as np

        return _sys().ResetSystem(np.zeros((0, 0)), [], [], self.k, [])


class PI(_Block):
    """``(s + w_i) / s``."""

    type: Literal["pi"] = "pi"
    f_i_hz: PositiveFloat

    def compile(self, ctx=None):
        return _sys().ResetSystem([[0.0]], [1.0], [TWO_PI * self.f_i_hz], 1.0, [1.0],
                                  (self._name(),))


class LeadLag(_Block):
    """``(1 + s/w_d) / (1 + s/w_t)``: a lead when ``f_d < f_t``, a lag otherwise."""

    type: Literal["lead_lag"] = "lead_lag"
    f_d_hz: PositiveFloat
    f_t_hz: PositiveFloat

    def compile(self, ctx=None):
        return _lead(TWO_PI * self.f_d_hz, TWO_PI * self.f_t_hz, self._name())


class Lowpass1(_Block):
    """``1 / (1 + s/w_f)``."""

    type: Literal["lowpass1"] = "lowpass1"
    f_hz: PositiveFloat

    def compile(self, ctx=None):
        return _lag(TWO_PI * self.f_hz, 1.0, self._name())


class Lowpass2(_Block):
    """``1 / ((s/w_f)^2 + 2 zeta s/w_f + 1)``; ``damping`` defaults to 1/sqrt(2) (Butterworth)."""

    type: Literal["lowpass2"] = "lowpass2"
    f_hz: PositiveFloat
    damping: PositiveFloat = 1 / math.sqrt(2)

    def compile(self, ctx=None):
        return _second_order(TWO_PI * self.f_hz, self.damping, 1.0, self._name())


class TransferFunction(_Block):
    """General proper ``num(s)/den(s)``; coefficients highest power first, ``s`` in rad/s."""

    type: Literal["transfer_function"] = "transfer_function"
    num: list[Finite] = Field(min_length=1)
    den: list[Finite] = Field(min_length=1)

    def compile(self, ctx=None):
        try:
            return _sys().linear_from_tf(self.num, self.den, self._name())
        except SpecError as err:
            raise err.located(prefix="num/den") from None


class Clegg(_Block):
    """Clegg integrator ``1/s`` whose state is reset to ``gamma x`` (default 0)."""

    type: Literal["clegg"] = "clegg"
    gamma: Gamma = 0.0

    @field_validator("gamma")
    @classmethod
    def _no_flip(cls, gamma: float) -> float:
        if gamma == -1:
            raise ValueError("expected gamma in (-1, 1] for a Clegg integrator: with gamma = -1 "
                             "a pure integrator's state only flips sign at each reset, so no "
                             "unique periodic response exists and the DF is undefined at every "
                             "frequency; found -1")
        return gamma

    def compile(self, ctx=None):
        return _sys().ResetSystem([[0.0]], [1.0], [1.0], 0.0, [self.gamma], (self._name(),))


class GFORE(_Block):
    """Generalised first-order reset element ``1 / (1 + s/w_ralpha)`` with reset ``gamma``."""

    type: Literal["gfore"] = "gfore"
    f_ralpha_hz: PositiveFloat
    gamma: Gamma

    def compile(self, ctx=None):
        return _lag(TWO_PI * self.f_ralpha_hz, self.gamma, self._name())


class GSORE(_Block):
    """Generalised second-order reset element; both states reset by ``gamma``."""

    type: Literal["gsore"] = "gsore"
    f_ralpha_hz: PositiveFloat
    gamma: Gamma
    damping: PositiveFloat = 1.0

    def compile(self, ctx=None):
        return _second_order(TWO_PI * self.f_ralpha_hz, self.damping, self.gamma, self._name())


class CgLp(_Block):
    """Constant-gain lead-phase filter: reset lag ``R`` at ``w_ralpha`` then linear lead ``L``.

    ``order`` 1 (FORE) or 2 (SORE: damping ``damping`` in ``R`` and in ``L``'s numerator, the
    roll-off with damping 1). Give ``f_r_hz`` and exactly one of ``f_ralpha_hz`` / ``gamma``; the
    other follows from the corner correction (:mod:`cloc_cli.model.cglp`). ``f_f_hz`` (lead
    roll-off)
    defaults to 10 x the controller's crossover.
    """

    type: Literal["cglp"] = "cglp"
    order: Literal[1, 2]
    f_r_hz: PositiveFloat
    f_ralpha_hz: PositiveFloat | None = None
    gamma: Gamma | None = None
    f_f_hz: PositiveFloat | None = None
    damping: PositiveFloat = 1.0

    @model_validator(mode="after")
    def _one_of(self):
        if (self.f_ralpha_hz is None) == (self.gamma is None):
            raise ValueError("expected exactly one of f_ralpha_hz or gamma; found "
                             + ("both" if self.gamma is not None else "neither"))
        return self

    def resolved(self) -> tuple[float, float]:
        """``(f_ralpha_hz, gamma)`` after the corner correction."""
        from . import cglp

        if self.gamma is None:
            try:
                g = cglp.gamma_from_corner(self.f_r_hz, self.f_ralpha_hz, self.order)
            except SpecError as err:
                raise err.located(prefix="f_ralpha_hz") from None
            return self.f_ralpha_hz, g
        try:  # hf_gain_ratio rejects gamma = -1 (no finite corner)
            return cglp.omega_ralpha_from_gamma(self.f_r_hz, self.gamma, self.order), self.gamma
        except SpecError as err:
            raise err.located(prefix="gamma") from None

    def compile(self, ctx=None):
        f_ralpha, gamma = self.resolved()
        f_f = self.f_f_hz
        if f_f is None:
            if ctx is None or ctx.crossover is None:
                raise SpecError("expected f_f_hz, or crossover_hz on the controller to default "
                                "it from (10 x crossover); found neither", key_path="f_f_hz")
            f_f = 10 * ctx.crossover / TWO_PI
        name = self._name()
        w_ra, w_r, w_f = TWO_PI * f_ralpha, TWO_PI * self.f_r_hz, TWO_PI * f_f
        if self.order == 1:
            return _sys().series(_lag(w_ra, gamma, f"{name}.reset"),
                                 _lead(w_r, w_f, f"{name}.lead"))
        return _sys().series(_second_order(w_ra, self.damping, gamma, f"{name}.reset"),
                             _second_order_lead(w_r, self.damping, w_f, 1.0, f"{name}.lead"))


class CLOC(_Block):
    """CLOC filter: reset lags ``prod 1/(1 + s/w_p,m)`` with ``a_rho``, then the linear part
    ``prod (1 + s/w_z,m)/(1 + s/w~_p,m)``.

    Poles/zeros either explicit (``poles_hz``, ``zeros_hz``) or by the CRONE formula from
    ``alpha``, ``n`` and the band (``band_hz: [f_l, f_h]`` or ``centre_hz`` + ``decades``).
    ``nonreset_poles_hz`` defaults to ``10 f_h`` for every pair. Reset lags are realised in
    series in the listed order: state ``m`` is the output of lag ``m`` (REFERENCE.md).
    """

    type: Literal["cloc"] = "cloc"
    a_rho: list[Gamma] = Field(min_length=1)
    poles_hz: list[PositiveFloat] | None = None
    zeros_hz: list[PositiveFloat] | None = None
    alpha: Finite | None = None
    beta: Finite | None = Field(default=None, description="Imaginary part of the target order "
                                "(informational: used by tuning and target plots)")
    n: int | None = Field(default=None, ge=1, le=12)
    band_hz: list[PositiveFloat] | None = Field(default=None, min_length=2, max_length=2)
    centre_hz: PositiveFloat | None = None
    decades: PositiveFloat | None = None
    nonreset_poles_hz: list[PositiveFloat] | None = None

    @field_validator("band_hz")
    @classmethod
    def _band_order(cls, v):
        if v is not None and not v[0] < v[1]:
            raise ValueError(f"expected f_l < f_h; found [{v[0]}, {v[1]}]")
        return v

    @model_validator(mode="after")
    def _consistent(self):
        explicit = self.poles_hz is not None or self.zeros_hz is not None
        if explicit:
            if self.poles_hz is None or self.zeros_hz is None:
                raise ValueError("expected both poles_hz and zeros_hz; found only one")
            if len(self.poles_hz) != len(self.zeros_hz):
                raise ValueError(f"expected as many zeros as poles; found {len(self.zeros_hz)} "
                                 f"zeros and {len(self.poles_hz)} poles")
        else:
            if self.alpha is None or self.n is None:
                raise ValueError("expected poles_hz/zeros_hz, or alpha, n and a band; found "
                                 "neither")
            if self.band_hz is None and (self.centre_hz is None or self.decades is None):
                raise ValueError("expected band_hz, or centre_hz and decades; found neither")
        if self.band_hz is not None and self.centre_hz is not None:
            raise ValueError("expected band_hz or centre_hz/decades, not both")
        return self

    def band(self) -> tuple[float, float] | None:
        """``(f_l, f_h)`` in Hz, or None when only explicit lists are given."""
        if self.band_hz is not None:
            return self.band_hz[0], self.band_hz[1]
        if self.centre_hz is not None and self.decades is not None:
            from .crone import band_from_centre

            return band_from_centre(self.centre_hz, self.decades)
        return None

    def poles_zeros_hz(self) -> tuple[np.ndarray, np.ndarray]:
        """Reset-lag poles and linear zeros (Hz), explicit or from the CRONE formula."""
        import numpy as np

        from .crone import crone_poles_zeros

        if self.poles_hz is not None:
            return np.asarray(self.poles_hz, float), np.asarray(self.zeros_hz, float)
        f_l, f_h = self.band()
        return crone_poles_zeros(self.alpha, f_l, f_h, self.n)

    def nonreset_poles(self) -> np.ndarray:
        """``w~_p,m`` in Hz."""
        import numpy as np

        poles, _ = self.poles_zeros_hz()
        if self.nonreset_poles_hz is not None:
            if len(self.nonreset_poles_hz) != poles.size:
                raise SpecError(f"expected {poles.size} non-reset poles (one per pair); found "
                                f"{len(self.nonreset_poles_hz)}", key_path="nonreset_poles_hz")
            return np.asarray(self.nonreset_poles_hz, float)
        band = self.band()
        if band is None:
            raise SpecError("expected nonreset_poles_hz, or a band (band_hz or centre_hz + "
                            "decades) to default them to 10 f_h; found neither",
                            key_path="nonreset_poles_hz")
        return np.full(poles.size, 10.0 * band[1])

    def compile(self, ctx=None):
        poles, zeros = self.poles_zeros_hz()
        if len(self.a_rho) != poles.size:
            raise SpecError(f"expected one a_rho entry per reset pole ({poles.size}); found "
                            f"{len(self.a_rho)}", key_path="a_rho")
        name = self._name()
        lags = [_lag(TWO_PI * p, g, f"{name}.reset[{m}]")
                for m, (p, g) in enumerate(zip(poles, self.a_rho, strict=True))]
        leads = [_lead(TWO_PI * z, TWO_PI * p, f"{name}.linear[{m}]")
                 for m, (z, p) in enumerate(zip(zeros, self.nonreset_poles(), strict=True))]
        return _sys().series(*lags, *leads)


class ResetStateSpace(_Block):
    """A raw reset element ``(A, B, C, D, a_rho)``; ``a_rho`` is the diagonal of ``A_R``, one
    entry per state (1 = not reset). Matrices in rad/s."""

    type: Literal["reset_state_space"] = "reset_state_space"
    A: list[list[Finite]]
    B: list[Finite] | list[list[Finite]]
    C: list[Finite] | list[list[Finite]]
    D: Finite | list[Finite] | list[list[Finite]] = 0.0
    a_rho: list[Gamma]

    def compile(self, ctx=None):
        import numpy as np

        n = len(self.A)
        for i, row in enumerate(self.A):
            if len(row) != n:
                raise SpecError(f"expected a square {n} x {n} matrix; row {i} has {len(row)} "
                                "entries", key_path="A")
        for key in ("B", "C"):
            size = int(np.asarray(getattr(self, key), dtype=float).size)
            if size != n:
                raise SpecError(f"expected {n} entries (one per state); found {size}",
                                key_path=key)
        if np.asarray(self.D, dtype=float).size != 1:
            raise SpecError("expected a scalar (SISO); found "
                            f"{np.asarray(self.D).size} entries", key_path="D")
        if len(self.a_rho) != n:
            raise SpecError(f"expected {n} entries (one per state); found {len(self.a_rho)}",
                            key_path="a_rho")
        return _sys().ResetSystem(np.asarray(self.A, float).reshape(n, n), self.B, self.C,
                                  self.D, self.a_rho,
                                  tuple(f"{self._name()}[{i}]" for i in range(n)))


Block = Annotated[
    Gain | PI | LeadLag | Lowpass1 | Lowpass2 | TransferFunction | Clegg | GFORE | GSORE | CgLp
    | CLOC | ResetStateSpace,
    Field(discriminator="type"),
]
