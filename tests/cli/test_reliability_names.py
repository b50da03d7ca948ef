"""Issue #10 item 1 (+ the long name of item 8): artifact and checkpoint paths come from one
sanitiser that never yields ``.``, ``..``, an empty or an over-long name and never merges two
distinct names; no command deletes anything it did not create."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

from .._reliability import CONTROLLER, TUNE_CGLP, TUNE_SMALL, write


def _tune(runner, app, spec, out, *extra):
    return runner.invoke(app, ["tune", str(spec), "--out", str(out), "--workers", "1", *extra])


def _all_files(folder: Path) -> set[str]:
    return {str(p.relative_to(folder)) for p in folder.rglob("*")}


@pytest.mark.parametrize("name", ["..", ".", "../escape"])  # more: tests/io (safe_name)
def test_tune_name_cannot_leave_its_folder_or_touch_user_files(name, tmp_path, runner, cli_app):
    """``name: ".."`` used to write into ``OUT/`` itself, overwrite ``OUT/best.csv`` and delete
    a user's ``OUT/checkpoint/``."""
    out = tmp_path / "out"
    (out / "checkpoint").mkdir(parents=True)
    (out / "checkpoint" / "mine.txt").write_text("precious")
    (out / "best.csv").write_text("mine\n")
    (out / "tune" / "checkpoint").mkdir(parents=True)
    (out / "tune" / "checkpoint" / "mine.txt").write_text("precious")
    spec = write(tmp_path, "t.yaml", TUNE_SMALL.format(name=f'"{name}"'))
    res = _tune(runner, cli_app, spec, out)
    assert res.exit_code == 0, res.output
    assert (out / "checkpoint" / "mine.txt").read_text() == "precious"
    assert (out / "tune" / "checkpoint" / "mine.txt").read_text() == "precious"
    assert (out / "best.csv").read_text() == "mine\n"
    folders = [p for p in (out / "tune").iterdir() if p.name != "checkpoint"]
    assert len(folders) == 1, folders
    folder = folders[0]
    assert folder.name not in ("", ".", "..") and not folder.name.startswith(".")
    assert (folder / "best.csv").is_file() and (folder / "tuned.yaml").is_file()


@pytest.mark.parametrize("name", ["..", "."])
def test_bode_dot_names_give_no_hidden_files(name, tmp_path, runner, cli_app):
    spec = write(tmp_path, "c.yaml", CONTROLLER.format(name=f'"{name}"'))
    out = tmp_path / "out"
    res = runner.invoke(cli_app, ["bode", "--no-figures",
                                  str(spec), "--freq", "100", "--out", str(out)])
    assert res.exit_code == 0, res.output
    hidden = [p for p in (out / "bode").iterdir() if p.name.startswith(".")]
    assert not hidden, hidden


def test_all_unicode_names_do_not_collide(tmp_path, runner, cli_app):
    """Two specs named only in non-ASCII letters used to both become ``spec``."""
    a = write(tmp_path, "a.yaml", CONTROLLER.format(name="Привет"))
    b = write(tmp_path, "b.yaml", CONTROLLER.format(name="Мир"))
    out = tmp_path / "out"
    res = runner.invoke(cli_app, ["bode", "--no-figures",
                                  str(a), str(b), "--freq", "100", "--out", str(out)])
    assert res.exit_code == 0, res.output
    csvs = sorted(p.name for p in (out / "bode").glob("*.csv") if p.name != "summary.csv")
    assert len(csvs) == 2 and csvs[0] != csvs[1], csvs
    with open(out / "bode" / "summary.csv", newline="") as fh:
        names = [row["name"] for row in csv.DictReader(fh)]
    assert names == ["Привет", "Мир"]  # display names in CSVs, file-safe only in file names


def test_all_unicode_tune_names_get_distinct_folders(tmp_path, runner, cli_app):
    out = tmp_path / "out"
    for i, name in enumerate(["調整", "チューニング"]):
        spec = write(tmp_path, f"t{i}.yaml", TUNE_CGLP.format(name=name))
        res = _tune(runner, cli_app, spec, out)
        assert res.exit_code == 0, res.output
    folders = sorted(p.name for p in (out / "tune").iterdir())
    assert len(folders) == 2, folders


def test_300_character_tune_name(tmp_path, runner, cli_app):
    """Item 8: a 300-character name gave an ENAMETOOLONG traceback; two long names that share
    their first 250 characters must still get distinct folders."""
    out = tmp_path / "out"
    for i, tail in enumerate("ab"):
        spec = write(tmp_path, f"t{i}.yaml", TUNE_CGLP.format(name="x" * 299 + tail))
        res = _tune(runner, cli_app, spec, out)
        assert res.exit_code == 0, res.output
    folders = sorted(p.name for p in (out / "tune").iterdir())
    assert len(folders) == 2, folders
    assert all(len(f.encode()) <= 120 for f in folders), folders


def test_tune_deletes_only_what_it_created(tmp_path, runner, cli_app):
    """Clearing the checkpoints used to ``rmtree`` the folder, with whatever else was in it;
    after a run nothing of cloc's checkpointing is left, and nothing else is gone."""
    out = tmp_path / "out"
    spec = write(tmp_path, "t.yaml", TUNE_SMALL.format(name="keep"))
    res = _tune(runner, cli_app, spec, out)
    assert res.exit_code == 0, res.output
    folder = next((out / "tune").iterdir())
    assert not (folder / "checkpoint").exists(), _all_files(folder)
    ckpt = folder / "checkpoint"
    ckpt.mkdir()
    (ckpt / "notes.txt").write_text("mine")
    (ckpt / "chunk_mine.npz").write_bytes(b"not cloc's")
    (ckpt / "chunk_00000000.npz").mkdir()  # a folder where cloc's chunk would go
    before = _all_files(out)
    res = _tune(runner, cli_app, spec, out)
    assert res.exit_code == 0, res.output
    assert (ckpt / "notes.txt").read_text() == "mine"
    assert (ckpt / "chunk_mine.npz").read_bytes() == b"not cloc's"
    assert _all_files(out) == before
