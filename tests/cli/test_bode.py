"""`cloc bode`: the library function :func:`cloc_cli.api.bode.bode` (physics, tables, figures) and
the CLI (options, messages, files). The CLI runs in-process (typer's runner), figures are built
only where they are under test, and the five paper loops are computed once per module."""

from __future__ import annotations

import csv
import io

import numpy as np
import pytest

from cloc_cli.api.bode import FIGURE_POINTS, bode
from cloc_cli.io.artifacts import csv_text
from cloc_cli.io.specs import load_controller, load_plant
from cloc_cli.model.df import describing_function

from .. import _voicecoil as vc
from .._fixtures import no_render  # noqa: F401 (fixture)
from ..conftest import CONFIGS, PAPER_SPECS, PLANT


def _rows(path):
    with path.open() as fh:
        return list(csv.DictReader(fh))


def _table(result, name):
    """A table of ``result`` as the CSV text it is written as, read back as dicts."""
    t = result.tables()[name]
    return list(csv.DictReader(io.StringIO(csv_text(t.columns, t.rows))))


@pytest.fixture(scope="module")
def paper():
    """The five paper loops on the Spyder, 80 points, harmonics 1 and 3."""
    return bode(PAPER_SPECS, plant=PLANT, harmonics="1,3", points=80)


@pytest.fixture(scope="module")
def heavier_plant(tmp_path_factory):
    """The voice-coil stage with half the motor constant (a plant the controllers were not
    designed on): |P| halves at every frequency."""
    import yaml

    spec = yaml.safe_load(vc.PLANT.read_text())["plant"]
    folder = tmp_path_factory.mktemp("heavy")
    path = folder / "heavy.yaml"
    path.write_text("name: vc-heavy\nplant:\n  type: transfer_function\n"
                    f"  num: {[float(v) / 2 for v in spec['num']]}\n  den: {spec['den']}\n"
                    "  output_unit: nm\n  input_unit: A\n")
    return path


# ----------------------------------------------------------------------------- library


def test_cascade3_exact_frequency_controller_rows_only():
    spec = CONFIGS / "examples" / "cascade3.yaml"
    result = bode(spec, freq_hz=150, harmonics=(1, 3))
    rows = _table(result, "cascade3.csv")
    assert [(r["freq_hz"], r["harmonic"], r["loop"]) for r in rows] == [
        ("150.0", "1", "controller"), ("150.0", "3", "controller")]
    expected = describing_function(load_controller(spec).compile(), [2 * np.pi * 150],
                                   (1, 3)).values[0]
    for r, g in zip(rows, expected, strict=True):
        assert complex(float(r["re"]), float(r["im"])) == pytest.approx(g, rel=1e-15)
        assert float(r["mag_db"]) == pytest.approx(20 * np.log10(abs(g)), rel=1e-13)
        assert float(r["phase_deg"]) == pytest.approx(np.degrees(np.angle(g)), abs=1e-10)
        assert len(r["re"].lstrip("-").replace(".", "").lstrip("0")) >= 10  # full precision
    summary = result.rows()
    assert summary[0]["name"] == "cascade3" and summary[0]["kp"] == 1.0
    assert summary[0]["crossover_hz"] is None  # no plant, no crossover
    assert summary[0]["kp_source"] == "numeric kp in the spec"
    assert "open_loop.png" not in result.files()  # no plant, no open loop


def test_freq_is_written_as_given():
    """Issue 22 item 12: ``--freq 30`` wrote 29.999999999999996 (2 pi 30 / (2 pi))."""
    result = bode(PAPER_SPECS[0], freq_hz=[30.0, 0.3, 7e3], harmonics=(1,))
    freqs = {float(r["freq_hz"]) for r in _table(result, "PID.csv")}
    assert freqs == {30.0, 0.3, 7e3}
    assert {r["freq_hz"] for r in _table(result, "PID.csv")} == {"30.0", "0.3", "7000.0"}


def test_paper_controllers_summary_and_open_loop(paper):
    summary = {r["name"]: r for r in paper.rows()}
    assert list(summary) == ["PID", "CgLp-PID (GFORE)", "CgLp-PI (GSORE)", "CLOC-PI 1",
                             "CLOC-PI 2"]
    for row in summary.values():
        assert row["crossover_hz"] == pytest.approx(150.0, abs=1e-6)  # issue: 0.01 Hz
        assert 0 < row["phase_margin_deg"] < 90
        assert "'spyder'" in row["kp_source"] and "designed on" in row["kp_source"]
    assert summary["PID"]["third_harmonic_ratio_db"] is None  # linear: no third harmonic
    assert summary["CLOC-PI 1"]["third_harmonic_ratio_db"] < 0
    assert any("CLOC-PI 1: the base linear closed loop is unstable" in w
               for w in paper.warnings)
    rows = _table(paper, "CLOC-PI_1.csv")
    assert len(rows) == 80 * 2 * 2  # frequencies x harmonics x {controller, open_loop}
    ctrl = {(r["freq_hz"], r["harmonic"]): r for r in rows if r["loop"] == "controller"}
    ol = [r for r in rows if r["loop"] == "open_loop"]
    plant = load_controller(PAPER_SPECS[3]).plant
    for r in ol[::17]:
        c = ctrl[(r["freq_hz"], r["harmonic"])]
        w = 2 * np.pi * float(r["freq_hz"]) * int(r["harmonic"])
        p = plant.frequency_response(np.array([w]))[0] / 1e-6  # um/command, as in the spec
        g_ol = complex(float(r["re"]), float(r["im"]))
        g_c = complex(float(c["re"]), float(c["im"]))  # command/um (value_unit)
        assert c["value_unit"] == "command/um" and r["value_unit"] == "1"
        assert g_ol == pytest.approx(g_c * p, rel=1e-12)
    assert set(paper.files()) >= {"open_loop.png", "third_harmonic.png", "PID.png",
                                  "complex_order_CLOC-PI_1.png", "complex_order_CLOC-PI_2.png",
                                  "plant_spyder.png", "summary.csv", "CLOC-PI_2.csv"}
    assert repr(paper).startswith("BodeResult(5 controllers") and "\n" not in repr(paper)


def test_summary_comes_from_dense_grid_whatever_freq_asks():
    spec = PAPER_SPECS[0]
    a = bode(spec, freq_hz=7).rows()
    b = bode(spec, points=50).rows()
    assert a == b


def test_outputs_are_deterministic():
    spec = CONFIGS / "examples" / "cloc_n2.yaml"
    a, b = (bode(spec, points=40).tables() for _ in range(2))
    for name in ("cloc-n2-example.csv", "summary.csv"):
        assert csv_text(a[name].columns, a[name].rows) == csv_text(b[name].columns, b[name].rows)


def test_phase_branch_does_not_depend_on_requested_frequencies():
    """The PID open loop is at about -238 deg near 5 kHz on the unwrapped curve; asking for that
    frequency alone must give the same branch, not the wrapped +122 deg."""
    spec = PAPER_SPECS[0]
    rows = [r for r in _table(bode(spec, harmonics="1"), "PID.csv") if r["loop"] == "open_loop"]
    row = min(rows, key=lambda r: abs(float(r["freq_hz"]) - 5000.0))
    one = [r for r in _table(bode(spec, harmonics="1", freq_hz=float(row["freq_hz"])), "PID.csv")
           if r["loop"] == "open_loop"]
    assert float(one[0]["phase_deg"]) == pytest.approx(float(row["phase_deg"]), abs=1e-9)
    assert float(row["phase_deg"]) < -180.0


def test_kp_auto_is_kept_on_another_plant_unless_resolved(heavier_plant):
    """Issue 19 item 5: a controller designed on the voice-coil stage keeps its K_p when the
    loop is closed with another plant (it was re-solved for that plant, a different
    controller); ``resolve_kp`` re-solves it, and ``kp_source`` says which."""
    own = bode(vc.PID, harmonics="1").rows()[0]
    kept = bode(vc.PID, plant=heavier_plant, harmonics="1").rows()[0]
    resolved = bode(vc.PID, plant=heavier_plant, harmonics="1", resolve_kp=True).rows()[0]
    assert own["crossover_hz"] == pytest.approx(vc.CROSSOVER_HZ, rel=1e-9)
    assert kept["kp"] == pytest.approx(own["kp"], rel=1e-12, abs=0)  # A/nm, the design plant's K_p
    assert kept["kp_unit"] == own["kp_unit"] == "A/nm"
    assert kept["crossover_hz"] < 0.9 * vc.CROSSOVER_HZ  # half the plant gain: lower crossover
    assert "'voicecoil'" in kept["kp_source"] and "designed on" in kept["kp_source"]
    assert resolved["crossover_hz"] == pytest.approx(vc.CROSSOVER_HZ, rel=1e-9)
    assert resolved["kp"] == pytest.approx(2 * own["kp"], rel=1e-9, abs=0)
    assert "'vc-heavy'" in resolved["kp_source"] and "re-solved" in resolved["kp_source"]
    # every command loads its specs through load_specs: the same rule there
    from cloc_cli.cli._common import load_specs

    (_, c, p), = load_specs([vc.PID], heavier_plant)
    assert c.gain(p) == pytest.approx(own["kp"] * 1e9, rel=1e-12)  # per metre inside
    (_, c, p), = load_specs([vc.PID], heavier_plant, resolve_kp=True)
    assert c.gain(p) == pytest.approx(2 * own["kp"] * 1e9, rel=1e-9)


def test_numeric_kp_is_read_per_the_design_plants_unit(tmp_path, heavier_plant):
    """A numeric K_p copied from a summary (A/nm) gives the same loop: read per the unit of the
    spec's own plant, whatever plant closes the loop."""
    own = bode(vc.PID, harmonics="1").rows()[0]
    text = vc.PID.read_text().replace("kp: auto", f"kp: {own['kp']!r}")
    (tmp_path / "pid.yaml").write_text(text.replace("plant: plant.yaml",
                                                    f"plant: {vc.PLANT}"))
    numeric = bode(tmp_path / "pid.yaml", harmonics="1").rows()[0]
    assert numeric["crossover_hz"] == pytest.approx(vc.CROSSOVER_HZ, rel=1e-9)
    assert numeric["kp_source"] == "numeric kp in the spec (A/nm)"


def test_pid_only_bode_writes_no_third_harmonic_figure():
    """Issue 19 item 12: a PID-only run wrote an empty third_harmonic.png with made-up axes."""
    result = bode(vc.PID, harmonics="1,3", points=60)
    assert "open_loop.png" in result.files()
    assert "third_harmonic.png" not in result.files()


@pytest.mark.parametrize("name", ["summary", "open_loop", "Summary", "plant_voicecoil"])
def test_a_spec_named_like_an_output_is_refused_before_computing(tmp_path, name, monkeypatch):
    """Issue 22 item 1: a PID named ``summary`` replaced the DF CSV by the summary ("wrote 6
    files", 5 existed); refused up front, before any DF is computed."""
    import cloc_cli.analysis.bode as analysis_bode

    spec = tmp_path / "pid.yaml"
    spec.write_text(vc.PID.read_text().replace("name: VC PID", f"name: {name}")
                    .replace("plant: plant.yaml", f"plant: {vc.PLANT}"))

    def boom(*a, **k):
        raise AssertionError("computed before refusing")

    monkeypatch.setattr(analysis_bode, "bode_data", boom)
    from cloc_cli.errors import SpecError

    with pytest.raises(SpecError, match="twice"):
        bode(spec)


# ----------------------------------------------------------------------------- figures


def _titles(fig):
    return [a.get_title() for a in fig.axes if a.get_title()]


def test_paper_figure_numbers_only_for_the_papers_loops(paper):
    """Issue 19 item 11: "Fig. 6/7/9" titled the figures of any plant."""
    own = bode(vc.CONTROLLERS, harmonics="1,3", points=60)
    arts_own, arts_paper = own.artifacts(), paper.artifacts()
    for name in ("open_loop.png", "third_harmonic.png", "plant_voicecoil.png"):
        assert not any("Fig." in t for t in _titles(arts_own[name].payload())), name
    assert any("Fig. 7" in t for t in _titles(arts_paper["open_loop.png"].payload()))
    assert any("Fig. 9" in t for t in _titles(arts_paper["third_harmonic.png"].payload()))


def test_open_loop_figure_marks_crossover_and_margins():
    """Issue 19 item 13: crossover, phase margin and gain margin drawn, not only PM in the
    legend."""
    result = bode(vc.PID, harmonics="1", points=100)
    s = result.summaries[0]
    fig = result.plot()
    ax_mag, ax_ph = fig.axes[:2]
    labels = [t.get_text() for t in ax_mag.get_legend().get_texts()]
    assert any("PM" in t and "GM" in t and "f_c" in t for t in labels), labels
    dots = [line for line in ax_mag.get_lines() if line.get_marker() == "o"]
    assert any(np.allclose(line.get_xdata(), [s.crossover_hz])
               and np.allclose(line.get_ydata(), [0.0]) for line in dots)
    bars = [line for line in ax_mag.get_lines() if len(line.get_xdata()) == 2
            and np.allclose(line.get_xdata(), s.gain_margin_freq_hz)]
    assert bars and np.allclose(sorted(bars[0].get_ydata()), [-s.gain_margin_db, 0.0])
    pm_bars = [line for line in ax_ph.get_lines() if len(line.get_xdata()) == 2
               and np.allclose(line.get_xdata(), s.crossover_hz)]
    assert pm_bars and np.ptp(pm_bars[0].get_ydata()) == pytest.approx(s.phase_margin_deg,
                                                                       abs=1e-6)


def test_plant_figure_overlays_the_design_model_on_the_frf(tmp_path):
    frf = vc.write_frf(tmp_path)
    result = bode(vc.PID, plant=frf, harmonics="1", points=60)
    fig = result.artifacts()["plant_voicecoil-frf.png"].payload()
    labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert labels == ["voicecoil-frf (measured FRF)", "voicecoil (model)"]


def test_figures_draw_at_most_what_a_figure_shows():
    """Issue 23: figures from as many points as a figure can show, not every grid point."""
    result = bode(PAPER_SPECS[0], harmonics="1", points=5000)
    assert len(result.rows("PID.csv")) == 2 * 5000
    fig = result.plot()
    assert max(len(line.get_xdata()) for line in fig.axes[0].get_lines()) <= FIGURE_POINTS


def test_describing_function_response_plots_in_one_call():
    """The python-control-like way to plot a DF (the model layer no longer reaches plotting)."""
    import cloc_cli.api.bode as api

    ctrl = load_controller(PAPER_SPECS[3])
    omega = 2 * np.pi * np.logspace(0, 4, 50)
    resp = api.describing_function_response(ctrl, omega, (1, 3))
    assert resp.magnitude.shape == (50, 2)
    assert resp.plot().axes[0].get_lines()
    ol = api.describing_function_response(ctrl, omega, (1, 3), plant=ctrl.plant)
    assert ol.unit == "1"


# ----------------------------------------------------------------------------- CLI


def test_cli_writes_what_it_says_with_figures(tmp_path, runner, cli_app):
    args = ["bode", str(PAPER_SPECS[0]), str(PAPER_SPECS[3]), "--plant", str(PLANT),
            "--points", "60", "--harmonics", "1,3", "--out", str(tmp_path)]
    result = runner.invoke(cli_app, args)
    assert result.exit_code == 0, result.output
    out = tmp_path / "bode"
    written = sorted(p.name for p in out.iterdir())
    assert f"wrote {len(written)} files to" in result.output
    for name in ("open_loop.png", "third_harmonic.png", "complex_order_CLOC-PI_1.png",
                 "PID.png", "plant_spyder.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert (out / name).stat().st_size > 10_000
    assert "CLOC-PI 1" in result.output and "PM [deg]" in result.output
    # the K_p line has the form of every command's (value, unit, source), from summary.csv
    for row in _rows(out / "summary.csv"):
        line = f"K_p of {row['name']}: {float(row['kp']):.6g} {row['kp_unit']} ({row['kp_source']})"
        assert line in result.output.splitlines()
    assert "K_p of PID: 0.118851 command/um (kp: auto at 150 Hz on plant 'spyder'" in result.output
    assert "CLOC-PI 1: the base linear closed loop is unstable" in result.output


@pytest.mark.usefixtures("no_render")
def test_cli_no_figures_and_resolve_kp(tmp_path, runner, cli_app):
    frf = vc.write_frf(tmp_path)
    result = runner.invoke(cli_app, ["bode", str(vc.PID), "--plant", str(frf), "--no-figures",
                                     "--resolve-kp", "--points", "50", "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    written = sorted(p.name for p in (tmp_path / "bode").iterdir())
    assert written == ["VC_PID.csv", "summary.csv"]
    assert "wrote 2 files" in result.output
    assert "re-solved" in _rows(tmp_path / "bode" / "summary.csv")[0]["kp_source"]


@pytest.mark.parametrize("name", ["summary", "open_loop"])
def test_cli_name_collision_one_line_exit_2_nothing_written(tmp_path, runner, cli_app, name):
    spec = tmp_path / "pid.yaml"
    spec.write_text(vc.PID.read_text().replace("name: VC PID", f"name: {name}")
                    .replace("plant: plant.yaml", f"plant: {vc.PLANT}"))
    result = runner.invoke(cli_app, ["bode", str(spec), "--out", str(tmp_path / "o")])
    assert result.exit_code == 2
    lines = result.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and "twice" in lines[0], lines
    assert not (tmp_path / "o" / "bode").exists() or not any((tmp_path / "o" / "bode").iterdir())


@pytest.mark.parametrize("args, flag", [
    (["--freq", "0"], "--freq"), (["--freq", "nan"], "--freq"),
    (["--harmonics", "1,x"], "--harmonics"), (["--harmonics", "0"], "--harmonics"),
    (["--points", "1"], "--points"), (["--points", "2000000"], "--points"),
    (["--fmin", "10", "--fmax", "1"], "--fmin/--fmax"),
    (["--points", "900000", "--harmonics", "1,3,5,7,9,11,13,15,17,19,21"],
     "--points/--harmonics"),
])
def test_cli_bad_options_name_the_option(tmp_path, runner, cli_app, args, flag):
    result = runner.invoke(cli_app, ["bode", str(PAPER_SPECS[3]), *args,
                                     "--out", str(tmp_path)])
    assert result.exit_code == 2, result.output
    lines = result.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"error: {flag}:"), lines
    assert not (tmp_path / "bode").exists()


def test_summary_table_readable_at_80_columns(capsys):
    """Issue 19 item 10: at 80 columns the table broke into 4-character columns; now it is
    split into tables that fit, each cell whole, every column shown."""
    from cloc_cli.cli._common import print_table
    from cloc_cli.io.formats.bode import summary_row, summary_table

    result = bode(vc.CONTROLLERS, harmonics="1,3", points=40)
    columns, table = summary_table([summary_row(d) for d in result.data])
    print_table("cloc bode: DF loop summary (columns of summary.csv)", columns, table, width=80)
    text = capsys.readouterr().out
    assert max(len(line) for line in text.splitlines()) <= 80
    for col in columns:
        assert col in text, col  # every header whole on one line
    for row in table:
        assert row[0] in text and f"{row[3]:.6g}" in text
    assert len(table) == 3 and load_plant(vc.PLANT).name == "voicecoil"


def test_bad_spec_and_option_are_refused_before_scipy_and_control(tmp_path):
    """Issue 23 goal 1: a spec with a bad value (and a bad option) is refused before the
    computation modules (scipy, python-control, numba, matplotlib) are imported; the model
    imports no python-control (a process test: imports are per process)."""
    import subprocess
    import sys

    from .._reliability import ROOT

    bad = tmp_path / "bad.yaml"
    bad.write_text((CONFIGS / "controllers" / "cloc_pi_1.yaml").read_text()
                   .replace("crossover_hz: 150", "crossover_hz: -150")
                   .replace("plant: ../plant/spyder.yaml", f"plant: {PLANT}"))
    code = f"""
import sys
from typer.testing import CliRunner
from cloc_cli.cli import app
for args in (["bode", {str(bad)!r}], ["bode", {str(PAPER_SPECS[0])!r}, "--harmonics", "0"]):
    res = CliRunner().invoke(app, [*args, "--out", {str(tmp_path / "o")!r}])
    assert res.exit_code == 2, res.output
heavy = sorted(m for m in ("scipy", "control", "numba", "matplotlib") if m in sys.modules)
assert not heavy, heavy
import cloc_cli.model.controller, cloc_cli.model.plant, cloc_cli.analysis.loop
assert "control" not in sys.modules
print("ok")
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120, cwd=ROOT, env={**__import__("os").environ,
                                                     "PYTHONPATH": str(ROOT)})
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr[-2000:]
