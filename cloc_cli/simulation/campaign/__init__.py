"""Campaigns: Table II over seeded plant perturbations and grids of controller variants.

A campaign evaluates every controller (the paper's five by default, any list given, plus the
variants of its grids) on every plant sample of an experiment: sample 0 is the experiment's own
(unperturbed) truth plant, samples ``1..N-1`` perturb it with seeded draws (mass, stiffness,
damping, drive gain, drive bandwidth, second-mode stiffness, command delay, an extra
resonance). One *task* is one controller on one sample: the four Table II runs. Modules:

* :mod:`.schemas`: the spec (distributions with their supports, perturbations checked against
  physical ranges, variant grids, the campaign file);
* :mod:`.variants`: variant grids, counted before they are built;
* :mod:`.samples`: seeded plant samples and the truth plant of each (checked finite);
* :mod:`.build`: the campaign (controllers, samples, chunks, checkpoint identity);
* :mod:`.evaluate`: designs, tasks, chunks on :func:`cloc_cli.parallel.run_chunks`;
* :mod:`.ranks`: rank statistics by the one rule of :mod:`cloc_cli.simulation.ranking`.

The CSV rows are built in :mod:`cloc_cli.io.formats.campaign`, the figures in
:mod:`cloc_cli.plotting.campaign`; :func:`cloc_cli.api.campaign.campaign` does the whole job.
"""

import importlib

#: Where each public name lives. Imported on first use (PEP 562), so that importing one
#: submodule (``tuning.schemas`` needs only :class:`.schemas.PerturbationsSpec`) does not pull
#: in the runner, the experiment and python-control (1.2 s of every `cloc tune` and every
#: pool worker, issue 23).
_HOME = {
    "build": ("CHECKPOINT_VERSION", "DESIGN_FIELDS", "RESOLVE_KP_KEY_LINE", "RUN_FIELDS",
              "STATUS_CODES", "Campaign", "CampaignController", "build_campaign",
              "checkpoint_key", "with_resolve_kp_line"),
    "evaluate": ("SERIAL_COMPILE_LIMIT", "CampaignRuns", "campaign_chunk", "clear_caches",
                 "compile_one", "evaluate_task", "run_campaign", "warm_up"),
    "ranks": ("RankStatistics", "rank_statistics"),
    "samples": ("SAMPLE_COLUMNS", "PlantSample", "check_sample_plants", "draw_samples",
                "sample_plant"),
    "schemas": ("FACTORS", "PERTURBATION_ORDER", "PHYSICAL", "CampaignFile", "Distribution",
                "ExtraResonanceSpec", "PerturbationsSpec", "VariantGridSpec"),
    "variants": ("controller_variants", "variant_count", "variant_text"),
}
_MODULE_OF = {name: module for module, names in _HOME.items() for name in names}
#: old names, still resolved with a DeprecationWarning: ``CampaignResult`` here was
#: :class:`CampaignRuns`, a different class from :class:`cloc_cli.api.campaign.CampaignResult`
#: (``cloc_cli.CampaignResult``), the api's result of the same name
_DEPRECATED = {"CampaignResult": "CampaignRuns"}


def __getattr__(name: str):
    target = _DEPRECATED.get(name, name)
    module = _MODULE_OF.get(target)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{module}", __name__), target)
    if name in _DEPRECATED:
        import warnings

        warnings.warn(f"{__name__}.{name} is {target}; the name is deprecated (the api's "
                      f"result cloc_cli.CampaignResult is another class)", DeprecationWarning,
                      stacklevel=2)
        return value  # not cached: every use warns
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(__all__)


__all__ = sorted(_MODULE_OF)
