"""CSV cells that name a file do not depend on where the checkout is (identical inputs give
byte-identical CSVs): `make paper`'s tune summaries held the absolute path of the clone."""

from __future__ import annotations

from pathlib import Path

from cloc_cli.io.artifacts import shown_path


def test_a_path_inside_the_working_folder_is_shown_relative(tmp_path, monkeypatch):
    (tmp_path / "configs").mkdir()
    spec = tmp_path / "configs" / "experiment.yaml"
    spec.write_text("x: 1\n")
    monkeypatch.chdir(tmp_path)
    assert shown_path(spec) == "configs/experiment.yaml"
    assert shown_path(Path("configs") / "experiment.yaml") == "configs/experiment.yaml"


def test_a_path_outside_the_working_folder_is_shown_as_given(tmp_path, monkeypatch):
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    monkeypatch.chdir(tmp_path / "a")
    outside = tmp_path / "b" / "plant.yaml"
    assert shown_path(outside) == str(outside)


def test_the_default_stage_experiment_is_shown_relative_to_the_project():
    from cloc_cli.api.tune import load_stage

    class _NoExperiment:
        experiment_path = None

    _, shown, named = load_stage(_NoExperiment())
    assert not named and str(shown) == "configs/experiments/spyder.yaml"
