"""Log frequency axes label decades in plain text (no mathtext: its parser was a third of a
Bode figure's drawing time, issue 23)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import pytest  # noqa: E402

from cloc_cli.plotting._style import _log_tick_label, style_axes  # noqa: E402


@pytest.mark.parametrize("x, text", [(1e-3, "10\u207b\u00b3"), (1.0, "10\u2070"),
                                     (10.0, "10\u00b9"), (1e4, "10\u2074"),
                                     (1e12, "10\u00b9\u00b2"), (2000.0, "2000"), (5.0, "5"),
                                     (0.0, ""), (float("nan"), "")])
def test_decade_labels(x, text):
    assert _log_tick_label(x) == text


def test_a_styled_axis_draws_no_mathtext(monkeypatch):
    import matplotlib.mathtext

    parsed = []
    real = matplotlib.mathtext.MathTextParser.parse
    monkeypatch.setattr(matplotlib.mathtext.MathTextParser, "parse",
                        lambda self, s, *a, **k: parsed.append(s) or real(self, s, *a, **k))
    fig, ax = plt.subplots()
    ax.plot([1.0, 1e4], [0.0, 1.0])
    style_axes(ax)
    fig.canvas.draw()
    labels = [t.get_text() for t in ax.get_xticklabels() if t.get_text()]
    plt.close(fig)
    assert "10\u00b2" in labels and parsed == []
