"""Importing a computation module pulls in only what it computes with (issue 23).

Checked in a fresh interpreter (in-process, other tests have imported everything already):
``tuning.problem`` needs the campaign's perturbation schema, not the campaign runner, the
experiment or python-control (which imports matplotlib.pyplot and scipy.signal); every
``cloc tune`` and every pool worker of a sweep pays what this module imports.
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

_CODE = """
import json, sys
import cloc_cli.tuning.problem
import cloc_cli.simulation.campaign as campaign
before = set(sys.modules)
spec = campaign.PerturbationsSpec  # a schema name: only .schemas (already imported)
print(json.dumps({"modules": sorted(before), "after": sorted(set(sys.modules) - before)}))
"""


def test_tuning_problem_does_not_import_the_campaign_runner_or_python_control():
    out = subprocess.run([sys.executable, "-c", _CODE], capture_output=True, text=True,
                         check=True, timeout=120)
    got = json.loads(out.stdout)
    loaded = set(got["modules"])
    for heavy in ("control", "matplotlib", "scipy.signal", "cloc_cli.simulation.experiment",
                  "cloc_cli.simulation.campaign.evaluate", "cloc_cli.simulation.loop"):
        assert heavy not in loaded, heavy
    assert "cloc_cli.simulation.campaign.schemas" in loaded
    assert got["after"] == []


def test_every_public_campaign_name_resolves_to_its_module():
    """The lazy map of ``simulation.campaign`` names every entry of ``__all__`` once."""
    import cloc_cli.simulation.campaign as campaign

    assert set(campaign._MODULE_OF) == set(campaign.__all__)
    for name in campaign.__all__:
        value = getattr(campaign, name)
        home = campaign._MODULE_OF[name]
        # classes and functions name their module; constants (tuples, strings) do not
        assert getattr(value, "__module__", home).endswith(home), name
    # the old name of CampaignRuns (another class than the api's CampaignResult) still
    # resolves, with a warning each time, and is not offered
    for _ in range(2):
        with pytest.warns(DeprecationWarning, match="CampaignRuns"):
            assert campaign.CampaignResult is campaign.CampaignRuns
    assert "CampaignResult" not in campaign.__all__
