"""Issue 19 item 5: a controller keeps the K_p of its design plant in every command, unless
``resolve_kp``; every command's main table says which K_p it used and where it came from.

On the voice-coil stage: the PID (``kp: auto`` at 80 Hz, designed on ``plant.yaml``) run on a
stage with half the motor constant (``vc-heavy``: |P| halves at every frequency, so K_p solved
there is exactly twice the design plant's) and on the stage's FRF. The reference K_p is solved
independently with python-control from the plant spec's coefficients and the blocks' formulas.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml

import cloc_cli
from cloc_cli.io.specs import load_controller

from .. import _voicecoil as vc

W_C = 2 * np.pi * vc.CROSSOVER_HZ
REFERENCES = vc.ROOT.parents[1] / "references.yaml"


# ------------------------------------------------------------------ independent reference


def _plant_tf(scale: float = 1.0):
    """The voice-coil plant (nm/A) from its spec's coefficients, as python-control has it."""
    import control

    spec = yaml.safe_load(vc.PLANT.read_text())["plant"]
    return control.tf([scale * float(v) for v in spec["num"]], [float(v) for v in spec["den"]])


def _pid_shape_tf():
    """The VC PID's blocks at unit gain (configs/examples/voicecoil/pid.yaml), by their
    formulas: PI ``(s + w_i)/s``, lead ``(1 + s/w_d)/(1 + s/w_t)``, low-pass ``1/(1 + s/w_f)``."""
    import control

    wi, wd, wt, wf = (2 * np.pi * f for f in (8.0, 26.67, 240.0, 800.0))
    return (control.tf([1.0, wi], [1.0, 0.0]) * control.tf([1 / wd, 1.0], [1 / wt, 1.0])
            * control.tf([1.0], [1 / wf, 1.0]))


def _kp_for_80hz(plant_tf) -> float:
    """K_p (A/nm) that puts |K_p C P| at 1 at 80 Hz, by python-control's evaluation."""
    return 1.0 / abs(complex((_pid_shape_tf() * plant_tf)(1j * W_C)))


def _crossover_hz(kp: float, plant_tf) -> float:
    """Gain crossover (Hz) of ``kp C P`` by ``control.margin``."""
    import control

    _, _, _, wcp = control.margin(kp * _pid_shape_tf() * plant_tf)
    return float(wcp) / (2 * np.pi)


@pytest.fixture(scope="module")
def kp_design() -> float:
    return _kp_for_80hz(_plant_tf())


# ------------------------------------------------------------------ plants and experiments


@pytest.fixture(scope="module")
def stage(tmp_path_factory):
    """Paths of the heavier stage (spec), an experiment whose truth and model it is, and the
    voice-coil FRF."""
    folder = tmp_path_factory.mktemp("kp")
    spec = yaml.safe_load(vc.PLANT.read_text())["plant"]
    heavy = folder / "heavy.yaml"
    heavy.write_text("name: vc-heavy\nplant:\n  type: transfer_function\n"
                     f"  num: {[float(v) / 2 for v in spec['num']]}\n  den: {spec['den']}\n"
                     "  output_unit: nm\n  input_unit: A\n")
    exp = folder / "heavy_experiment.yaml"
    exp.write_text(vc.EXPERIMENT.read_text()
                   .replace("references: ../../references.yaml", f"references: {REFERENCES}")
                   .replace("truth: plant.yaml", f"truth: {heavy}")
                   .replace("model: plant.yaml", f"model: {heavy}"))
    camp = folder / "campaign.yaml"
    camp.write_text(f"name: vc-kp\nexperiment: {exp}\ncontrollers:\n  - {vc.PID}\n"
                    f"samples: 1\nseed: 0\nvariants:\n  - controller: {vc.PID}\n"
                    "    lowpass_hz: [800, 600]\n")
    return {"heavy": heavy, "experiment": exp, "campaign": camp, "frf": vc.write_frf(folder)}


def _main_rows(command: str, stage, resolve: bool) -> list[tuple[str, dict]]:
    """(table, first row) of each table that carries the K_p, for ``command`` run on the
    heavier stage (or the FRF) with ``resolve_kp=resolve``."""
    kw = {"resolve_kp": resolve}
    heavy, exp = stage["heavy"], stage["experiment"]
    if command == "bode":
        r = cloc_cli.bode(vc.PID, plant=heavy, harmonics="1", points=40, **kw)
        return [("summary.csv", r.rows()[0])]
    if command == "simulate":
        r = cloc_cli.simulate([vc.PID], reference="step", experiment=exp, **kw)
        return [("metrics.csv", r.rows()[0])]
    if command == "table2":
        r = cloc_cli.table2([vc.PID], experiment=exp, **kw)
        return [("table2.csv", r.rows()[0]), ("metrics.csv", r.rows("metrics.csv")[0])]
    if command == "campaign":
        r = cloc_cli.campaign(stage["campaign"], workers=1, **kw)
        rows = r.rows("variants.csv")  # the listed PID, its variants with lp 800 Hz (the same
        assert len(rows) == 3          # blocks: the same K_p) and lp 600 Hz (another shape)
        other = rows.pop(next(i for i, row in enumerate(rows) if "600" in row["controller"]))
        assert "on plant 'voicecoil'" in other["kp_source"] or resolve
        return [("variants.csv", row) for row in rows]
    if command == "stability":
        r = cloc_cli.check_stability([vc.PID], plant=heavy, samples=2, horizon_s=0.02, **kw)
        return [("summary.csv", r.rows()[0])]
    if command == "stability_frf":
        r = cloc_cli.check_stability([vc.PID], plant=stage["frf"], **kw)
        return [("summary.csv", r.rows()[0])]
    if command == "predict":
        r = cloc_cli.predict([vc.PID], plant=heavy, freq=[80.0], **kw)
        return [("summary.csv", r.rows()[0])]
    if command == "predict_frf":
        r = cloc_cli.predict([vc.PID], plant=stage["frf"], freq=[80.0], **kw)
        return [("summary.csv", r.rows()[0])]
    if command == "export":
        r = cloc_cli.export(vc.PID, plant=heavy, experiment=vc.EXPERIMENT,
                            formats=["json", "c"], **kw)
        (c,) = r.controllers
        data = json.loads(c.files[f"{c.prefix}.json"])["provenance"]
        header = c.files[f"{c.prefix}.h"]
        source = next(line for line in header.splitlines() if "K_p source:" in line)
        return [("summary.csv", r.rows()[0]),
                ("json", {"kp": data["kp"], "kp_unit": data["kp_unit"],
                          "kp_source": data["kp_source"]}),
                ("header", {"kp": data["kp"], "kp_unit": "A/nm",
                            "kp_source": source.split("K_p source:", 1)[1].strip()})]
    raise AssertionError(command)


COMMANDS = ("bode", "simulate", "table2", "campaign", "stability", "stability_frf", "predict",
            "predict_frf", "export")


@pytest.mark.parametrize("command", COMMANDS)
def test_kp_auto_keeps_the_design_plants_kp(command, stage, kp_design):
    """Closed with another plant (or the FRF), the PID keeps the K_p solved on plant.yaml: the
    same number in every command's table (equal to the bode summary on the design plant, bit
    for bit, and to python-control's within 1e-9), and the source says so."""
    own = cloc_cli.bode(vc.PID, harmonics="1", points=40).rows()[0]["kp"]
    assert own == pytest.approx(kp_design, rel=1e-9, abs=0)
    for table, row in _main_rows(command, stage, resolve=False):
        where = f"{command} {table}"
        assert row["kp"] == own, where                     # one K_p, every command
        assert row["kp_unit"] == "A/nm", where
        assert "on plant 'voicecoil'" in row["kp_source"], where
        assert "designed on" in row["kp_source"], where


@pytest.mark.parametrize("command", COMMANDS)
def test_resolve_kp_re_solves_on_the_plant_in_use(command, stage, kp_design):
    """``resolve_kp``: solved on the plant the command closes the loop with (half the gain:
    twice the K_p, as python-control solves it there), and the source says so."""
    heavy = _kp_for_80hz(_plant_tf(0.5))
    assert heavy == pytest.approx(2 * kp_design, rel=1e-12)
    # the FRF (1.5 samples of delay: the same |P|) is sampled at 800 log-spaced points and
    # interpolated between them: its K_p is the physical model's to 1e-5 (3e-6 found)
    frf = 1.0 / abs(complex(_pid_shape_tf()(1j * W_C)) * vc.frequency_response(80.0))
    name = "voicecoil-frf" if command.endswith("_frf") else "vc-heavy"
    for table, row in _main_rows(command, stage, resolve=True):
        where = f"{command} {table}"
        expected, rel = (frf, 1e-5) if name == "voicecoil-frf" else (heavy, 1e-9)
        assert row["kp"] == pytest.approx(expected, rel=rel, abs=0), where
        assert row["kp_unit"] == "A/nm", where
        assert f"on plant {name!r}" in row["kp_source"], where
        assert "re-solved" in row["kp_source"], where


def test_the_kept_and_the_resolved_kp_give_python_controls_crossovers(stage, kp_design):
    """The K_p each command reports is the one its loop ran with: the crossover python-control
    finds for it on the heavier stage equals cloc bode's there (kept: below 80 Hz; resolved:
    80 Hz)."""
    heavy_tf = _plant_tf(0.5)
    kept = cloc_cli.bode(vc.PID, plant=stage["heavy"], harmonics="1", points=40).rows()[0]
    resolved = cloc_cli.bode(vc.PID, plant=stage["heavy"], harmonics="1", points=40,
                             resolve_kp=True).rows()[0]
    assert _crossover_hz(kept["kp"], heavy_tf) == pytest.approx(kept["crossover_hz"], rel=1e-6)
    assert kept["crossover_hz"] < 0.8 * vc.CROSSOVER_HZ
    assert _crossover_hz(resolved["kp"], heavy_tf) == pytest.approx(vc.CROSSOVER_HZ, rel=1e-6)
    assert _crossover_hz(kp_design, _plant_tf()) == pytest.approx(vc.CROSSOVER_HZ, rel=1e-6)


def test_the_loop_runs_with_the_kp_it_reports(stage, kp_design):
    """Not only the column: the simulated loop differs between the kept and the resolved K_p
    (twice the gain), and the kept one equals a loop built with that K_p given as a number."""
    exp = stage["experiment"]
    kept = cloc_cli.simulate([vc.PID], reference="step", experiment=exp).rows()[0]
    resolved = cloc_cli.simulate([vc.PID], reference="step", experiment=exp,
                                 resolve_kp=True).rows()[0]
    ctrl = load_controller(vc.PID)
    numeric = type(ctrl)(ctrl.name, ctrl.blocks, kp=kept["kp"], crossover_hz=80.0,
                         design_plant=ctrl.design_plant)
    again = cloc_cli.simulate([numeric], reference="step", experiment=exp).rows()[0]
    # the number round-trips through A/nm: equal to rounding
    assert again["rms_error_nm"] == pytest.approx(kept["rms_error_nm"], rel=1e-9)
    assert resolved["rms_error_nm"] != pytest.approx(kept["rms_error_nm"], rel=1e-3)
    assert again["kp"] == pytest.approx(kept["kp"], rel=1e-15)
    assert again["kp_source"].startswith("numeric kp")


def test_controller_objects_follow_resolve_kp(stage):
    """A Controller object is loaded by the same loader: ``resolve_kp`` applies to it too."""
    ctrl = load_controller(vc.PID)
    kept = cloc_cli.predict([ctrl], plant=stage["heavy"], freq=[80.0]).rows()[0]
    resolved = cloc_cli.predict([ctrl], plant=stage["heavy"], freq=[80.0],
                                resolve_kp=True).rows()[0]
    assert resolved["kp"] == pytest.approx(2 * kept["kp"], rel=1e-9)
    assert "re-solved" in resolved["kp_source"] and "designed on" in kept["kp_source"]


def test_numeric_kp_is_read_per_the_design_plants_unit_also_with_resolve_kp(tmp_path):
    """A numeric kp (A/nm, the spec's plant) stays that gain when the loop's plant is in um and
    ``resolve_kp`` is given (resolve_kp re-solves kp: auto only)."""
    from cloc_cli.io.loops import load_loops

    spec = yaml.safe_load(vc.PLANT.read_text())["plant"]
    um = tmp_path / "um.yaml"
    um.write_text("name: vc-um\nplant:\n  type: transfer_function\n"
                  f"  num: {[float(v) * 1e-3 for v in spec['num']]}\n  den: {spec['den']}\n"
                  "  output_unit: um\n  input_unit: A\n")
    pid = tmp_path / "pid.yaml"
    pid.write_text(vc.PID.read_text().replace("kp: auto", "kp: 7.5e-6")
                   .replace("plant: plant.yaml", f"plant: {vc.PLANT}"))
    for resolve in (False, True):
        (_, c, p), = load_loops([pid], um, resolve_kp=resolve)
        assert c.gain(p) == pytest.approx(7.5e-6 * 1e9, rel=1e-12)  # A/m
    row = cloc_cli.bode(pid, plant=um, harmonics="1", points=40, resolve_kp=True).rows()[0]
    assert row["kp_unit"] == "A/um" and row["kp"] == pytest.approx(7.5e-3, rel=1e-12)


def test_campaign_variants_keep_the_design_plant_and_resolve_kp_is_in_the_checkpoint_key(stage):
    """Variants of a grid are designed like their base (on its design plant, or re-solved with
    resolve_kp); a campaign run with resolve_kp never resumes chunks of one without."""
    from cloc_cli.api.campaign import load

    kept, resolved = load(stage["campaign"]), load(stage["campaign"], resolve_kp=True)
    assert kept.key != resolved.key
    # re-solving a built campaign is the same campaign as loading its file with resolve_kp:
    # the same checkpoint key (one key line, written by both paths), resumable either way
    assert load(kept, resolve_kp=True).key == resolved.key
    for camp, resolve in ((kept, False), (resolved, True)):
        for entry in camp.controllers:
            assert entry.controller.design_plant.name == "voicecoil", entry.label
            assert entry.controller.resolve_kp is resolve, entry.label
