"""Issue 22 item 7 (the HOSISF's work is estimated and refused before it starts) and issue 18's
leftover (predict's sampled-loop columns are named by the rates actually used, not a hard-coded
10 kHz / 1 MHz), on the voice-coil stage (8 kHz) as well as the paper's rates."""

from __future__ import annotations

import numpy as np
import pytest

from cloc_cli.errors import ParameterError, SpecError
from cloc_cli.io.specs import load_controller
from cloc_cli.simulation.ideal import rate_label
from cloc_cli.steady.hosisf import MAX_SECONDS, check_work, estimate_work, hosisf
from cloc_cli.steady.validation import sampled_steady_state, validation_columns

from .._reliability import CONFIGS
from .._voicecoil import CLOC_PI, EXPERIMENT, SAMPLE_RATE_HZ

TWO_PI = 2 * np.pi


# ------------------------------------------------------------------ item 7: the HOSISF's work

def test_issue_case_is_refused_before_any_work_with_the_estimate(monkeypatch):
    """``cloc predict --method hosisf --max-harmonic 10001 --points 2000`` ran for 342 s (after
    allocating 9.54 GiB before the blocks): now one line with the estimate and the option to
    reduce, before any loop is computed."""
    from cloc_cli.api.predict import predict

    def no_work(*args, **kwargs):  # the refusal must come first
        raise AssertionError("HOSISF work started")

    monkeypatch.setattr("cloc_cli.steady.prediction.predict_steady_state", no_work)
    with pytest.raises(ParameterError) as err:
        predict(None, method="hosisf", max_harmonic=10001, points=2000)
    assert err.value.parameter == "max_harmonic"
    msg = str(err.value)
    assert "expected HOSISF work of at most 60 s and 4 GiB" in msg
    assert "5 loop(s) x 2,000 frequencies x 5,001 odd harmonics up to 10001" in msg
    assert "lower --max-harmonic" in msg and "\n" not in msg
    # the refusal is the estimate's: 2000 x 5001 cells per loop (the paper's 3+5+6+8+8
    # states), the figure printed is the one compared with the bound, and the bound falls
    # between the largest grid admitted and the next one (refused); whether the estimate
    # tracks a measured run is the next test but one
    states = [3, 5, 6, 8, 8]
    work = estimate_work(states, 2000, 10001)
    assert work.cells == 5 * 2000 * 5001 and work.seconds > MAX_SECONDS
    assert f"{work.seconds:.3g} s" in msg
    largest = max(k for k in range(1, 2001) if estimate_work(states, k, 10001).seconds
                  <= MAX_SECONDS)
    assert 1 < largest < 2000
    assert check_work(states, largest, 10001).frequencies == largest  # admitted
    with pytest.raises(ParameterError, match="max_harmonic: expected HOSISF work"):
        check_work(states, largest + 1, 10001)


def test_a_high_harmonic_request_is_named_by_its_own_option():
    from cloc_cli.api.predict import predict

    with pytest.raises(ParameterError) as err:
        predict(None, harmonics="1,10001", points=2000)
    assert err.value.parameter == "harmonics"


def test_the_bound_admits_the_documented_runs_and_the_estimate_tracks_the_time():
    """The defaults (50 points x 99) and the most harmonics on a short grid stay far inside the
    bound; on a measured call the estimate is within a factor 4 of the process time (a shared
    machine is slower, never ten times faster)."""
    import time

    assert estimate_work([3, 5, 6, 8, 8], 50, 99).seconds < 0.1
    assert estimate_work([8] * 5, 200, 10001).seconds < MAX_SECONDS
    c = load_controller(CLOC_PI)
    system = c.compile(c.plant)
    omega = TWO_PI * np.geomspace(1, 2000, 12)
    hosisf(system, c.plant, omega[:2], max_harmonic=11)  # compile the DF kernel
    t0 = time.process_time()
    hosisf(system, c.plant, omega, max_harmonic=2001)
    seconds = time.process_time() - t0
    estimate = estimate_work(system.n_states, omega.size, 2001).seconds
    assert estimate / 4 < seconds < 10 * estimate + 0.5, (estimate, seconds)


def test_the_library_call_is_bounded_too_and_can_lift_the_bound():
    c = load_controller(CLOC_PI)
    system = c.compile(c.plant)
    omega = TWO_PI * np.geomspace(1, 2000, 2000)
    with pytest.raises(ParameterError, match="max_harmonic: expected HOSISF work"):
        hosisf(system, c.plant, omega, max_harmonic=10001)
    # the bound is an argument: a tiny run under a tiny bound is refused, without one it runs
    with pytest.raises(ParameterError):
        hosisf(system, c.plant, omega[:3], max_harmonic=99, max_seconds=1e-9)
    assert hosisf(system, c.plant, omega[:3], max_harmonic=99,
                             max_seconds=None).error.shape == (3, 50)


def test_the_memory_bound_is_bodes():
    """The same memory bound as ``cloc bode`` (one constant, api/bode.MAX_RUN_BYTES)."""
    from cloc_cli.api.bode import MAX_RUN_BYTES

    with pytest.raises(ParameterError, match="GiB"):
        check_work([1] * 400, 2000, 10001, max_bytes=MAX_RUN_BYTES,
                              max_seconds=float("inf"))


# ---------------------------------------------------------- issue 18: columns named by the rate

@pytest.mark.parametrize("rate, label", [(1e4, "10khz"), (1e6, "1mhz"), (8000, "8khz"),
                                         (2500, "2p5khz"), (1234.5, "1p2345khz"),
                                         (500, "500hz"), (2e9, "2ghz")])
def test_rate_labels(rate, label):
    assert rate_label(rate) == label


def test_paper_rates_keep_the_paper_columns():
    """The paper's 10 kHz / 1 MHz columns are the ones make paper wrote before (byte identity)."""
    from cloc_cli.io.formats.predict import reference_columns

    assert validation_columns((1e4, 1e6))[-4:] == ("simulate_10khz", "simulate_1mhz",
                                                   "rel_error_10khz", "rel_error_1mhz")
    assert reference_columns((1e4, 1e6)) == (
        "controller", "reference", "feedforward", "orders", "exact_rms_nm",
        "exact_peak_nm", "exact_resets_per_cycle", "hosisf_rms_nm",
        "hosisf_peak_nm", "linear_rms_nm", "linear_peak_nm",
        "simulate_10khz_rms_nm", "simulate_10khz_peak_nm",
        "simulate_10khz_resets_per_cycle", "simulate_1mhz_rms_nm",
        "simulate_1mhz_peak_nm", "simulate_1mhz_resets_per_cycle",
        "exact_rms_rel_error_1mhz", "hosisf_rms_rel_error_1mhz",
        "exact_peak_rel_error_1mhz", "hosisf_peak_rel_error_1mhz",
        "table2_rms_nm", "paper_rms_nm")


def test_voicecoil_validation_runs_and_names_its_8khz_loop(tmp_path):
    """The voice-coil stage samples at 8 kHz: ``predict --validate --experiment`` of that stage
    runs its sampled loop at 8 kHz (and 1 MHz) and names the columns so; the 8 kHz values are
    those of the sampled loop run on its own at 8 kHz (before: a 10 kHz run labelled 10khz)."""
    import csv

    from cloc_cli.api.predict import predict

    res = predict([CLOC_PI], freq=[80], validate=True, validate_freq=[80], experiment=EXPERIMENT)
    assert res.sample_rates == (SAMPLE_RATE_HZ, 1e6)
    res.save(tmp_path)
    with open(tmp_path / "predict" / "validation.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert list(rows[0])[-4:] == ["simulate_8khz", "simulate_1mhz", "rel_error_8khz",
                                  "rel_error_1mhz"]
    lp = res.loops[0]
    alone = sampled_steady_state(lp.system, lp.plant, TWO_PI * 80, SAMPLE_RATE_HZ)
    e1 = next(r for r in rows if r["method"] == "exact" and r["quantity"] == "e1_mag")
    assert float(e1["simulate_8khz"]) == pytest.approx(abs(alone.e1), rel=1e-12)
    # an explicit rate overrides the experiment's
    res = predict([CLOC_PI], freq=[80], validate=True, validate_freq=[80],
                  sample_rate_hz=2500)
    assert "simulate_2p5khz" in res.validations[0].rows[0]


def test_predict_sample_rate_is_checked():
    from cloc_cli.api.predict import predict

    for bad in (0, -8000, float("nan"), 2e6):
        with pytest.raises(ParameterError) as err:
            predict([CLOC_PI], freq=[80], validate=True, sample_rate_hz=bad)
        assert err.value.parameter == "sample_rate_hz"


def test_an_experiment_faster_than_the_reference_loop_is_a_spec_error(tmp_path):
    spec = tmp_path / "fast.yaml"
    text = (CONFIGS / "experiments" / "spyder.yaml").read_text()
    spec.write_text(text.replace("sample_rate_hz: 10000", "sample_rate_hz: 2000000")
                    .replace("../", f"{CONFIGS}/"))
    assert "2000000" in spec.read_text()
    from cloc_cli.api.predict import predict

    with pytest.raises(SpecError, match="sample_rate_hz"):
        predict([CLOC_PI], freq=[80], validate=True, experiment=spec)


def test_reference_rows_follow_their_rates():
    """A references.csv row of an 8 kHz stage: 8 kHz and 1 MHz columns, errors against the
    1 MHz run (the highest rate)."""
    from types import SimpleNamespace

    from cloc_cli.io.formats.predict import ordering_rows, reference_columns, reference_row

    orbit = SimpleNamespace(rms_error=2e-9, peak_error=4e-9, resets_per_period=2.0)
    pred = SimpleNamespace(name="x", reference="1", feedforward=True, orders=3, exact=orbit,
                           hosisf_rms=2.2e-9, hosisf_peak=4.4e-9, linear_rms=3e-9,
                           linear_peak=5e-9)
    run = SimpleNamespace(rms_error=2.1e-9, peak_error=4.2e-9, resets_per_cycle=2.0)
    fine = SimpleNamespace(rms_error=2.0e-9, peak_error=4.0e-9, resets_per_cycle=2.0)
    row = reference_row(pred, {8000.0: run, 1e6: fine})
    assert set(row) == set(reference_columns((8000.0, 1e6)))
    assert row["simulate_8khz_rms_nm"] == pytest.approx(2.1)
    assert row["hosisf_rms_rel_error_1mhz"] == pytest.approx(0.1)
    sources = {r["source"] for r in ordering_rows([row], (8000.0, 1e6))}
    assert {"simulate_8khz", "simulate_1mhz"} <= sources
