"""``cloc bode``'s figures on a fixed layout (issue 23: matplotlib's constrained layout measured
every tick label at every draw, two thirds of the figures' time): no layout engine, and
nothing drawn outside the figure (labels, tick labels, titles, legends all inside)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import pytest  # noqa: E402

from cloc_cli.api.bode import bode  # noqa: E402

from .. import _voicecoil as vc  # noqa: E402
from ..conftest import PAPER_SPECS, PLANT  # noqa: E402


@pytest.mark.parametrize("which", ["paper", "voicecoil"])
def test_figures_fixed_layout_everything_inside(which, tmp_path):
    if which == "paper":
        result = bode([PAPER_SPECS[0], PAPER_SPECS[3]], plant=PLANT, points=80)
    else:  # another stage's units (nm per A) and a measured FRF
        result = bode(list(vc.CONTROLLERS), plant=vc.write_frf(tmp_path), points=80)
    pngs = [(n, a) for n, a in result.artifacts().items() if a.kind == "png"]
    assert len(pngs) >= 4
    for name, art in pngs:
        fig = art.payload()
        try:
            assert fig.get_layout_engine() is None, name
            fig.canvas.draw()
            renderer = fig.canvas.get_renderer()
            box = fig.bbox
            for ax in fig.axes:
                tight = ax.get_tightbbox(renderer)
                assert tight.x0 >= box.x0 - 1 and tight.x1 <= box.x1 + 1, (name, tight, box)
                assert tight.y0 >= box.y0 - 1 and tight.y1 <= box.y1 + 1, (name, tight, box)
        finally:
            plt.close(fig)


def test_minor_log_grid_one_artist_at_the_decade_multiples():
    """The log axis' minor grid: one artist drawing 2..9 x 10^k inside the view (no minor tick
    objects), added once however often the style is applied."""
    from matplotlib.collections import LineCollection

    from cloc_cli.plotting import _style

    fig, (ax,) = _style.new_figure(1)
    try:
        ax.plot([1.0, 1.0e4], [0.0, 1.0])
        _style.style_axes(ax)
        _style.style_axes(ax)
        grids = [a for a in ax.artists if isinstance(a, _style._MinorLogGrid)]
        assert len(grids) == 1
        ax.set_xlim(3.0, 2.0e3)
        drawn = []
        orig = LineCollection.draw

        def spy(self, renderer):
            drawn.append(self)
            return orig(self, renderer)

        LineCollection.draw = spy
        try:
            fig.canvas.draw()
        finally:
            LineCollection.draw = orig
        assert ax.xaxis.get_minor_ticks() == [] or not ax.xaxis.get_minorticklocs().size
        xs = sorted(seg[0][0] for seg in drawn[0].get_segments())
        want = [m * 10.0**k for k in range(0, 4) for m in range(2, 10)
                if 3.0 < m * 10.0**k < 2.0e3]
        assert xs == want
    finally:
        import matplotlib.pyplot as plt

        plt.close(fig)
