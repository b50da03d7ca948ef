"""Shared fixtures: project paths and a CLI runner."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "configs"
PAPER_SPECS = [CONFIGS / "controllers" / f"{n}.yaml"
               for n in ("pid", "cglp_pid", "cglp_pi", "cloc_pi_1", "cloc_pi_2")]
PLANT = CONFIGS / "plant" / "spyder.yaml"


@pytest.fixture
def runner() -> CliRunner:
    return CliRunner()


@pytest.fixture
def cli_app():
    from cloc_cli.cli import app

    return app


@pytest.fixture(autouse=True)
def _close_figures():
    """Close the figures a test left open (pyplot keeps every figure it made alive: more than 20
    gave matplotlib's "More than 20 figures have been opened" warning and held their memory).
    Only where the test or the code it ran imported pyplot; nothing is imported here."""
    yield
    plt = sys.modules.get("matplotlib.pyplot")
    if plt is not None:
        plt.close("all")
