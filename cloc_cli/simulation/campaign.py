"""Campaigns: Table II over seeded plant perturbations and grids of controller variants.

A campaign evaluates every controller (the paper's five by default, plus the variants of its
grids) on every plant sample: sample 0 is the experiment's own (unperturbed) truth plant, samples
``1..N-1`` perturb it with seeded draws (mass, stiffness, damping, drive gain, drive bandwidth,
second-mode stiffness, command delay, an extra resonance). One *task* is one controller on one
sample: the four Table II runs. Tasks are grouped in chunks of ``chunk_size`` consecutive tasks
(controller-major) and mapped over :func:`cloc_cli.parallel.map_chunks`; finished chunks can be
checkpointed, so an interrupted campaign resumes, and the result never depends on the engine,
the worker count or the resumes.

Draws: sample ``s`` uses ``numpy.random.default_rng(SeedSequence([seed, s]))``, one draw per
perturbation in the fixed order of :data:`PERTURBATION_ORDER` (so a sample does not change when
the campaign grows); its sensor noise uses the experiment's seed for ``s = 0`` (sample 0 is
exactly ``cloc table2``) and ``SeedSequence([seed, s, 1])`` otherwise.

Ranking (over the campaign's ``controllers``, not the variants): in every sample and Table II
column the controllers are ranked by their value, a diverged run counting as worse than any
finite one (ties share ranks); the probability that a controller ranks first counts a tie for
first as ``1/k`` to each of the ``k`` tied; Kendall's tau-b against the paper's column uses the
same values (diverged = +inf), and is undefined for the paper's constant column (ref. 1 max).
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Annotated, Literal

import numpy as np
from pydantic import Field, model_validator

from ..errors import SpecError
from ..model.controller import Controller
from ..model.plant import Plant
from ..schema import Finite, PositiveFloat, StrictModel
from .experiment import Experiment
from .table2 import (
    TABLE2_COLUMNS,
    TABLE2_REFERENCES,
    paper_row,
    table2,
    table2_references,
)
from .testbed import ExtraMode, StagePlant

# --------------------------------------------------------------------------------------------
# spec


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
        elif self.value is None:
            raise ValueError("expected value for a fixed distribution; found none")
        return self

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
            return float(self.mean + self.std * norm.ppf(ca + (cb - ca) * u))
        return float(self.value)


class ExtraResonanceSpec(StrictModel):
    """An extra mode present with ``probability`` (drawn per sample)."""

    probability: Annotated[float, Field(ge=0, le=1, allow_inf_nan=False)] = 1.0
    frequency_hz: Distribution
    damping: Distribution
    relative_gain: Distribution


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
    nonreset_poles_factor: list[PositiveFloat] | None = None
    reset_order: Literal["all"] | list[list[Annotated[int, Field(ge=0)]]] | None = None
    lowpass_hz: list[PositiveFloat] | None = None
    cglp_rolloff_hz: list[PositiveFloat] | None = None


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


# --------------------------------------------------------------------------------------------
# controller variants


def _rebuilt(block, **updates):
    return type(block).model_validate({**block.model_dump(), **updates})


def controller_variants(controller: Controller, grid: VariantGridSpec
                        ) -> list[tuple[str, Controller, dict]]:
    """Every variant of ``controller`` on ``grid``: ``(label, controller, axis values)``.

    Raises :class:`SpecError` when an axis has nothing to act on (no ``cloc`` block for
    ``nonreset_poles_factor``/``reset_order``, no low-pass, no ``cglp`` block) or a reset order
    is not a permutation of the reset lags.
    """
    blocks = controller.blocks
    kinds = [getattr(b, "type", None) for b in blocks]
    axes: dict[str, list] = {}
    if grid.nonreset_poles_factor is not None:
        if "cloc" not in kinds:
            raise SpecError("expected a cloc block for nonreset_poles_factor; found none",
                            key_path="nonreset_poles_factor")
        axes["nonreset_poles_factor"] = list(grid.nonreset_poles_factor)
    if grid.reset_order is not None:
        if "cloc" not in kinds:
            raise SpecError("expected a cloc block for reset_order; found none",
                            key_path="reset_order")
        n = max(len(b.a_rho) for b in blocks if getattr(b, "type", None) == "cloc")
        orders = (list(itertools.permutations(range(n))) if grid.reset_order == "all"
                  else [tuple(o) for o in grid.reset_order])
        for o in orders:
            if sorted(o) != list(range(n)):
                raise SpecError(f"expected a permutation of 0..{n - 1}; found {list(o)}",
                                key_path="reset_order")
        axes["reset_order"] = orders
    if grid.lowpass_hz is not None:
        if not {"lowpass1", "lowpass2"} & set(kinds):
            raise SpecError("expected a lowpass1/lowpass2 block for lowpass_hz; found none",
                            key_path="lowpass_hz")
        axes["lowpass_hz"] = list(grid.lowpass_hz)
    if grid.cglp_rolloff_hz is not None:
        if "cglp" not in kinds:
            raise SpecError("expected a cglp block for cglp_rolloff_hz; found none",
                            key_path="cglp_rolloff_hz")
        axes["cglp_rolloff_hz"] = list(grid.cglp_rolloff_hz)
    if not axes:
        raise SpecError("expected at least one variant axis (nonreset_poles_factor, reset_order, "
                        "lowpass_hz, cglp_rolloff_hz); found none")
    names = list(axes)
    out = []
    for values in itertools.product(*(axes[k] for k in names)):
        setting = dict(zip(names, values, strict=True))
        new_blocks = []
        for b in blocks:
            kind = getattr(b, "type", None)
            if kind == "cloc":
                poles, zeros = b.poles_zeros_hz()
                upd = {}
                order = setting.get("reset_order")
                if order is not None:
                    upd.update(poles_hz=[float(poles[i]) for i in order],
                               zeros_hz=[float(z) for z in zeros],
                               a_rho=[float(b.a_rho[i]) for i in order],
                               alpha=b.alpha, n=None)
                    if b.nonreset_poles_hz is None and "nonreset_poles_factor" not in setting:
                        upd["nonreset_poles_hz"] = [float(v) for v in b.nonreset_poles()]
                fac = setting.get("nonreset_poles_factor")
                if fac is not None:
                    band = b.band()
                    if band is None:
                        raise SpecError("expected a band on the cloc block (band_hz or "
                                        "centre_hz + decades) for nonreset_poles_factor; found "
                                        "none", key_path="nonreset_poles_factor")
                    upd["nonreset_poles_hz"] = [float(fac * band[1])] * len(poles)
                new_blocks.append(_rebuilt(b, **upd) if upd else b)
            elif kind in ("lowpass1", "lowpass2") and "lowpass_hz" in setting:
                new_blocks.append(_rebuilt(b, f_hz=float(setting["lowpass_hz"])))
            elif kind == "cglp" and "cglp_rolloff_hz" in setting:
                new_blocks.append(_rebuilt(b, f_f_hz=float(setting["cglp_rolloff_hz"])))
            else:
                new_blocks.append(b)
        label = f"{controller.name} [{variant_text(setting)}]"
        variant = Controller(label, new_blocks, kp=controller.kp,
                             crossover_hz=controller.crossover_hz, plant=controller.plant,
                             description=controller.description, source=controller.source)
        out.append((label, variant, setting))
    return out


def variant_text(setting: dict) -> str:
    """Short text of a variant's axis values (``"wp 1.5 fh, order 1-0-2, lp 500 Hz"``)."""
    parts = []
    for k, v in setting.items():
        if k == "nonreset_poles_factor":
            parts.append(f"wp {v:g} fh")
        elif k == "reset_order":
            parts.append("order " + "-".join(str(i) for i in v))
        elif k == "lowpass_hz":
            parts.append(f"lp {v:g} Hz")
        elif k == "cglp_rolloff_hz":
            parts.append(f"ff {v:g} Hz")
    return ", ".join(parts)


# --------------------------------------------------------------------------------------------
# plant samples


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


# --------------------------------------------------------------------------------------------
# the campaign


@dataclass(frozen=True)
class CampaignController:
    """A controller of a campaign: ``base`` names its paper row / grid; ``setting`` the variant
    axis values (empty for a listed controller)."""

    label: str
    controller: Controller
    ranked: bool
    base: str
    setting: dict = field(default_factory=dict)


@dataclass(frozen=True)
class Campaign:
    """A validated campaign (built by :func:`cloc_cli.io.specs.load_campaign`)."""

    name: str
    experiment: Experiment
    controllers: tuple[CampaignController, ...]
    samples: tuple[PlantSample, ...]
    chunk_size: int
    seed: int
    spec_text: str = ""
    description: str = ""
    key: str = ""

    @property
    def n_tasks(self) -> int:
        return len(self.controllers) * len(self.samples)

    @property
    def n_chunks(self) -> int:
        return -(-self.n_tasks // self.chunk_size)

    def task(self, t: int) -> tuple[int, int]:
        """(controller index, sample index) of task ``t`` (controller-major)."""
        return divmod(t, len(self.samples))


def build_campaign(spec: CampaignFile, name: str, experiment: Experiment,
                   controllers: list[Controller], grid_bases: list[Controller],
                   spec_text: str = "") -> Campaign:
    """Assemble a campaign from its validated spec and loaded controllers.

    ``controllers`` are ranked; ``grid_bases[i]`` is the controller of ``spec.variants[i]``.
    """
    if experiment.truth is None:
        raise SpecError("expected an experiment that names its plant (plant.truth or "
                        "plant.model) for a campaign; found none", key_path="experiment")
    entries = [CampaignController(c.name, c, True, c.name) for c in controllers]
    for i, (grid, base) in enumerate(zip(spec.variants, grid_bases, strict=True)):
        try:
            variants = controller_variants(base, grid)
        except SpecError as err:
            raise err.located(prefix=f"variants[{i}]") from None
        entries += [CampaignController(label, c, False, base.name, setting)
                    for label, c, setting in variants]
    labels = [e.label for e in entries]
    dupes = sorted({lab for lab in labels if labels.count(lab) > 1})
    if dupes:
        raise SpecError(f"expected distinct controller names; found {dupes} more than once",
                        key_path="controllers")
    if len(entries) > spec.limit_variants:
        raise SpecError(f"expected at most limit_variants = {spec.limit_variants} controllers; "
                        f"found {len(entries)}", key_path="variants")
    samples = draw_samples(spec.perturbations, spec.samples, spec.seed, experiment)
    truth = experiment.truth
    if len(samples) > 1:
        sample_plant(truth, samples[1])  # an unsupported perturbation fails before any work
    campaign = Campaign(name, experiment, tuple(entries), tuple(samples), spec.chunk_size,
                        spec.seed, spec_text, spec.description)
    return replace(campaign, key=checkpoint_key(campaign))


#: per-run metric fields kept for every task (float arrays in the checkpoints)
RUN_FIELDS = ("rms_error_nm", "max_error_nm", "peak_u", "rms_u", "saturated_fraction",
              "peak_slew_per_us", "resets", "diverged_at_s")
STATUS_CODES = ("ok", "saturated", "diverged")
#: design figures of each controller on the model (LoopSummary fields)
DESIGN_FIELDS = ("kp", "crossover_hz", "phase_margin_deg", "gain_margin_db",
                 "lower_gain_margin_db", "gain_slope_db_per_dec", "phase_slope_deg_per_dec",
                 "base_linear_stable")
#: version of what a campaign checkpoint holds (part of the checkpoint key)
CHECKPOINT_VERSION = 1

_DESIGNED: dict = {}


def _designed(campaign: Campaign, c: int):
    """Compiled controller ``c`` and its design figures (cached per process)."""
    key = (campaign.key or id(campaign), c)
    if key not in _DESIGNED:
        from ..analysis.loop import loop_summary
        from ..model.closedloop import close_loop

        entry = campaign.controllers[c]
        model = campaign.experiment.model if campaign.experiment.model is not None \
            else entry.controller.plant
        shape = entry.controller.shape()
        kp = entry.controller.gain(model, shape)
        system = shape.scaled(kp)
        summ = loop_summary(entry.label, system, model, kp)
        stable = close_loop(model, system).base_linear_stable
        design = np.array([getattr(summ, f) if f != "base_linear_stable" else float(stable)
                           for f in DESIGN_FIELDS], dtype=float)
        design = np.where([v is None for v in design], np.nan, design).astype(float)
        if len(_DESIGNED) > 4096:
            _DESIGNED.clear()
        _DESIGNED[key] = (system, model, design)
    return _DESIGNED[key]


_REFS: dict = {}


def _references(campaign: Campaign):
    key = campaign.key or id(campaign)
    if key not in _REFS:
        _REFS.clear()
        _REFS[key] = (table2_references(campaign.experiment), {})
    return _REFS[key]


def evaluate_task(campaign: Campaign, t: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Table II of task ``t``: ``(runs (4, len(RUN_FIELDS)), status (4,), design)``."""
    c, s = campaign.task(t)
    system, model, design = _designed(campaign, c)
    sample = campaign.samples[s]
    exp = campaign.experiment
    truth = sample_plant(exp.truth, sample)
    exp_s = exp if sample.delay_samples == exp.delay else replace(exp,
                                                                  delay=sample.delay_samples)
    refs, ff = _references(campaign)
    entry = campaign.controllers[c]
    result = table2([(entry.label, entry.label, system, model)], exp_s, sample.noise_seed,
                    truth=truth, model=model, references=refs, feedforward=ff)
    runs = np.full((len(TABLE2_REFERENCES), len(RUN_FIELDS)), np.nan)
    status = np.zeros(len(TABLE2_REFERENCES), dtype=np.int8)
    for i, key in enumerate(TABLE2_REFERENCES):
        m = result.runs[key][0].metrics
        row = m.row()
        for j, f in enumerate(RUN_FIELDS):
            v = row[f]
            runs[i, j] = np.nan if v is None else float(v)
        status[i] = STATUS_CODES.index(m.status)
    return runs, status, design


def campaign_chunk(campaign: Campaign, chunk: int) -> tuple[int, dict]:
    """Evaluate one chunk (a module-level function for :func:`map_chunks`)."""
    from ._blas import single_blas_thread

    lo = chunk * campaign.chunk_size
    hi = min(lo + campaign.chunk_size, campaign.n_tasks)
    with single_blas_thread():
        parts = [evaluate_task(campaign, t) for t in range(lo, hi)]
    return chunk, {"runs": np.stack([p[0] for p in parts]),
                   "status": np.stack([p[1] for p in parts]),
                   "design": np.stack([p[2] for p in parts]),
                   "tasks": np.arange(lo, hi, dtype=np.int64)}


def checkpoint_key(campaign: Campaign) -> str:
    """Everything a campaign's results depend on, hashed (the checkpoint identity)."""
    h = hashlib.sha256()
    h.update(f"campaign v{CHECKPOINT_VERSION}|{campaign.chunk_size}|{campaign.seed}".encode())
    h.update(campaign.spec_text.encode())
    exp = campaign.experiment
    h.update(repr((exp.sample_time, exp.options, exp.noise_distribution, exp.noise_amplitude,
                   exp.delay, exp.feedforward, exp.seed, sorted(exp.runs.items()),
                   sorted((k, repr(v)) for k, v in exp.references.items()), exp.noise_hold,
                   exp.discretisation)).encode())
    for plant in (exp.truth, exp.model):
        if plant is not None and plant.system is not None:
            for a in (plant.system.A, plant.system.B, plant.system.C):
                h.update(np.ascontiguousarray(a, dtype=float).tobytes())
    for e in campaign.controllers:
        h.update(e.label.encode())
        h.update(json.dumps([b.model_dump() if hasattr(b, "model_dump") else repr(b)
                             for b in e.controller.blocks], sort_keys=True,
                            default=str).encode())
        h.update(repr((e.controller.kp, e.controller.crossover_hz)).encode())
    return h.hexdigest()


@dataclass(frozen=True)
class CampaignResult:
    """All tasks of a campaign, and the statistics drawn from them.

    Attributes
    ----------
    campaign : Campaign
    runs : ndarray, shape (n_controllers, n_samples, 4, len(RUN_FIELDS))
        Per-run metrics (:data:`RUN_FIELDS`), references in :data:`TABLE2_REFERENCES` order.
    status : ndarray of int8, shape (n_controllers, n_samples, 4)
        Index into :data:`STATUS_CODES`.
    design : ndarray, shape (n_controllers, len(DESIGN_FIELDS))
        Design figures on the model (:data:`DESIGN_FIELDS`; NaN where undefined).
    resumed_chunks : int
    """

    campaign: Campaign
    runs: np.ndarray
    status: np.ndarray
    design: np.ndarray
    resumed_chunks: int = 0

    def table2(self) -> np.ndarray:
        """Table II values, shape (n_controllers, n_samples, 7) (nm; NaN where diverged)."""
        out = np.full(self.runs.shape[:2] + (len(TABLE2_COLUMNS),), np.nan)
        col = {"rms": RUN_FIELDS.index("rms_error_nm"), "max": RUN_FIELDS.index("max_error_nm")}
        ref_index = {k: i for i, k in enumerate(TABLE2_REFERENCES)}
        from .table2 import TABLE2_SOURCES

        for j, name in enumerate(TABLE2_COLUMNS):
            key, metric = TABLE2_SOURCES[name]
            out[:, :, j] = self.runs[:, :, ref_index[key], col[metric]]
        return out

    @property
    def ranked(self) -> np.ndarray:
        """Indices of the ranked controllers."""
        return np.array([i for i, e in enumerate(self.campaign.controllers) if e.ranked],
                        dtype=int)

    def rank_statistics(self) -> RankStatistics:
        return rank_statistics(self)


@dataclass(frozen=True)
class RankStatistics:
    """Rank statistics over the ranked controllers.

    Attributes
    ----------
    controllers : tuple of str
    p_first : ndarray, shape (n_ranked, 7)
        Probability (over samples) of ranking first in each Table II column.
    mean_rank : ndarray, shape (n_ranked, 7)
        Mean rank (1 = best).
    tau : ndarray, shape (n_samples, 7)
        Kendall tau-b against the paper per sample and column (NaN where undefined).
    tau_mean_columns : ndarray, shape (n_samples,)
        Mean tau over the defined columns, per sample.
    """

    controllers: tuple[str, ...]
    p_first: np.ndarray
    mean_rank: np.ndarray
    tau: np.ndarray
    tau_mean_columns: np.ndarray


def rank_statistics(result: CampaignResult) -> RankStatistics:
    """Ranks, first places and Kendall tau by the one rule of :mod:`.ranking` (diverged =
    worst, ties shared, paper rows without a value left out)."""
    from . import ranking

    idx = result.ranked
    labels = tuple(result.campaign.controllers[i].label for i in idx)
    t2 = result.table2()[idx]  # (n, S, 7)
    n, S, J = t2.shape
    paper = np.array([paper_row(result.campaign.controllers[i].base) for i in idx], float)
    p_first = np.zeros((n, J))
    mean_rank = np.zeros((n, J))
    tau = np.full((S, J), np.nan)
    for s in range(S):
        for j in range(J):
            mean_rank[:, j] += ranking.ranks(t2[:, s, j])
            p_first[:, j] += ranking.first_shares(t2[:, s, j])
            tau[s, j] = ranking.kendall_tau(t2[:, s, j], paper[:, j])
    p_first /= S
    mean_rank /= S
    with np.errstate(invalid="ignore"):
        defined = np.isfinite(tau)
        mean_cols = np.where(defined.any(axis=1),
                             np.nansum(tau, axis=1) / np.maximum(defined.sum(axis=1), 1), np.nan)
    return RankStatistics(labels, p_first, mean_rank, tau, mean_cols)


ProgressFn = Callable[[int, int], None]


def run_campaign(campaign: Campaign, workers: int = 1, scheduler: str | None = None,
                 checkpoints=None, progress: ProgressFn | None = None) -> CampaignResult:
    """Evaluate every task of ``campaign``.

    Parameters
    ----------
    campaign : Campaign
    workers : int
        Local processes (1 = in this process). Ignored when ``scheduler`` is given.
    scheduler : str, optional
        Address of a dask.distributed scheduler.
    checkpoints : store, optional
        A :class:`cloc_cli.io.checkpoints.ChunkStore`-like store (``open(key, n)``,
        ``save(chunk, arrays)``); chunks it holds for the same campaign are not recomputed.
    progress : callable, optional
        ``progress(done_chunks, total_chunks)``.

    Returns
    -------
    CampaignResult
        Identical for any ``workers``/``scheduler`` and across resumes.
    """
    from ..parallel import close_client, connect_scheduler, map_chunks

    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise SpecError(f"expected an integer >= 1 workers; found {workers!r}",
                        key_path="--workers")
    n_chunks = campaign.n_chunks
    done: dict[int, dict] = {}
    if checkpoints is not None:
        key = campaign.key or checkpoint_key(campaign)
        for chunk, arrays in checkpoints.open(key, n_chunks).items():
            if _valid_chunk(campaign, chunk, arrays):
                done[chunk] = arrays
    resumed = len(done)
    if progress:
        progress(len(done), n_chunks)
    todo = [c for c in range(n_chunks) if c not in done]
    client = connect_scheduler(scheduler) if scheduler is not None else None
    try:
        if todo:
            for chunk, arrays in map_chunks(campaign_chunk, (campaign,), todo, workers=workers,
                                            client=client,
                                            warm_up=lambda: _prepare(campaign)):
                done[chunk] = arrays
                if checkpoints is not None:
                    checkpoints.save(chunk, arrays)
                if progress:
                    progress(len(done), n_chunks)
    finally:
        if client is not None:
            close_client(client)  # bounded: a lost scheduler must not hold the run
    n_c, n_s = len(campaign.controllers), len(campaign.samples)
    runs = np.concatenate([done[c]["runs"] for c in range(n_chunks)])
    status = np.concatenate([done[c]["status"] for c in range(n_chunks)])
    design_rows = np.concatenate([done[c]["design"] for c in range(n_chunks)])
    runs = runs.reshape(n_c, n_s, *runs.shape[1:])
    status = status.reshape(n_c, n_s, status.shape[1])
    design = design_rows.reshape(n_c, n_s, -1)[:, 0, :]
    return CampaignResult(campaign, runs, status, design, resumed)


def _valid_chunk(campaign: Campaign, chunk: int, arrays: dict) -> bool:
    lo = chunk * campaign.chunk_size
    hi = min(lo + campaign.chunk_size, campaign.n_tasks)
    n = hi - lo
    try:
        return (np.array_equal(arrays["tasks"], np.arange(lo, hi))
                and arrays["runs"].shape == (n, len(TABLE2_REFERENCES), len(RUN_FIELDS))
                and arrays["status"].shape == (n, len(TABLE2_REFERENCES))
                and arrays["design"].shape == (n, len(DESIGN_FIELDS)))
    except (KeyError, AttributeError):
        return False


#: campaigns with at most this many controllers are designed once, before a pool forks (its
#: workers inherit the designs); larger variant grids are designed by the workers, in parallel
PREDESIGN_LIMIT = 64


def _prepare(campaign: Campaign) -> None:
    """Before forking a pool: load the kernel, sample the references and, for a small campaign,
    design every controller once (so the workers do not each design them again)."""
    from ._blas import single_blas_thread

    _warm_up()
    with single_blas_thread():
        _references(campaign)
        if len(campaign.controllers) <= PREDESIGN_LIMIT:
            for c in range(len(campaign.controllers)):
                _designed(campaign, c)


def _warm_up() -> None:
    """Compile / load the numba kernel once before forking a pool."""
    from .discrete import DiscreteLoop
    from .loop import LoopOptions, simulate

    z = np.zeros
    loop = DiscreteLoop(1e-4, z((1, 1)), z(1), z(1), z((1, 1)), z(1), z(1), 0.0, 0, z((1, 1)),
                        z(1), False)
    simulate(loop, z(4), options=LoopOptions())


# --------------------------------------------------------------------------------------------
# reductions for the outputs


def metrics_rows(result: CampaignResult) -> list[dict]:
    """One row per (sample, controller, reference)."""
    rows = []
    camp = result.campaign
    for c, entry in enumerate(camp.controllers):
        for s in range(len(camp.samples)):
            for i, key in enumerate(TABLE2_REFERENCES):
                row = {"sample": s, "controller": entry.label, "reference": key,
                       "status": STATUS_CODES[int(result.status[c, s, i])]}
                for j, f in enumerate(RUN_FIELDS):
                    v = float(result.runs[c, s, i, j])
                    row[f] = int(v) if f == "resets" and math.isfinite(v) else v
                rows.append(row)
    return rows


METRIC_COLUMNS = ("sample", "controller", "reference", "status") + RUN_FIELDS


def table2_rows(result: CampaignResult) -> list[dict]:
    t2 = result.table2()
    rows = []
    for c, entry in enumerate(result.campaign.controllers):
        for s in range(t2.shape[1]):
            rows.append({"sample": s, "controller": entry.label,
                         **{k: float(t2[c, s, j]) for j, k in enumerate(TABLE2_COLUMNS)}})
    return rows


def sample_rows(result: CampaignResult) -> list[dict]:
    return [{"sample": p.index, "noise_seed": p.noise_seed,
             **{k: (p.delay_samples if k == "delay_samples" else p.values[k])
                for k in SAMPLE_COLUMNS[2:]}} for p in result.campaign.samples]


RANK_COLUMNS = ("controller", "column", "p_first", "mean_rank", "converged_fraction")


def rank_rows(result: CampaignResult, stats: RankStatistics) -> list[dict]:
    t2 = result.table2()[result.ranked]
    rows = []
    for i, label in enumerate(stats.controllers):
        for j, col in enumerate(TABLE2_COLUMNS):
            rows.append({"controller": label, "column": col,
                         "p_first": float(stats.p_first[i, j]),
                         "mean_rank": float(stats.mean_rank[i, j]),
                         "converged_fraction": float(np.mean(np.isfinite(t2[i, :, j])))})
    return rows


TAU_COLUMNS = ("column", "mean", "std", "q05", "median", "q95", "samples_defined")


def tau_rows(stats: RankStatistics) -> list[dict]:
    rows = []
    cols = list(TABLE2_COLUMNS) + ["mean_over_columns"]
    data = [stats.tau[:, j] for j in range(stats.tau.shape[1])] + [stats.tau_mean_columns]
    for name, x in zip(cols, data, strict=True):
        x = x[np.isfinite(x)]
        if x.size == 0:
            rows.append({"column": name, "mean": None, "std": None, "q05": None,
                         "median": None, "q95": None, "samples_defined": 0})
            continue
        rows.append({"column": name, "mean": float(np.mean(x)), "std": float(np.std(x)),
                     "q05": float(np.quantile(x, 0.05)), "median": float(np.median(x)),
                     "q95": float(np.quantile(x, 0.95)), "samples_defined": int(x.size)})
    return rows


VARIANT_COLUMNS = ("controller", "base", "setting") + DESIGN_FIELDS + (
    "converged_fraction", "never_clipped_fraction", "realisable", "worst_peak_u",
    "median_ref1_rms_nm", "median_ref3_rms_nm", "median_steady_max_nm")


def variant_rows(result: CampaignResult, limit: float | None) -> list[dict]:
    """Per controller: design figures, and over all samples and runs the fraction that
    converged, the fraction whose command stayed within the limits (never clipped), whether
    both hold everywhere (``realisable``), the worst peak demand and median errors."""
    t2 = result.table2()
    peak = result.runs[..., RUN_FIELDS.index("peak_u")]
    clipped = result.runs[..., RUN_FIELDS.index("saturated_fraction")]
    rows = []
    for c, entry in enumerate(result.campaign.controllers):
        conv = result.status[c] != STATUS_CODES.index("diverged")
        never = np.nan_to_num(clipped[c], nan=1.0) == 0
        if limit is not None:
            never &= np.nan_to_num(peak[c], nan=np.inf) <= limit
        d = result.design[c]
        rows.append({"controller": entry.label, "base": entry.base,
                     "setting": variant_text(entry.setting),
                     **{f: (bool(d[i]) if f == "base_linear_stable" and math.isfinite(d[i])
                            else float(d[i])) for i, f in enumerate(DESIGN_FIELDS)},
                     "converged_fraction": float(np.mean(conv)),
                     "never_clipped_fraction": float(np.mean(never & conv)),
                     "realisable": bool(np.all(conv) and np.all(never)),
                     "worst_peak_u": float(np.nanmax(peak[c])) if np.any(np.isfinite(peak[c]))
                     else None,
                     "median_ref1_rms_nm": _median(t2[c, :, 0]),
                     "median_ref3_rms_nm": _median(t2[c, :, 4]),
                     "median_steady_max_nm": _median(t2[c, :, 6])})
    return rows


def _median(x: np.ndarray) -> float | None:
    x = x[np.isfinite(x)]
    return float(np.median(x)) if x.size else None
