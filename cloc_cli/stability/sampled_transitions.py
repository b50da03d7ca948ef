"""The transitions of the sampled certificate (:mod:`.sampled`, module docstring) and the
refinement of their sign rows."""

from __future__ import annotations

import numpy as np
import scipy.linalg

from .reset_map_lmi import Transition, _unit, default_rows
from .sampled_loop import SampledLoop
from .sampled_runs import _r_kind

#: sign rows per interval and tail at first, spread evenly (always the first and the last
#: sample): intervals longer than about 16 samples and the RT/TT tails need about 16 of them
#: (issue 21; 5, the earlier choice, left CLOC-PI 1 and 2 infeasible)
SIGN_ROWS = 16


def _transitions(loop: SampledLoop, N: int, rows: dict, classes: tuple = (),
                 k_rows: int = SIGN_ROWS) -> list[Transition]:
    """Build every transition for tail length ``N``; ``rows[key]`` = the sample indices whose
    sign rows enter (module docstring); missing keys get the default sparse choice. With
    ``classes`` (short intervals, e.g. ``(1, 2)``) an ``R`` checkpoint reached after such an
    interval has its own quadratic form (kind ``"R<j>"``), and every transition out of an ``R``
    checkpoint is written once per ``R`` kind."""
    n = loop.n
    pw = [np.eye(n)]
    for _ in range(N + 1):
        pw.append(loop.Phi @ pw[-1])
    JP = loop.J @ loop.Phi
    cr = np.array([loop.c @ p for p in pw])          # c Phi^i, i = 0..N+1
    crj = cr @ JP                                     # c Phi^i J Phi
    r_kinds = [f"R{j}" for j in classes] + ["R"]
    out = []
    for j in range(1, N + 1):
        sel = rows.get(f"RR{j}", default_rows(j, k_rows))
        E = _unit(np.vstack([-loop.c[None, :], crj[list(sel)], -crj[j][None, :]]))
        for src in r_kinds:
            out.append(Transition("RR", j, src, _r_kind(j, classes), pw[j - 1] @ JP,
                                  tuple(sel), E))
        sel = rows.get(f"TR{j}", default_rows(j, k_rows))
        E = np.vstack([cr[list(sel)], -cr[j][None, :]])
        out.append(Transition("TR", j, "T", _r_kind(j, classes), pw[j - 1], tuple(sel),
                              _unit(E)))
    sel = rows.get("RT", default_rows(N + 1, k_rows))
    E = _unit(np.vstack([-loop.c[None, :], crj[list(sel)]]))
    for src in r_kinds:
        out.append(Transition("RT", N, src, "T", pw[N] @ JP, tuple(sel), E))
    sel = rows.get("TT", default_rows(N + 1, k_rows))
    out.append(Transition("TT", N, "T", "T", pw[N], tuple(sel), _unit(cr[list(sel)])))
    W = scipy.linalg.null_space((loop.c @ loop.Phi)[None, :])
    for src in r_kinds:
        out.append(Transition("RZ", 0, src, "T", loop.Phi @ JP, (), None, W))
    W = scipy.linalg.null_space(loop.c[None, :])
    out.append(Transition("TZ", 0, "T", "T", loop.Phi @ loop.J, (), None, W))
    return out


def _refine(rows: dict, tr: Transition, factor: int = 2) -> bool:
    """Densify the sign rows of a blocking transition; False if already dense."""
    if tr.E is None:
        return False
    span = tr.j if tr.name in ("RR", "TR") else tr.j + 1
    have = set(tr.rows)
    if len(have) >= span:
        return False
    k = min(span, max(len(have) * factor, len(have) + 2))
    new = set(default_rows(span, k)) | have
    # and the rows around the end of the interval, where the sign change is decided
    new |= {i for i in range(max(0, span - 4), span)}
    rows[tr.key] = tuple(sorted(new))
    return True
