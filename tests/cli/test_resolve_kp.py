"""``--resolve-kp`` on every command that closes a loop with a controller (issue 19 item 5):
the option, its meaning, the K_p columns of each main CSV and the printed ``K_p of`` line.
In-process (typer's runner); the physics is in tests/api/test_kp_everywhere.py."""

from __future__ import annotations

import csv

import pytest
import yaml

from .. import _voicecoil as vc
from .._fixtures import no_render  # noqa: F401 (fixture)
from ..api.test_kp_everywhere import _kp_for_80hz, _plant_tf

COMMANDS = ("bode", "simulate", "table2", "campaign", "stability", "predict", "export")


@pytest.fixture(scope="module")
def heavy(tmp_path_factory):
    """The voice-coil stage with half the motor constant, and an experiment on it."""
    folder = tmp_path_factory.mktemp("resolve")
    spec = yaml.safe_load(vc.PLANT.read_text())["plant"]
    plant = folder / "heavy.yaml"
    plant.write_text("name: vc-heavy\nplant:\n  type: transfer_function\n"
                     f"  num: {[float(v) / 2 for v in spec['num']]}\n  den: {spec['den']}\n"
                     "  output_unit: nm\n  input_unit: A\n")
    exp = folder / "experiment.yaml"
    exp.write_text(vc.EXPERIMENT.read_text()
                   .replace("references: ../../references.yaml",
                            f"references: {vc.ROOT.parents[1] / 'references.yaml'}")
                   .replace("truth: plant.yaml", f"truth: {plant}")
                   .replace("model: plant.yaml", f"model: {plant}"))
    camp = folder / "campaign.yaml"
    camp.write_text(f"name: vc-kp\nexperiment: {exp}\ncontrollers:\n  - {vc.PID}\n"
                    "samples: 1\nseed: 0\n")
    return {"plant": plant, "experiment": exp, "campaign": camp}


def _args(command: str, heavy) -> tuple[list[str], str]:
    """(arguments, main CSV relative to OUT) of ``command`` for the PID on the heavier stage."""
    p, e = str(heavy["plant"]), str(heavy["experiment"])
    return {
        "bode": (["bode", str(vc.PID), "--plant", p, "--harmonics", "1", "--points", "40",
                  "--no-figures"], "bode/summary.csv"),
        "simulate": (["simulate", str(vc.PID), "--experiment", e, "--reference", "step"],
                     "simulate/step/metrics.csv"),
        "table2": (["table2", str(vc.PID), "--experiment", e], "table2/table2.csv"),
        "campaign": (["campaign", str(heavy["campaign"]), "--workers", "1"],
                     "campaign/vc-kp/variants.csv"),
        "stability": (["stability", str(vc.PID), "--plant", p, "--samples", "2",
                       "--horizon", "0.02"], "stability/summary.csv"),
        "predict": (["predict", str(vc.PID), "--plant", p, "--freq", "80", "--workers", "1"],
                    "predict/summary.csv"),
        "export": (["export", str(vc.PID), "--plant", p, "--experiment", str(vc.EXPERIMENT),
                    "--format", "json"], "export/summary.csv"),
    }[command]


@pytest.mark.usefixtures("no_render")
@pytest.mark.parametrize("command", COMMANDS)
@pytest.mark.parametrize("resolve", [False, True])
def test_resolve_kp_option_columns_and_printed_line(command, resolve, heavy, tmp_path, runner,
                                                    cli_app):
    args, table = _args(command, heavy)
    result = runner.invoke(cli_app, args + (["--resolve-kp"] if resolve else [])
                           + ["--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    with (tmp_path / table).open() as fh:
        row = next(csv.DictReader(fh))
    assert row["kp_unit"] == "A/nm"
    kp = float(row["kp"])
    # reference: K_p for 80 Hz solved by python-control on the plant the source names
    if resolve:
        assert "on plant 'vc-heavy' (the loop's plant, re-solved" in row["kp_source"]
        assert kp == pytest.approx(_kp_for_80hz(_plant_tf(0.5)), rel=1e-9)
    else:
        assert "on plant 'voicecoil' (the plant it was designed on)" in row["kp_source"]
        assert kp == pytest.approx(_kp_for_80hz(_plant_tf()), rel=1e-9)
    printed = " ".join(result.output.split())  # rich wraps long lines
    assert "K_p of VC PID:" in printed
    assert row["kp_source"].split(" (")[0] in printed


def test_every_loop_command_has_the_option(runner, cli_app):
    for command in COMMANDS:
        result = runner.invoke(cli_app, [command, "--help"], env={"COLUMNS": "200"})
        assert result.exit_code == 0, result.output
        assert "--resolve-kp" in result.output, command
