"""Guards of the reliability work (issue #10) that also hold on the code before it: what the
new bounds and checks must keep working. The cases that failed before are in
tests/test_reliability_*.py."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from cloc_cli import SpecError, load_plant
from cloc_cli.io.checkpoints import ChunkStore
from cloc_cli.io.specs import load_tuning_spec, load_yaml
from cloc_cli.tuning.model import build_model
from cloc_cli.tuning.sweep import sweep

from .._reliability import TUNE_SMALL, assert_one_error_line, write
from .test_reliability_fuzz import SHIPPED

N2 = TUNE_SMALL.replace("n: 1", "n: 2")
STEP, CHUNK = 0.25, 16  # 81 combinations in 6 chunks


class _Stop(Exception):
    pass


@pytest.fixture(scope="module")
def model(tmp_path_factory):
    spec = write(tmp_path_factory.mktemp("spec"), "n2.yaml", N2.format(name="g"))
    return build_model(load_tuning_spec(spec), 5)


def _interrupted(model, folder, after):
    def progress(done, total):
        if done >= after:
            raise _Stop

    with pytest.raises(_Stop):
        sweep(model, STEP, top=3, checkpoints=ChunkStore(folder), progress=progress,
              chunk_size=CHUNK)


def test_resume_after_interruption_is_identical_and_silent(model, tmp_path):
    folder = tmp_path / "ckpt"
    _interrupted(model, folder, after=3)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # intact chunks: no warning
        resumed = sweep(model, STEP, top=3, checkpoints=ChunkStore(folder), chunk_size=CHUNK)
    assert resumed.resumed_chunks == 3
    clean = sweep(model, STEP, top=3, chunk_size=CHUNK)
    np.testing.assert_array_equal(resumed.objective, clean.objective)
    np.testing.assert_array_equal(resumed.landscape, clean.landscape)


def test_chunks_of_another_sweep_are_not_used(model, tmp_path):
    folder = tmp_path / "ckpt"
    _interrupted(model, folder, after=3)
    other = sweep(model, 0.5, top=3, checkpoints=ChunkStore(folder), chunk_size=CHUNK)
    assert other.resumed_chunks == 0
    np.testing.assert_array_equal(other.objective,
                                  sweep(model, 0.5, top=3, chunk_size=CHUNK).objective)


def test_young_staging_file_of_a_live_run_is_kept(tmp_path, runner, cli_app):
    out = tmp_path / "out"
    spec = write(tmp_path, "t.yaml", TUNE_SMALL.format(name="live"))
    folder = out / "tune" / "live"
    folder.mkdir(parents=True)
    young = folder / ".best.csv.k2j4_9zq.tmp"
    young.write_text("being written")
    res = runner.invoke(cli_app, ["tune", str(spec), "--out", str(out), "--workers", "1"])
    assert res.exit_code == 0, res.output
    assert young.exists()


@pytest.mark.parametrize("text", ["15", "1.5e+1", "1.5e1", "15.0", "'1:30'", "1.5E+1"])
def test_plain_numbers_and_quoted_strings_still_read(text, tmp_path):
    value = load_yaml(write(tmp_path, "c.yaml", f"f_i_hz: {text}\n"))["f_i_hz"]
    assert value == ("1:30" if text.startswith("'") else 15.0)


def test_recursive_alias_in_a_value_is_one_line(tmp_path):
    spec = write(tmp_path, "rec.yaml", "controller:\n  blocks:\n    - type: lowpass1\n"
                 "      f_hz: &x [*x]\n")
    with pytest.raises(SpecError) as err:
        load_yaml(spec)
    assert_one_error_line(f"error: {err.value}", "alias", only=True)


@pytest.mark.parametrize("value", ["[" + "1, " * 60_000 + "1]", "'" + "x" * 200_000 + "'",
                                   "{" + ", ".join(f"k{i}: {i}" for i in range(15_000)) + "}"])
def test_messages_never_render_unbounded_values(value, tmp_path, runner, cli_app):
    spec = write(tmp_path, "v.yaml", "controller:\n  blocks:\n    - type: lowpass1\n"
                 f"      f_hz: {value}\n")
    res = runner.invoke(cli_app, ["bode", str(spec), "--out", str(tmp_path / "out")])
    assert res.exit_code == 2, res.output[-2000:]
    line = assert_one_error_line(res.output, "controller.blocks[0].f_hz", only=True)
    assert len(line) < 400, len(line)


def test_frf_with_both_forms_that_agree_is_read(tmp_path):
    rows = []
    for f in (10.0, 100.0, 1000.0):
        g = 1 / (1j * 2 * np.pi * f) ** 2  # 1/s^2
        rows.append((f, g.real, g.imag, 20 * np.log10(abs(g)), float(np.degrees(np.angle(g)))))
    (tmp_path / "frf.csv").write_text("freq_hz,re,im,mag_db,phase_deg\n" + "".join(
        ",".join(repr(float(v)) for v in r) + "\n" for r in rows))
    plant = load_plant(write(tmp_path, "p.yaml", "plant:\n  type: frf\n  file: frf.csv\n"))
    w = 2 * np.pi * np.array([100.0])
    # at a measured point the interpolation is exact up to rounding (rtol 1e-9)
    np.testing.assert_allclose(plant.frequency_response(w), 1 / (1j * w) ** 2, rtol=1e-9)


def test_package_api_still_resolves():
    """The lazy package root keeps every public name (``from cloc_cli import X``)."""
    import cloc_cli

    for name in cloc_cli.__all__:
        assert getattr(cloc_cli, name) is not None, name
    with pytest.raises(AttributeError):
        cloc_cli.no_such_name  # noqa: B018


@pytest.mark.parametrize("spec", SHIPPED, ids=[f"{p.parent.name}/{p.name}" for p, _ in SHIPPED])
def test_every_shipped_spec_loads(spec):
    """The fuzz bounds leave every real spec loadable."""
    path, loader = spec
    assert loader(path) is not None
