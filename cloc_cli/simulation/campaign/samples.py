"""Plant samples of a campaign: seeded draws of the perturbations and the truth plant each gives.

Sample ``s`` uses ``numpy.random.default_rng(SeedSequence([seed, s]))``, one draw per
perturbation in the fixed order of :data:`PERTURBATION_ORDER` (so a sample does not change when
the campaign grows); its sensor noise uses the experiment's seed for ``s = 0`` (sample 0 is
exactly ``cloc table2``) and ``SeedSequence([seed, s, 1])`` otherwise.

:func:`check_sample_plants` builds every sample's truth plant and its sampled (ZOH) model once,
before any run, so a perturbation that gives a non-finite plant is one :class:`SpecError`
naming the perturbation, never a ``LinAlgError`` from a pool worker.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ...errors import SpecError
from ...model.plant import Plant
from ..experiment import Experiment
from ..testbed import ExtraMode, StagePlant
from .schemas import PERTURBATION_ORDER, PHYSICAL, PerturbationsSpec


@dataclass(frozen=True)
class PlantSample:
    """One plant of a campaign: the factors applied and what they give.

    ``values`` maps each perturbation to its draw (factor, delay in samples, or the extra
    mode's frequency/damping/relative gain; NaN when absent).
    """

    index: int
    noise_seed: int
    values: dict
    delay_samples: float
    extra_mode: ExtraMode | None


SAMPLE_COLUMNS = ("sample", "noise_seed", "mass", "stiffness", "damping", "gain",
                  "second_mode_stiffness", "amplifier_bandwidth", "delay_samples",
                  "extra_mode_hz", "extra_mode_damping", "extra_mode_relative_gain")


def draw_samples(spec: PerturbationsSpec, n: int, seed: int, experiment: Experiment
                 ) -> list[PlantSample]:
    """Sample 0 = the experiment's truth; samples ``1..n-1`` drawn (module docstring)."""
    out = [PlantSample(0, experiment.seed, {k: float("nan") for k in SAMPLE_COLUMNS[2:]},
                       float(experiment.delay), None)]
    for s in range(1, n):
        rng = np.random.default_rng(np.random.SeedSequence([seed, s]))
        values = {k: float("nan") for k in SAMPLE_COLUMNS[2:]}
        delay = float(experiment.delay)
        mode = None
        for key in PERTURBATION_ORDER:
            dist = getattr(spec, key)
            if dist is None:
                continue
            if key == "extra_resonance":
                present = float(rng.random()) < dist.probability
                f, z, g = (dist.frequency_hz.draw(rng), dist.damping.draw(rng),
                           dist.relative_gain.draw(rng))
                if present:
                    mode = ExtraMode(f, z, g)
                    values.update(extra_mode_hz=f, extra_mode_damping=z,
                                  extra_mode_relative_gain=g)
                continue
            v = dist.draw(rng)
            if not math.isfinite(v):  # the schema's supports make this unreachable; never
                raise SpecError(f"expected a finite draw; found {v!r} for sample {s}",  # write
                                key_path=f"perturbations.{key}")  # an empty cell for a draw
            values[key] = v
            if key == "delay_samples":
                delay = v
        noise_seed = int(np.random.SeedSequence([seed, s, 1]).generate_state(1)[0])
        out.append(PlantSample(s, noise_seed, values, delay, mode))
    return out


def _factor(values: dict, key: str) -> float:
    v = values.get(key, float("nan"))
    return 1.0 if math.isnan(v) else v


def sample_plant(truth: Plant, sample: PlantSample) -> Plant:
    """The truth plant of ``sample`` (sample 0: ``truth`` itself)."""
    if sample.index == 0:
        return truth
    v = sample.values
    physical = [k for k in PHYSICAL if k != "extra_resonance" and not math.isnan(v[k])]
    if isinstance(truth, StagePlant) and truth.parameters is not None:
        p = truth.parameters.perturbed(mass=_factor(v, "mass"),
                                       stiffness=_factor(v, "stiffness"),
                                       damping=_factor(v, "damping"), gain=_factor(v, "gain"),
                                       extra_mode=sample.extra_mode)
        k2 = _factor(v, "second_mode_stiffness")
        bw = _factor(v, "amplifier_bandwidth")
        p = replace(p, k2=p.k2 * k2, amplifier_bandwidth=None if p.amplifier_bandwidth is None
                    else p.amplifier_bandwidth * bw)
        return p.plant(f"{truth.name} #{sample.index}", truth.description, truth.source,
                       truth.input_unit, truth.output_unit)
    if physical or sample.extra_mode is not None:
        names = physical or ["extra_resonance"]
        raise SpecError(f"expected a two_mass truth plant for the perturbations {names}; found "
                        f"{truth.name!r}", key_path="perturbations")
    system = truth.system.scaled(_factor(v, "gain"))
    return Plant(f"{truth.name} #{sample.index}", system, description=truth.description,
                 source=truth.source, input_unit=truth.input_unit,
                 output_unit=truth.output_unit)




def _culprit(sample: PlantSample) -> str:
    """The perturbation most likely behind a non-finite plant: the extra mode when present,
    else the drawn factor farthest from 1."""
    if sample.extra_mode is not None:
        return "extra_resonance"
    drawn = {k: v for k, v in sample.values.items()
             if k in PERTURBATION_ORDER and k != "delay_samples" and not math.isnan(v)}
    if not drawn:
        return ""
    return max(drawn, key=lambda k: abs(math.log(abs(drawn[k]) or 1e-300)))


def check_sample_plants(experiment: Experiment, samples) -> None:
    """Every sample's truth plant and its ZOH model at the experiment's sample time are finite.

    Raises
    ------
    SpecError
        Naming ``perturbations.<key>`` and the sample's drawn values otherwise.
    """
    from ..discrete import zoh

    truth = experiment.truth
    for sample in samples:
        if sample.index == 0:
            continue
        plant = sample_plant(truth, sample)
        ok = True
        try:
            with np.errstate(all="ignore"):
                A, B = plant.system.A, plant.system.B
                ok = bool(np.all(np.isfinite(A)) and np.all(np.isfinite(B)))
                if ok:
                    phi, gam = zoh(A, np.ravel(B), experiment.sample_time)
                    ok = bool(np.all(np.isfinite(phi)) and np.all(np.isfinite(gam)))
        except (ValueError, ArithmeticError, np.linalg.LinAlgError):
            ok = False
        if not ok:
            key = _culprit(sample)
            values = ", ".join(f"{k} {v:g}" for k, v in sample.values.items()
                               if not math.isnan(v))
            raise SpecError(f"expected a finite plant for every sample; sample {sample.index} "
                            f"({values}) gives a truth plant whose sampled model is not finite",
                            key_path="perturbations" + (f".{key}" if key else ""))
