"""Issue 22: the spec fuzz test extended to campaigns. Random campaign documents and mutations
of the shipped campaign specs must build (exit 0) or fail with one ClocError line (exit 2),
never another exception, within a CPU-time and memory bound per document; mutations of a tiny
campaign are also run (its Table II runs), under the same rule.

Deterministic: hypothesis runs derandomised, with no example database.
"""

from __future__ import annotations

import re
import resource
import time
from pathlib import Path

import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from cloc_cli import ClocError
from cloc_cli.api.campaign import campaign, load

from ._reliability import CONFIGS, assert_one_error_line
from .io.test_reliability_fuzz import FUZZ, NUMBERS, _mutate, documents

#: Bounds per document: CPU time of this process (s; wall time is meaningless on a machine
#: shared by other jobs) and growth of its peak RSS (MiB).
MAX_CPU_SECONDS = 20.0
MAX_RSS_GROWTH_MIB = 400.0
#: Campaign keys (so random documents reach the validators, not only "unknown key").
CAMPAIGN_KEYS = ["name", "description", "experiment", "controllers", "samples", "seed",
                 "chunk_size", "perturbations", "variants", "limit_variants", "mass",
                 "stiffness", "damping", "gain", "second_mode_stiffness", "amplifier_bandwidth",
                 "delay_samples", "extra_resonance", "probability", "frequency_hz",
                 "relative_gain", "distribution", "low", "high", "mean", "std", "value",
                 "controller", "nonreset_poles_factor", "reset_order", "lowpass_hz",
                 "cglp_rolloff_hz"]
DISTRIBUTIONS = ["uniform", "loguniform", "normal", "fixed", "all"]


def _absolute(text: str, folder: Path) -> str:
    """A shipped spec with its relative paths made absolute (it is written elsewhere)."""
    return re.sub(r"(\.\./[\w/.-]+\.yaml)", lambda m: str((folder / m.group(1)).resolve()), text)


SHIPPED = sorted((CONFIGS / "campaigns").glob("*.yaml"))
TINY = f"""name: tiny
experiment: {CONFIGS / 'experiments' / 'spyder.yaml'}
controllers:
  - {CONFIGS / 'controllers' / 'pid.yaml'}
samples: 2
seed: 1
chunk_size: 1
perturbations:
  mass: {{distribution: uniform, low: 0.9, high: 1.1}}
  gain: {{distribution: normal, mean: 1, std: 0.05, low: 0.8, high: 1.2}}
  delay_samples: {{distribution: uniform, low: 0, high: 1}}
  extra_resonance:
    probability: 1
    frequency_hz: {{distribution: loguniform, low: 500, high: 2000}}
    damping: {{distribution: fixed, value: 0.02}}
    relative_gain: {{distribution: uniform, low: -0.1, high: 0.1}}
"""
#: A tiny run's tasks at most (mutations that grow it are built, not run).
MAX_RUN_TASKS = 2


def _peak_rss_mib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # Linux: KiB


def _check(path: Path, run: bool = False) -> None:
    """Build (and with ``run``, run) the campaign at ``path`` as the CLI does: success, or
    exactly one bounded error line."""
    rss0 = _peak_rss_mib()
    t0 = time.process_time()
    try:
        camp = load(path)
        if run and camp.n_tasks <= MAX_RUN_TASKS:
            campaign(camp, workers=1)
    except ClocError as err:
        assert_one_error_line(f"error: {err}\n", only=True)
        assert len(str(err)) < 2000, str(err)[:300]
    seconds = time.process_time() - t0
    assert seconds < MAX_CPU_SECONDS, f"{seconds:.1f} s CPU for {path.read_text()[:300]!r}"
    assert _peak_rss_mib() - rss0 < MAX_RSS_GROWTH_MIB


scalars = st.one_of(st.none(), st.booleans(), st.integers(-10**30, 10**30),
                    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=12),
                    st.sampled_from(CAMPAIGN_KEYS), st.sampled_from(DISTRIBUTIONS))
campaign_documents = st.recursive(
    scalars,
    lambda inner: st.one_of(st.lists(inner, max_size=5),
                            st.dictionaries(st.sampled_from(CAMPAIGN_KEYS), inner, max_size=6)),
    max_leaves=30)


@settings(FUZZ, max_examples=80)
@given(doc=st.one_of(campaign_documents, documents))
def test_random_campaign_documents(doc, tmp_path_factory):
    if isinstance(doc, dict):
        doc.setdefault("experiment", str(CONFIGS / "experiments" / "spyder.yaml"))
    path = tmp_path_factory.mktemp("fuzz") / "campaign.yaml"
    path.write_text(yaml.safe_dump(doc, allow_unicode=True))
    _check(path)


@settings(FUZZ, max_examples=60)
@given(spec=st.sampled_from(SHIPPED), data=st.data())
def test_mutated_shipped_campaigns(spec, data, tmp_path_factory):
    path = tmp_path_factory.mktemp("fuzz") / spec.name
    path.write_text(_mutate(_absolute(spec.read_text(), spec.parent), data))
    _check(path)


def _mutate_value(text: str, data: st.DataObject) -> str:
    """A number of the spec replaced by an extreme or odd one (the run must still be one line
    or a success)."""
    spans = [m.span() for m in re.finditer(r"(?<![\w./-])-?\d[\d.e+]*(?![\w/])", text)]
    a, b = data.draw(st.sampled_from(spans))
    value = data.draw(st.sampled_from(NUMBERS + ["1e-300", "1e300", "-3", "5", "0.01"]))
    return text[:a] + value + text[b:]


@settings(FUZZ, max_examples=8)
@given(data=st.data())
def test_mutated_tiny_campaigns_run(data, tmp_path_factory):
    path = tmp_path_factory.mktemp("fuzz") / "tiny.yaml"
    text = TINY
    for _ in range(data.draw(st.integers(1, 2))):
        text = _mutate_value(text, data)
    path.write_text(text)
    _check(path, run=True)
