"""The stability figure (issue #9 item 8): no blank panel for a linear loop, no legend entry
without a drawn curve, no colliding tick labels."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from cloc_cli.model.closedloop import close_loop  # noqa: E402
from cloc_cli.model.plant import plant_from_tf  # noqa: E402
from cloc_cli.model.system import ResetSystem  # noqa: E402
from cloc_cli.plotting.stability import plot_stability  # noqa: E402
from cloc_cli.stability.report import analyse_stability  # noqa: E402


def _report(plant_num, plant_den, gamma, k=1.0, a_r=None):
    ctrl = ResetSystem([[0.0]], [1.0], [k], 0.0, [gamma if a_r is None else a_r], ("c",))
    cl = close_loop(plant_from_tf(plant_num, plant_den), ctrl)
    return analyse_stability(cl, seed=0, samples=4, horizon=40.0, run_other=False)


def _overlaps(fig, axis):
    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    boxes = [t.get_window_extent(r) for t in axis.get_ticklabels()
             if t.get_visible() and t.get_text().strip()]
    return [(a, b) for i, a in enumerate(boxes) for b in boxes[i + 1:] if a.overlaps(b)]


def _legend_without_curve(ax):
    drawn = {ln.get_label() for ln in ax.get_lines()
             if np.any(np.isfinite(np.asarray(ln.get_ydata(), float)))}
    leg = ax.get_legend()
    return [t.get_text() for t in leg.get_texts() if t.get_text() not in drawn]


def test_linear_loop_has_no_blank_panel():
    # an integrator 1/s that never resets (a_r = 1): linear, certified by eigenvalues
    rep = _report([1.0], [1.0, 1.0], None, k=4.0, a_r=1.0)
    fig = plot_stability(rep)
    assert len(fig.axes) == 1
    ax = fig.axes[0]
    assert ax.axison and len(ax.get_lines()) >= 2


@pytest.mark.parametrize("num,den", [([1.0], [1.0, 1.0]),           # H_beta holds: all > 0
                                     ([1.0, 1.0], [1.0, 0.2, 0.0])])  # unstable base: all <= 0
def test_every_legend_entry_has_a_curve_and_ticks_do_not_collide(num, den):
    rep = _report(num, den, 0.0, k=4.0 if len(den) == 2 else 1.0)
    fig = plot_stability(rep)
    assert len(fig.axes) == 2
    for ax in fig.axes:
        assert not _legend_without_curve(ax)
        assert not _overlaps(fig, ax.yaxis) and not _overlaps(fig, ax.xaxis)
    assert fig.axes[0].get_xlabel() == "frequency [Hz]"
    assert fig.axes[1].get_xlabel() == "time [ms]"


def test_the_sampled_verdict_gets_its_own_panel():
    # issue 19 item 17: the continuous-time runs are drawn under the continuous-time verdict;
    # the sampled verdict has a panel of its own with what it is about (V at the checkpoints
    # of sampled runs against the certified bound lambda^k)
    from cloc_cli.stability.sampled import sampled_loop

    plant = plant_from_tf([1.0], [1.0, 1.0])
    ctrl = ResetSystem([[0.0]], [1.0], [4.0], 0.0, [0.0], ("c",))
    rep = analyse_stability(close_loop(plant, ctrl), seed=0, samples=4, horizon=40.0,
                            run_other=False, sampled=sampled_loop(plant, ctrl, 0.05),
                            sampled_runs=12)
    fig = plot_stability(rep)
    assert len(fig.axes) == 3
    sim, smp = fig.axes[1], fig.axes[2]
    assert sim.get_title().startswith("continuous-time loop, 4 simulations: ")
    assert "sampled" not in sim.get_title().split("\n")[0]
    assert smp.get_title().startswith("sampled loop at 20 Hz (tustin, delay 0): certified")
    assert smp.get_ylabel() == "log10 V / V(first checkpoint)"
    labels = [ln.get_label() for ln in smp.get_lines()]
    assert "V at the checkpoints of sampled runs" in labels
    assert any(lab.startswith("certified bound lambda^k") for lab in labels)
    assert not _legend_without_curve(smp)
