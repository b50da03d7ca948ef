"""Issue #10 items 5-6: every checkpoint chunk carries and is checked against its identity and
a checksum (anything else is recomputed with a warning), and stale staging files of a killed
run are removed by a later run (only files of cloc's own staging pattern)."""

from __future__ import annotations

import os
import shutil
import time
import warnings

import numpy as np
import pytest

from cloc_cli import ClocError
from cloc_cli.io.checkpoints import ChunkStore
from cloc_cli.io.specs import load_tuning_spec
from cloc_cli.tuning.model import build_model
from cloc_cli.tuning.sweep import sweep

from ._reliability import TUNE_SMALL, write

N2 = """\
kind: cloc
name: ckpt
alpha: -0.5
beta: 0.9475
n: 2
band_hz: [11.2415, 1124.29]
points: 7
"""
STEP = 0.25  # 9 values per axis: 81 combinations
CHUNK = 16   # 6 chunks


class _Stop(Exception):
    pass


@pytest.fixture(scope="module")
def model(tmp_path_factory):
    spec = write(tmp_path_factory.mktemp("spec"), "n2.yaml", N2)
    return build_model(load_tuning_spec(spec), 7)


def _interrupted(model, folder, after: int):
    """A sweep stopped after ``after`` chunks (as by a kill), leaving its checkpoints."""
    def progress(done, total):
        if done >= after:
            raise _Stop

    with pytest.raises(_Stop):
        sweep(model, STEP, top=4, checkpoints=ChunkStore(folder), progress=progress,
              chunk_size=CHUNK)


def _same(a, b):
    np.testing.assert_array_equal(a.gammas, b.gammas)
    np.testing.assert_array_equal(a.objective, b.objective)
    np.testing.assert_array_equal(a.landscape, b.landscape)


def _chunk_files(folder):
    return sorted(p for p in folder.iterdir() if p.name.startswith("chunk_"))


@pytest.mark.parametrize("damage", ["empty", "directory", "copied", "truncated", "garbage",
                                    "flipped_byte"])
def test_damaged_chunk_is_recomputed_with_a_warning(damage, model, tmp_path):
    """A 0-byte chunk made every resume fail (``Aborted.``, exit 1), a directory in its place
    gave an ``IsADirectoryError`` traceback, and a valid chunk copied over another was accepted
    silently (wrong results)."""
    clean = sweep(model, STEP, top=4, chunk_size=CHUNK)
    folder = tmp_path / "ckpt"
    _interrupted(model, folder, after=4)
    files = _chunk_files(folder)
    assert len(files) >= 4, files
    victim = files[2]
    if damage == "empty":
        victim.write_bytes(b"")
    elif damage == "directory":
        victim.unlink()
        victim.mkdir()
    elif damage == "copied":
        shutil.copyfile(files[0], victim)
    elif damage == "truncated":
        victim.write_bytes(victim.read_bytes()[:-40])
    elif damage == "garbage":
        victim.write_bytes(os.urandom(300))
    else:
        data = bytearray(victim.read_bytes())
        data[len(data) // 2] ^= 0x01
        victim.write_bytes(bytes(data))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        resumed = sweep(model, STEP, top=4, checkpoints=ChunkStore(folder), chunk_size=CHUNK)
    # a ClocWarning naming the chunk (the CLI prints it as one "warning: ..." line)
    messages = [str(w.message) for w in caught if w.category.__name__ == "ClocWarning"]
    assert any(m.startswith(f"checkpoint {victim}") and "recomputing" in m
               for m in messages), messages
    _same(resumed, clean)
    assert resumed.resumed_chunks == len(files) - 1
    if damage == "directory":
        assert victim.is_dir()  # not ours to delete


def test_unwritable_checkpoint_is_one_error_line(model, tmp_path):
    """A file where the checkpoint folder should be is a ClocError, not an OSError."""
    (tmp_path / "ckpt").write_text("a file")
    with pytest.raises(ClocError, match="checkpoint"):
        sweep(model, STEP, top=4, checkpoints=ChunkStore(tmp_path / "ckpt"), chunk_size=CHUNK)


def test_stale_staging_files_are_removed_by_a_later_run(tmp_path, runner, cli_app):
    """A kill while staging leaves ``.<file>.<random>.tmp`` beside the destination; a later
    successful run removes those (and only those: a user's own ``.notes.tmp`` stays)."""
    out = tmp_path / "out"
    spec = write(tmp_path, "t.yaml", TUNE_SMALL.format(name="stale"))
    res = runner.invoke(cli_app, ["tune", str(spec), "--out", str(out), "--workers", "1"])
    assert res.exit_code == 0, res.output
    folder = out / "tune" / "stale"
    old = time.time() - 3 * 3600
    stale = [folder / ".best.csv.k2j4_9zq.tmp", folder / ".landscape.npz.abcdefgh.tmp"]
    mine = [folder / ".notes.tmp", folder / "best.csv.tmp", folder / ".best.csv.tmp",
            folder / ".best.csv.short.tmp.bak"]
    for p in stale + mine:
        p.write_text("x")
        os.utime(p, (old, old))
    res = runner.invoke(cli_app, ["tune", str(spec), "--out", str(out), "--workers", "1"])
    assert res.exit_code == 0, res.output
    assert not [p for p in stale if p.exists()]
    assert all(p.exists() for p in mine)




def test_campaign_chunk_that_does_not_fit_is_said_not_silently_recomputed(tmp_path):
    """The campaign recomputed a stored chunk whose arrays did not fit without a word (the
    sweep warned); both go through the one runner now, which says so."""
    from cloc_cli.api.campaign import campaign, load
    from cloc_cli.simulation.campaign import RUN_FIELDS

    from ._reliability import CONFIGS

    camp = load(None, controllers=[CONFIGS / "controllers" / "pid.yaml"],
                experiment=CONFIGS / "experiments" / "spyder.yaml", samples=1)
    folder = tmp_path / "ckpt"
    clean = campaign(camp, workers=1)
    store = ChunkStore(folder)
    store.open(camp.key, camp.n_chunks, camp.chunk_range)
    store.save(0, {"runs": np.zeros((1, 4, len(RUN_FIELDS) + 1)), "status": np.zeros((1, 4)),
                   "design": np.zeros((1, 8)), "tasks": np.arange(1)})
    res = campaign(camp, workers=1, checkpoint_dir=folder)
    assert res.resumed_chunks == 0
    assert any("chunk 0" in w and "recomputing" in w for w in res.warnings), res.warnings
    np.testing.assert_array_equal(res.runs.runs, clean.runs.runs)
