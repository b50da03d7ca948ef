"""The tuning sweep runs on the one resumable chunk runner (cloc_cli.parallel.run_chunks):
arguments checked by cloc_cli.arguments with their library names, the same result for any
worker count, and a stored chunk that does not fit the sweep said, not silently recomputed."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from cloc_cli.errors import ParameterError
from cloc_cli.io.checkpoints import ChunkStore
from cloc_cli.io.specs import load_tuning_spec
from cloc_cli.tuning.model import build_model
from cloc_cli.tuning.sweep import SweepPlan, checkpoint_key, grid_values, sweep

from .._reliability import write

N2 = """\
kind: cloc
name: runner
alpha: -0.5
beta: 0.9475
n: 2
band_hz: [11.2415, 1124.29]
points: 7
"""


@pytest.fixture(scope="module")
def model(tmp_path_factory):
    return build_model(load_tuning_spec(write(tmp_path_factory.mktemp("s"), "n2.yaml", N2)), 7)


@pytest.mark.parametrize("kwargs,name", [({"workers": 0}, "workers"),
                                         ({"workers": 1.5}, "workers"),
                                         ({"scheduler_timeout_s": -1}, "scheduler_timeout_s")])
def test_sweep_arguments_are_parameter_errors(model, kwargs, name):
    """`workers=0` was a bare ValueError ("workers: ..."); the runner's check names it."""
    with pytest.raises(ParameterError) as info:
        sweep(model, 0.25, top=4, chunk_size=16, **kwargs)
    assert info.value.parameter == name


def test_sweep_chunk_that_does_not_fit_is_warned(model, tmp_path):
    clean = sweep(model, 0.25, top=4, chunk_size=16, workers=2)
    plan = SweepPlan(model.n, grid_values(0.25), 16)
    store = ChunkStore(tmp_path / "ckpt")
    store.open(checkpoint_key(model, plan, 4, True), plan.n_chunks, plan.chunk_range)
    store.save(1, {"index": np.arange(3)})  # a chunk of the right identity, wrong arrays
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        res = sweep(model, 0.25, top=4, chunk_size=16, checkpoints=ChunkStore(tmp_path / "ckpt"))
    assert any("chunk 1" in str(w.message) and "recomputing" in str(w.message) for w in caught)
    assert res.resumed_chunks == 0
    np.testing.assert_array_equal(res.gammas, clean.gammas)
    np.testing.assert_array_equal(res.landscape, clean.landscape)
