"""A numeric K_p in a spec is read in the unit ``cloc bode`` reports it in (command per the
plant's output unit), so copying the printed K_p into a spec reproduces the loop."""

from __future__ import annotations

import numpy as np

from cloc_cli import loop_summary
from cloc_cli.io.specs import load_controller, load_plant

from ..conftest import PAPER_SPECS, PLANT


def test_printed_kp_copied_into_a_spec_gives_the_same_loop(tmp_path):
    plant = load_plant(PLANT)  # output_unit: um
    auto = load_controller(PAPER_SPECS[0], plant=plant)
    summary = loop_summary(auto.name, auto.compile(plant), plant, auto.gain(plant))
    assert summary.kp_unit.endswith("/um")
    text = PAPER_SPECS[0].read_text().replace("kp: auto", f"kp: {summary.kp!r}")
    assert text != PAPER_SPECS[0].read_text()
    spec = tmp_path / "pid_numeric.yaml"
    spec.write_text(text.replace("plant: ../plant/spyder.yaml", f"plant: {PLANT}"))
    numeric = load_controller(spec, plant=plant)
    # K_p in SI (per metre) is 1e6 x the per-um number; the compiled systems agree to rounding
    assert np.isclose(numeric.gain(plant), summary.kp * 1e6, rtol=1e-12)
    assert np.isclose(numeric.gain(plant), auto.gain(plant), rtol=1e-12)
    assert np.allclose(numeric.compile(plant).C, auto.compile(plant).C, rtol=1e-12, atol=0)


def test_compile_with_kp_solves_once_and_returns_the_gain_it_applied(monkeypatch):
    """compile_with_kp is what every command uses: its system must be compile()'s bit for bit,
    its choice the one kp_choice gives, and kp: auto solved once (not once per question)."""
    import cloc_cli.model.controller as controller_module

    plant = load_plant(PLANT)
    auto = load_controller(PAPER_SPECS[0], plant=plant)
    reference = auto.compile(plant)
    calls = []
    solve = controller_module.kp_for_crossover
    monkeypatch.setattr(controller_module, "kp_for_crossover",
                        lambda *a: calls.append(1) or solve(*a))
    system, choice = auto.compile_with_kp(plant)
    assert len(calls) == 1
    assert choice == auto.kp_choice(plant)
    for name in ("A", "B", "C", "D", "a_r"):
        assert np.array_equal(getattr(system, name), getattr(reference, name)), name
    # the applied gain is the one reported: C of the unit-gain chain times choice.value
    assert np.array_equal(system.C, auto.shape().scaled(choice.value).C)
