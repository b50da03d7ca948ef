"""Figures of ``cloc predict`` (issue 19 item 15): points visible, no noise harmonics of linear
loops, period-k resets explained."""

from __future__ import annotations

import dataclasses

import matplotlib

matplotlib.use("Agg")
import numpy as np  # noqa: E402

from cloc_cli.api.predict import predict  # noqa: E402
from cloc_cli.plotting.predict import plot_prediction  # noqa: E402

from .. import _voicecoil as vc  # noqa: E402


def test_single_frequencies_are_drawn_and_linear_harmonics_are_not():
    res = predict([vc.PID], freq=[5.0, 200.0])
    pr = res.predictions[0]
    fig = plot_prediction(pr, "VC PID")
    lines = fig.axes[0].get_lines()
    assert all(line.get_marker() not in (None, "None", "") for line in lines)
    labels = [line.get_label() for line in lines]
    assert "|S3| exact (0: linear loop)" in labels
    s3 = next(line for line in lines if line.get_label().startswith("|S3| exact"))
    assert np.all(np.isnan(s3.get_ydata()))  # exactly zero: nothing drawn (was -190 dB)
    assert "|S3| HOSISF" not in labels
    assert any("linear loop" in t.get_text() for t in fig.axes[2].texts)


def test_period_k_resets_are_annotated_as_m_over_k():
    res = predict([vc.PID], freq=[5.0, 200.0])
    pr = res.predictions[0]
    # a period-7 orbit with 1998 resets at 200 Hz: 285.43 resets per input period
    fake = dataclasses.replace(pr, resets_per_period=np.array([0.0, 1998 / 7]),
                               period_multiple=np.array([1, 7]))
    fig = plot_prediction(fake, "fake")
    texts = [t.get_text() for t in fig.axes[2].texts]
    assert "1998/7" in texts
    assert any("m resets over k periods" in line.get_label() for line in fig.axes[2].get_lines())
