"""Table and file formats, one module per command (``tune``, ``bode``, ``predict``, ...).

Each module turns that command's computation results into CSV tables (columns + rows), npz
bytes or spec text; the command's :class:`cloc_cli.api.Result` lists them and
:class:`cloc_cli.io.artifacts.ArtifactSet` writes them. Names of the tune formats are
re-exported here for compatibility.
"""

from .tune import (  # noqa: F401
    best_columns,
    best_rows,
    cglp_controller,
    family_columns,
    family_rows,
    landscape_arrays,
    npz_bytes,
    summary_rows,
    tuned_controller,
)
