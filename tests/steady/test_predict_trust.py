"""Numbers of ``cloc predict`` a user can trust (issue 19 item 1) and bounded work (issue 22
items 1, 4, 7), on the voice-coil stage and the paper's loops."""

from __future__ import annotations

import importlib

import numpy as np
import pytest

from cloc_cli.api.predict import predict
from cloc_cli.errors import ParameterError, SpecError
from cloc_cli.io.specs import load_controller, load_plant
from cloc_cli.model.closedloop import close_loop
from cloc_cli.steady.flow import Flow
from cloc_cli.steady.orbit import _consistent, _energy
from cloc_cli.steady.validation import validate_steady_state

from .. import _voicecoil as vc
from ..conftest import CONFIGS

hosisf_module = importlib.import_module("cloc_cli.steady.hosisf")  # the module, not the function
TWO_PI = 2 * np.pi
PAPER = ("pid", "cglp_pid", "cglp_pi", "cloc_pi_1", "cloc_pi_2")


def test_linear_loop_rms_is_s_over_root_two_on_the_voice_coil_stage():
    """A PID is linear: RMS error per unit = |S(jw)| / sqrt(2) at every grid frequency, the
    higher harmonics exactly 0 (not -190 dB of rounding)."""
    res = predict([vc.PID], points=50)
    pr = res.predictions[0]
    assert np.all(pr.method == "exact")
    np.testing.assert_allclose(pr.rms_error, np.abs(pr.linear_sensitivity) / np.sqrt(2),
                               rtol=1e-9)
    assert np.all(pr.harmonic(3) == 0) and np.all(pr.harmonic(5) == 0)
    row = res.rows(f"{res.loops[0].file_name}.csv")[0]
    assert row["s3_mag"] == 0.0 and row["rms_error_per_unit"] > 0


def test_rms_quadrature_equals_s_over_root_two_at_low_frequency():
    """The RMS is a quadrature of pointwise values of e (the closed form summed products of
    modal terms, whose cancellation is squared): on the voice-coil PID at 0.02 Hz (|e| ~ 1e-3
    of the input) it equals |S|/sqrt(2) to 1e-8."""
    c = load_controller(vc.PID)
    plant = c.plant
    system = c.compile(plant)
    loop = close_loop(plant, system)
    w = TWO_PI * 0.02
    F = Flow(loop, w, "reference", 1.0)
    n = loop.n_states
    E = F.expm(F.period)
    x0 = np.linalg.solve(np.eye(n) - E[:n, :n], (E @ F.z(np.zeros(n), 0.0))[:n])
    z0 = F.z(x0, 0.0)
    count = F.points(F.period, 1024)
    quad = np.sqrt(_energy(F, z0, F.period, count) / F.period)
    S = abs(1 / (1 + plant.frequency_response(np.array([w]))[0] *
                 system.frequency_response(np.array([w]))[0]))
    assert quad == pytest.approx(S / np.sqrt(2), rel=1e-8)


def test_inconsistent_numbers_are_not_written():
    """An RMS above the peak, or below Parseval's bound, or non-finite, is refused."""
    E = np.array([0.5 + 0j, 0.1j])
    h = np.array([1, 3])
    assert _consistent(E, h, rms=0.37, peak=0.6)
    assert not _consistent(E, h, rms=4.2e9, peak=0.6)  # above the peak
    assert not _consistent(E, h, rms=0.1, peak=0.6)  # below sqrt(sum |E_n|^2 / 2)
    assert not _consistent(E, h, rms=np.inf, peak=np.inf)


@pytest.fixture(scope="module")
def spyder():
    return load_plant(CONFIGS / "plant" / "spyder.yaml")


@pytest.mark.parametrize("spec", PAPER)
def test_every_exact_number_equals_the_simulation_on_the_paper_loops(spyder, spec):
    """The exact path's RMS (and every other number of its row) equals the independent exact
    simulation within 1e-6 relative at two validation frequencies (one chattering)."""
    c = load_controller(CONFIGS / "controllers" / f"{spec}.yaml", plant=spyder)
    v = validate_steady_state(c.name, c.compile(spyder), spyder, TWO_PI * np.array([5.0, 200.0]),
                              sample_rates=(), harmonics=(1, 3, 5))
    exact = [r for r in v.rows if r["method"] == "exact"]
    assert {r["freq_hz"] for r in exact} == {5.0, 200.0}
    rms = [r for r in exact if r["quantity"] == "rms_error"]
    # the target is 1e-6; the quadrature reaches 1e-9 (a uniform grid after the resets left
    # CLOC-PI 1 7.6e-7 off at 5 Hz, the closed form loses digits to cancellation)
    assert len(rms) == 2 and all(r["rel_error"] < 1e-8 for r in rms), rms
    assert all(r["within_target"] for r in exact), \
        [(r["freq_hz"], r["quantity"], r["rel_error"]) for r in exact if not r["within_target"]]


def test_cglp_pid_on_the_voice_coil_stage_equals_the_simulation():
    c = load_controller(vc.CGLP_PID)
    v = validate_steady_state(c.name, c.compile(c.plant), c.plant, TWO_PI * np.array([5.0, 80.0]),
                              sample_rates=(), harmonics=(1, 3, 5))
    exact = [r for r in v.rows if r["method"] == "exact"]
    assert len(exact) == 2 * 8 and all(r["within_target"] for r in exact)


@pytest.mark.parametrize("freq", [1e-5, 1e-9, 1e-300])
def test_very_low_frequencies_are_refused_with_an_estimate(freq):
    """Issue 22 item 4: the work per orbit grows as 1/f (15.5 GB at 1e-5 Hz, tracebacks at
    1e-9): refused before any work, with the lowest frequency allowed and an estimate."""
    with pytest.raises(ParameterError, match=r"points per period .*about .* s per orbit") as err:
        predict([vc.PID], freq=[freq])
    assert err.value.parameter == "freq"
    # the HOSISF alone has no such cost
    assert predict([vc.PID], freq=[freq], method="hosisf").predictions[0].method[0] == "hosisf"


def test_a_large_hosisf_runs_in_bounded_blocks(monkeypatch):
    """Issue 22 item 7: many harmonics x many frequencies are computed block by block (9.54 GiB
    at once before); the blocks give the same numbers as one pass."""
    c = load_controller(vc.CGLP_PID)
    system, plant = c.compile(c.plant), c.plant
    omega = TWO_PI * np.logspace(0, 3, 40)
    whole = hosisf_module.hosisf(system, plant, omega, max_harmonic=301)
    assert hosisf_module.frequencies_per_block(system.n_states, 10_001) < 2000
    monkeypatch.setattr(hosisf_module, "BLOCK_BYTES", 3 * hosisf_module.bytes_per_frequency(
        system.n_states, 301))
    blocked = hosisf_module.hosisf(system, plant, omega, max_harmonic=301)
    np.testing.assert_array_equal(blocked.error, whole.error)
    np.testing.assert_array_equal(blocked.peak_error, whole.peak_error)


@pytest.mark.parametrize("names", [("summary",), ("x", "resets_x"), ("overview",)])
def test_colliding_spec_names_are_refused_before_any_work(tmp_path, names):
    """Issue 22 item 1: a spec named ``summary`` (or ``x`` beside ``resets_x``) would overwrite
    another file; refused up front naming the spec's file and key."""
    specs = []
    for name in names:
        path = tmp_path / f"{name}.yaml"
        path.write_text(vc.PID.read_text().replace("name: VC PID", f"name: {name}").replace(
            "plant: plant.yaml", f"plant: {vc.PLANT}"))
        specs.append(path)
    with pytest.raises(SpecError, match="collide") as err:
        predict(specs, freq=[10.0])
    assert err.value.key_path == "name" and err.value.file.endswith(".yaml")
