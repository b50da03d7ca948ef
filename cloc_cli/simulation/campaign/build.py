"""A campaign assembled from its spec: controllers (listed and variants), plant samples, chunks.

One *task* is one controller on one plant sample: the four Table II runs. Tasks are grouped in
chunks of ``chunk_size`` consecutive tasks (controller-major). :func:`checkpoint_key` hashes
everything the results depend on (the checkpoint identity).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import re
from dataclasses import dataclass, field, replace

import numpy as np

from ...errors import SpecError
from ...model.controller import Controller
from ..experiment import Experiment
from .samples import PlantSample, check_sample_plants, draw_samples
from .schemas import CampaignFile
from .variants import controller_variants, variant_count

#: per-run metric fields kept for every task (float arrays in the checkpoints)
RUN_FIELDS = ("rms_error_nm", "max_error_nm", "peak_u", "rms_u", "saturated_fraction",
              "peak_slew_per_us", "resets", "diverged_at_s")
STATUS_CODES = ("ok", "saturated", "diverged")
#: design figures of each controller on the model (LoopSummary fields)
DESIGN_FIELDS = ("kp", "crossover_hz", "phase_margin_deg", "gain_margin_db",
                 "lower_gain_margin_db", "gain_slope_db_per_dec", "phase_slope_deg_per_dec",
                 "base_linear_stable")
#: version of what a campaign checkpoint holds (part of the checkpoint key); 2: chunks carry
#: their task range; 3: design figures only in each controller's nominal task
CHECKPOINT_VERSION = 3


@dataclass(frozen=True)
class CampaignController:
    """A controller of a campaign: ``base`` names its paper row / grid; ``setting`` the variant
    axis values (empty for a listed controller); ``key_path`` where the campaign spec names it
    (``controllers[i]`` or ``variants[i]``, for messages)."""

    label: str
    controller: Controller
    ranked: bool
    base: str
    setting: dict = field(default_factory=dict)
    key_path: str = ""


@dataclass(frozen=True)
class Campaign:
    """A validated campaign (built by :func:`build_campaign`, e.g. through
    :func:`cloc_cli.io.specs.load_campaign`). ``spec`` is the validated spec it was built from
    and ``bases`` the controllers of its variant grids (kept so that a library caller can
    rebuild it with other samples, seed, controllers or experiment)."""

    name: str
    experiment: Experiment
    controllers: tuple[CampaignController, ...]
    samples: tuple[PlantSample, ...]
    chunk_size: int
    seed: int
    spec_text: str = ""
    description: str = ""
    key: str = ""
    spec: CampaignFile | None = field(default=None, compare=False, repr=False)
    bases: tuple[Controller, ...] = field(default=(), compare=False, repr=False)

    @property
    def n_tasks(self) -> int:
        return len(self.controllers) * len(self.samples)

    @property
    def n_chunks(self) -> int:
        return -(-self.n_tasks // self.chunk_size)

    def task(self, t: int) -> tuple[int, int]:
        """(controller index, sample index) of task ``t`` (controller-major)."""
        return divmod(t, len(self.samples))

    def chunk_range(self, chunk: int) -> tuple[int, int]:
        """``[first, last + 1)`` task of ``chunk``."""
        lo = chunk * self.chunk_size
        return lo, min(lo + self.chunk_size, self.n_tasks)


def build_campaign(spec: CampaignFile, name: str, experiment: Experiment,
                   controllers: list[Controller], grid_bases: list[Controller],
                   spec_text: str = "") -> Campaign:
    """Assemble a campaign from its validated spec and loaded controllers.

    ``controllers`` are ranked; ``grid_bases[i]`` is the controller of ``spec.variants[i]``.
    The variant grids are counted before any is built, and every sample's truth plant is
    checked finite before any run.
    """
    if experiment.truth is None:
        raise SpecError("expected an experiment that names its plant (plant.truth or "
                        "plant.model) for a campaign; found none", key_path="experiment")
    total = len(controllers) + sum(variant_count(base, grid)
                                   for grid, base in zip(spec.variants, grid_bases, strict=True))
    if total > spec.limit_variants:
        raise SpecError(f"expected at most limit_variants = {spec.limit_variants} controllers; "
                        f"found {total:,} (counted before building them)", key_path="variants")
    entries = [CampaignController(c.name, c, True, c.name, key_path=f"controllers[{i}]")
               for i, c in enumerate(controllers)]
    for i, (grid, base) in enumerate(zip(spec.variants, grid_bases, strict=True)):
        try:
            variants = controller_variants(base, grid)
        except SpecError as err:
            raise err.located(prefix=f"variants[{i}]") from None
        entries += [CampaignController(label, c, False, base.name, setting, f"variants[{i}]")
                    for label, c, setting in variants]
    labels = [e.label for e in entries]
    dupes = sorted({lab for lab in labels if labels.count(lab) > 1})
    if dupes:
        raise SpecError(f"expected distinct controller names; found {dupes} more than once",
                        key_path="controllers")
    samples = draw_samples(spec.perturbations, spec.samples, spec.seed, experiment)
    check_sample_plants(experiment, samples)  # unsupported or non-finite: before any work
    campaign = Campaign(name, experiment, tuple(entries), tuple(samples), spec.chunk_size,
                        spec.seed, spec_text, spec.description, spec=spec,
                        bases=tuple(grid_bases))
    return replace(campaign, key=checkpoint_key(campaign))


_ADDRESS = re.compile(r" at 0x[0-9a-fA-F]+")
_KNOWN = ("sample_time", "options", "noise_distribution", "noise_amplitude", "delay",
          "feedforward", "seed", "runs", "references", "noise_hold", "discretisation", "truth",
          "model")


#: Appended to a campaign's ``spec_text`` when ``kp: auto`` is re-solved on the experiment's
#: model: part of the checkpoint key (other gains, other results); one line wherever it is
#: added (the spec loader and :func:`cloc_cli.api.campaign.load`).
RESOLVE_KP_KEY_LINE = "\n# resolve_kp: kp: auto re-solved on the experiment's model\n"


def with_resolve_kp_line(text: str) -> str:
    """``text`` with :data:`RESOLVE_KP_KEY_LINE` appended once."""
    return text if RESOLVE_KP_KEY_LINE in text else text + RESOLVE_KP_KEY_LINE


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
    if dataclasses.is_dataclass(exp):  # any further experiment field (disturbances, ...)
        for f in dataclasses.fields(exp):
            if f.name not in _KNOWN:
                h.update(f.name.encode())
                h.update(_ADDRESS.sub("", repr(getattr(exp, f.name))).encode())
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
