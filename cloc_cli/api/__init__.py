"""One library function per command, each returning one :class:`Result`.

This layer sits above computation, io and plotting and below the CLI: a function here does the
whole job of its command (order of work, defaults, result assembly) and returns a result whose
``.plot()`` draws through :mod:`cloc_cli.plotting`, whose ``.rows()``/``.tables()`` come from
:mod:`cloc_cli.io.formats` and whose ``.save(out)`` writes what the command writes. The CLI
parses options, calls the function, saves and prints. Modules: one per command
(``bode``, ``tune``, ``simulate``, ``table2``, ``campaign``, ``stability``, ``predict``,
``export``); the protocol is in ``_result``.
"""

from ._result import Artifact, ArtifactMap, Result, Table

__all__ = ["Artifact", "ArtifactMap", "Result", "Table"]
