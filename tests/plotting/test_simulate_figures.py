"""issue #9 item 8: simulation figures as small multiples in ms, the legend outside the data,
titles that say which plant and reference, Table II as a readable 2 x 4 grid."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from ..conftest import CONFIGS, PAPER_SPECS  # noqa: E402

EXACT = CONFIGS / "experiments" / "spyder_exact.yaml"


@pytest.fixture(scope="module")
def runs():
    from cloc_cli.io.specs import load_controller, load_experiment
    from cloc_cli.simulation.experiment import build_reference
    from cloc_cli.simulation.runs import run_controller

    exp = load_experiment(EXACT)
    out = {}
    for key, duration in (("3", 0.06), ("steady", 0.05), ("step", 0.02)):
        ref = build_reference(exp, key, duration=duration)
        out[key] = []
        for spec in PAPER_SPECS[:3]:
            c = load_controller(spec)
            out[key].append(run_controller(c.name, c.compile(), c.plant, exp, ref,
                                           label=c.name))
    yield out
    plt.close("all")


def test_tracking_is_small_multiples_with_a_shared_error_axis(runs):
    from cloc_cli.plotting.simulate import plot_tracking

    fig = plot_tracking(runs["3"], title="Tracking error, reference 3, on spyder")
    axes = fig.axes
    # the moving reference, one panel per controller, the commands
    assert len(axes) == 1 + 3 + 1
    assert axes[0].get_ylabel() == "reference [um]"
    err = axes[1:-1]
    assert all(ax.get_ylabel() == "error [nm]" and len(ax.get_lines()) == 1 for ax in err)
    assert err[0].get_ylim() == err[1].get_ylim() == err[2].get_ylim()  # shared y
    assert axes[-1].get_xlabel() == "time [ms]"
    assert err[0].get_lines()[0].get_xdata()[-1] == pytest.approx(59.9)  # ms, not s
    assert all(ax.get_legend() is None for ax in axes)  # names in the panel titles instead
    assert [ax.get_title(loc="left").split(":")[0] for ax in err] == [
        r.label for r in runs["3"]]
    assert "reference 3" in fig._suptitle.get_text()


def test_steady_state_has_no_flat_reference_panel(runs):
    from cloc_cli.plotting.simulate import plot_tracking

    fig = plot_tracking(runs["steady"])
    assert len(fig.axes) == 3 + 1
    assert all(ax.get_ylabel() == "error [nm]" for ax in fig.axes[:-1])
    assert fig.axes[-1].get_ylabel() == "command"


def test_step_legend_is_outside_the_data(runs):
    from cloc_cli.plotting.simulate import plot_step_responses

    fig = plot_step_responses(runs["step"], title="Step responses, on spyder")
    ax = fig.axes[0]
    fig.canvas.draw()
    legend = ax.get_legend().get_window_extent()
    assert legend.x0 >= ax.get_window_extent().x1 - 1  # right of the axes
    assert ax.get_xlabel() == "time [ms]"


def test_table2_grid_with_titles_in_words():
    from cloc_cli.plotting.simulate import plot_table2
    from cloc_cli.simulation.table2 import PAPER_TABLE2, Table2Result

    labels = tuple(PAPER_TABLE2)
    paper = np.array([PAPER_TABLE2[k] for k in labels], float)
    sim = paper * 0.5
    sim[3, :] = np.nan  # a diverged controller
    table = Table2Result(labels, sim, paper, np.full(7, 0.2), {})
    fig = plot_table2(table, title="Table II", simulated_label="simulated on the testbed")
    assert len(fig.axes) == 8
    titles = [ax.get_title() for ax in fig.axes[:7]]
    assert titles[0].startswith("reference 1, RMS error [nm]")
    assert titles[6].startswith("steady state (2 um noise), max error [nm]")
    assert all("Kendall tau" in t for t in titles)
    legend = fig.axes[7].get_legend()
    assert [t.get_text() for t in legend.get_texts()] == ["simulated on the testbed",
                                                         "paper (stage)"]
    assert "diverged" in [t.get_text() for t in fig.axes[0].texts]
    w, h = fig.get_size_inches() * 120
    assert w / h < 2.5  # was a 2520 x 504 strip (5:1)


def _saturated_runs():
    """The paper's PID and a diverging gain-boosted PID on the +-10 V testbed, step reference."""
    import dataclasses

    from cloc_cli.io.specs import load_controller, load_experiment
    from cloc_cli.simulation.experiment import build_reference
    from cloc_cli.simulation.runs import run_controller

    exp = load_experiment(CONFIGS / "experiments" / "spyder.yaml")
    ref = build_reference(exp, "step", duration=0.03)
    c = load_controller(PAPER_SPECS[0])
    hot = dataclasses.replace(c, name="hot PID", kp=float(c.gain(exp.model)) * 40)
    return [run_controller(x.name, x.compile(exp.model), exp.truth, exp, ref, label=x.name,
                           model=exp.model) for x in (c, hot)]


def test_tracking_draws_the_command_limits_and_clipping_and_ends_a_diverged_run():
    """issue 19 item 14: the command with the actuator limits and the clipped samples; a
    diverged run ends where it diverged (a cross, no vertical line over the panel)."""
    from cloc_cli.plotting.simulate import plot_tracking

    runs = _saturated_runs()
    assert runs[1].result.diverged and np.any(runs[1].result.clipped)
    fig = plot_tracking(runs, command_unit="V")
    ax_u = fig.axes[-1]
    assert ax_u.get_ylabel() == "command [V]"
    limits = sorted(line.get_ydata()[0] for line in ax_u.get_lines()
                    if line.get_linestyle() == "--" and line.get_color() == "r")
    assert limits == [-10.0, 10.0]
    dots = [line for line in ax_u.get_lines() if line.get_marker() == "."]
    assert dots and sum(len(d.get_xdata()) for d in dots) == int(runs[1].result.clipped.sum()
                                                                 + runs[0].result.clipped.sum())
    err_hot = fig.axes[-2]
    t_end = runs[1].result.diverged_at * 1e3
    assert max(np.max(line.get_xdata()) for line in err_hot.get_lines()) == pytest.approx(t_end)
    assert any(line.get_marker() == "x" for line in err_hot.get_lines())
    vertical = [line for line in err_hot.get_lines()
                if len(set(np.atleast_1d(line.get_xdata()))) == 1 and len(line.get_xdata()) == 2]
    assert not vertical


def test_tracking_error_axis_reads_in_a_readable_unit():
    """issue 19 item 14: errors of hundreds of um read in um, not '250000 nm'."""
    from cloc_cli.plotting.simulate import error_unit

    assert error_unit(2.5e-4) == ("um", 1e-6)
    assert error_unit(78e-9) == ("nm", 1e-9)
    assert error_unit(0.02) == ("mm", 1e-3)
    assert error_unit(3e-6) == ("um", 1e-6)  # 3 um, not 3000 nm
    assert error_unit(999e-9) == ("nm", 1e-9)
