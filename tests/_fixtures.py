"""Fixtures shared by the issue #9 tests (imported by name into the test modules)."""

from __future__ import annotations

import pytest


@pytest.fixture
def no_render(monkeypatch):
    """CLI runs whose figures are not under test: PNGs are staged empty instead of rendered
    (rendering takes about 1 s per figure on a loaded 2-core machine); figures of the api
    results (``png(build)`` artifacts) are not even built."""
    import matplotlib.pyplot as plt

    import cloc_cli.api.bode as api_bode
    from cloc_cli.api import _result
    from cloc_cli.io.artifacts import ArtifactSet

    def write_png(self, relpath, fig, dpi=120):
        if fig is not None:
            plt.close(fig)
        return self._stage(relpath, b"")

    def png(build, dpi=120):
        return _result.Artifact("png", lambda: None, dpi)

    monkeypatch.setattr(ArtifactSet, "write_png", write_png)
    monkeypatch.setattr(api_bode, "png", png)
