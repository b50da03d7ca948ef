"""Campaign spec schemas: seeded distributions, perturbations, variant grids, the campaign file.

Every distribution states its support (:meth:`Distribution.support`), and the perturbations are
checked against the physical range of what they perturb before any draw: factors on masses,
stiffnesses, dampings, the drive gain and bandwidth lie in ``(0, MAX_FACTOR]`` (a mass factor of
0 divided by zero in the surrogate; a negative one made every run diverge), the command delay
in ``[0, MAX_DELAY_SAMPLES]`` samples (the experiment's own bound), and an extra resonance has a
frequency in ``(0, MAX_MODE_HZ]``, damping in ``[0, MAX_MODE_DAMPING]`` and ``|relative gain| <=
MAX_RELATIVE_GAIN`` (1e300 gave a LinAlgError from a pool worker). A truncated normal whose
bounds hold less than :data:`MIN_TRUNCATED_MASS` of its probability is refused (it drew ``inf``).
"""

from __future__ import annotations

import math
from typing import Annotated, Literal

import numpy as np
from pydantic import Field, field_validator, model_validator

from ...schema import Finite, PositiveFloat, StrictModel

#: Largest factor a perturbation may apply (mass, stiffness, damping, gain, ...).
MAX_FACTOR = 1e6
#: Largest command delay (samples): the experiment's ``computation_delay_samples`` bound.
MAX_DELAY_SAMPLES = 100.0
#: Largest frequency (Hz) of an extra resonance.
MAX_MODE_HZ = 1e7
#: Largest damping ratio of an extra resonance.
MAX_MODE_DAMPING = 100.0
#: Largest |relative gain| of an extra resonance against the rigid-body line.
MAX_RELATIVE_GAIN = 1e3
#: Smallest probability mass a truncated normal's ``[low, high]`` must hold.
MIN_TRUNCATED_MASS = 1e-9


def _normal_mass(mean: float, std: float, lo: float, hi: float) -> float:
    """Probability of ``[lo, hi]`` under N(mean, std^2), accurate in both tails."""
    from scipy.special import ndtr

    a, b = (lo - mean) / std, (hi - mean) / std
    if a > 0:  # both bounds in the upper tail: use the survival function (no cancellation)
        return float(ndtr(-a) - ndtr(-b))
    return float(ndtr(b) - ndtr(a))


class Distribution(StrictModel):
    """A seeded scalar distribution: ``uniform``/``loguniform`` on ``[low, high]``, ``normal``
    with ``mean``/``std`` (truncated to ``[low, high]`` when given), or ``fixed`` ``value``."""

    distribution: Literal["uniform", "loguniform", "normal", "fixed"]
    low: Finite | None = None
    high: Finite | None = None
    mean: Finite | None = None
    std: Annotated[float, Field(ge=0, allow_inf_nan=False)] | None = None
    value: Finite | None = None

    @model_validator(mode="after")
    def _params(self):
        d = self.distribution
        if d in ("uniform", "loguniform"):
            if self.low is None or self.high is None or not self.low <= self.high:
                raise ValueError(f"expected low <= high for a {d} distribution; found low "
                                 f"{self.low}, high {self.high}")
            if d == "loguniform" and self.low <= 0:
                raise ValueError(f"expected low > 0 for a loguniform distribution; found "
                                 f"{self.low}")
        elif d == "normal":
            if self.mean is None or self.std is None:
                raise ValueError("expected mean and std for a normal distribution; found "
                                 f"mean {self.mean}, std {self.std}")
            if self.low is not None and self.high is not None and not self.low <= self.high:
                raise ValueError(f"expected low <= high; found {self.low}, {self.high}")
            lo, hi = self.support()
            if self.std > 0 and (lo > -math.inf or hi < math.inf):
                mass = _normal_mass(self.mean, self.std, lo, hi)
                if not mass >= MIN_TRUNCATED_MASS:
                    raise ValueError(
                        f"expected bounds [low, high] holding at least {MIN_TRUNCATED_MASS:g} of "
                        f"the normal's probability; found [{lo:g}, {hi:g}] holding {mass:.3g} "
                        f"of N(mean {self.mean:g}, std {self.std:g}) (no value can be drawn "
                        "there: move the bounds or the mean)")
        elif self.value is None:
            raise ValueError("expected value for a fixed distribution; found none")
        return self

    def support(self) -> tuple[float, float]:
        """``(lowest, highest)`` value a draw can take (infinite for an unbounded normal)."""
        d = self.distribution
        if d in ("uniform", "loguniform"):
            return float(self.low), float(self.high)
        if d == "normal":
            lo = -math.inf if self.low is None else float(self.low)
            hi = math.inf if self.high is None else float(self.high)
            if self.std == 0:
                m = min(max(float(self.mean), lo), hi)
                return m, m
            return lo, hi
        return float(self.value), float(self.value)

    def draw(self, rng: np.random.Generator) -> float:
        """One draw (always consumes exactly one uniform number from ``rng``)."""
        u = float(rng.random())
        d = self.distribution
        if d == "uniform":
            return self.low + (self.high - self.low) * u
        if d == "loguniform":
            return math.exp(math.log(self.low) + (math.log(self.high) - math.log(self.low)) * u)
        if d == "normal":
            lo = -math.inf if self.low is None else self.low
            hi = math.inf if self.high is None else self.high
            if self.std == 0:
                return min(max(self.mean, lo), hi)
            a, b = (lo - self.mean) / self.std, (hi - self.mean) / self.std
            from scipy.stats import norm

            ca, cb = norm.cdf(a), norm.cdf(b)
            value = float(self.mean + self.std * norm.ppf(ca + (cb - ca) * u))
            # the inverse CDF loses a few ulps far in a tail: keep the draw inside its bounds
            return min(max(value, lo), hi)
        return float(self.value)


def check_support(dist: Distribution, lo: float, hi: float, what: str,
                  open_low: bool = False) -> None:
    """Raise ``ValueError`` unless every draw of ``dist`` lies in ``[lo, hi]`` (``(lo, hi]``
    with ``open_low``)."""
    a, b = dist.support()
    bad_low = a <= lo if open_low else a < lo
    if bad_low or b > hi:
        interval = f"{'(' if open_low else '['}{lo:g}, {hi:g}]"
        hint = (" (a normal distribution is unbounded: give low and high)"
                if dist.distribution == "normal" and math.isinf(a - b) else "")
        raise ValueError(f"expected {what} in {interval}; found draws from {a:g} to {b:g}{hint}")


class ExtraResonanceSpec(StrictModel):
    """An extra mode present with ``probability`` (drawn per sample)."""

    probability: Annotated[float, Field(ge=0, le=1, allow_inf_nan=False)] = 1.0
    frequency_hz: Distribution
    damping: Distribution
    relative_gain: Distribution

    @field_validator("frequency_hz")
    @classmethod
    def _frequency(cls, dist):
        check_support(dist, 0.0, MAX_MODE_HZ, "a mode frequency (Hz)", open_low=True)
        return dist

    @field_validator("damping")
    @classmethod
    def _damping(cls, dist):
        check_support(dist, 0.0, MAX_MODE_DAMPING, "a damping ratio")
        return dist

    @field_validator("relative_gain")
    @classmethod
    def _gain(cls, dist):
        check_support(dist, -MAX_RELATIVE_GAIN, MAX_RELATIVE_GAIN,
                      "a gain relative to the rigid-body line")
        return dist


#: perturbations that are factors on a physical parameter (draws in (0, MAX_FACTOR])
FACTORS = ("mass", "stiffness", "damping", "gain", "second_mode_stiffness",
           "amplifier_bandwidth")


class PerturbationsSpec(StrictModel):
    """Factors on the truth plant's parameters and the command delay (samples, replacing the
    experiment's)."""

    mass: Distribution | None = None
    stiffness: Distribution | None = None
    damping: Distribution | None = None
    gain: Distribution | None = None
    second_mode_stiffness: Distribution | None = None
    amplifier_bandwidth: Distribution | None = None
    delay_samples: Distribution | None = None
    extra_resonance: ExtraResonanceSpec | None = None

    @field_validator(*FACTORS)
    @classmethod
    def _factor(cls, dist):
        if dist is not None:
            check_support(dist, 0.0, MAX_FACTOR, "a factor", open_low=True)
        return dist

    @field_validator("delay_samples")
    @classmethod
    def _delay(cls, dist):
        if dist is not None:
            check_support(dist, 0.0, MAX_DELAY_SAMPLES, "a command delay (samples)")
        return dist


#: perturbations in draw order (every sample consumes one number per entry present)
PERTURBATION_ORDER = ("mass", "stiffness", "damping", "gain", "second_mode_stiffness",
                      "amplifier_bandwidth", "delay_samples", "extra_resonance")
#: perturbations that need a two_mass truth plant (physical parameters)
PHYSICAL = ("mass", "stiffness", "damping", "second_mode_stiffness", "amplifier_bandwidth",
            "extra_resonance")


class VariantGridSpec(StrictModel):
    """Variants of one controller: the Cartesian product of the axes given.

    ``nonreset_poles_factor``: every ``cloc`` block's non-reset poles at ``factor x f_h``;
    ``reset_order``: the series order of every ``cloc`` block's reset lags (a permutation of
    the listed poles, each with its own ``a_rho``; ``"all"`` = every permutation);
    ``lowpass_hz``: every ``lowpass1``/``lowpass2`` corner; ``cglp_rolloff_hz``: every
    ``cglp`` block's lead roll-off ``f_f_hz``.
    """

    controller: str
    nonreset_poles_factor: list[PositiveFloat] | None = Field(default=None, max_length=10000)
    reset_order: Literal["all"] | list[list[Annotated[int, Field(ge=0)]]] | None = None
    lowpass_hz: list[PositiveFloat] | None = Field(default=None, max_length=10000)
    cglp_rolloff_hz: list[PositiveFloat] | None = Field(default=None, max_length=10000)


class CampaignFile(StrictModel):
    name: str | None = None
    description: str = ""
    experiment: str = Field(description="experiment spec, relative to this file")
    controllers: list[str] | None = Field(default=None, description="controller specs "
                                          "(relative); default: the paper's five")
    samples: Annotated[int, Field(ge=1, le=100000)] = 16
    seed: Annotated[int, Field(ge=0)] = 0
    chunk_size: Annotated[int, Field(ge=1, le=10000)] = 4
    perturbations: PerturbationsSpec = PerturbationsSpec()
    variants: list[VariantGridSpec] = Field(default_factory=list)
    limit_variants: Annotated[int, Field(ge=1, le=100000)] = 2000
