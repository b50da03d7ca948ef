"""Table and file formats, one module per command (``tune``, ``bode``, ``predict``, ...).

Each module turns that command's computation results into CSV tables (columns + rows), npz
bytes or spec text; the command's :class:`cloc_cli.api.Result` lists them and
:class:`cloc_cli.io.artifacts.ArtifactSet` writes them. Import the command's module
(``from cloc_cli.io.formats import tune``): the package imports nothing, so loading one
command's formats never pulls in another's dependencies.
"""

