"""The transitions of the sampled certificate (:mod:`.sampled`, module docstring) and the
refinement of their sign rows."""

from __future__ import annotations

from dataclasses import dataclass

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
    if tr.E is None or tr.name == "RC":     # RC (macro form) uses all its rows already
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


# ----------------------------------------------------------------------------------------------
# the macro form: consecutive one-sample intervals merged into the next transition
# ----------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class MacroTransition(Transition):
    """A transition of the macro form (:func:`_macro_transitions`): ``ones`` one-sample reset
    intervals after the checkpoint, then the transition ``name`` (``RR j``, ``RT``, ``RZ``; or
    ``RC``: the ``K``-th one-sample interval, to a checkpoint of kind ``C``)."""

    ones: int = 0

    @property
    def key(self) -> str:
        base = "RC" if self.name == "RC" else Transition.key.fget(self)
        return "1," * self.ones + base


def _macro_transitions(loop: SampledLoop, N: int, K: int, rows: dict,
                       k_rows: int = SIGN_ROWS) -> list[Transition]:
    """Every transition of the macro form for tail length ``N`` and ``K`` merged intervals.

    Checkpoints: ``R``, the state one sample before a reset that ends an interval of two
    samples or more (or the first reset after a ``T`` checkpoint); ``C``, the state one sample
    before the reset that ends the ``K``-th consecutive one-sample interval after the last
    checkpoint; ``T`` as in :func:`_transitions`. From ``R`` and from ``C``, with ``k < K``
    one-sample intervals first (maps ``A_k = (J Phi)^(k+1)``, the state after the ``k``-th of
    them):

    * ``[1^k] RR j`` (j = 2..N): ``Phi^(j-1) A_k`` to ``R``;
    * ``RC``: ``(J Phi)^K`` to ``C`` (``K`` one-sample intervals);
    * ``[1^k] RT``: ``Phi^N A_k`` to ``T`` (``N`` samples without a reset);
    * ``[1^k] RZ``: ``Phi A_k`` to ``T``, on ``c Phi (J Phi)^k v = 0`` (the reset ending the
      ``k``-th interval at an exact zero);

    and ``TR j``, ``TT``, ``TZ`` of :func:`_transitions`. Sign rows: ``-c`` (the checkpoint),
    the error at each of the ``k`` resets of the prefix with alternating signs (all of them),
    then those of the last interval as in :func:`_transitions`, with the sign of the prefix's
    parity."""
    n = loop.n
    Phi, J, c = loop.Phi, loop.J, loop.c
    pw = [np.eye(n)]
    for _ in range(N + 1):
        pw.append(Phi @ pw[-1])
    cr = np.array([c @ p for p in pw])                # c Phi^i, i = 0..N+1
    JP = J @ Phi
    A = [JP]
    for _ in range(K):
        A.append(JP @ A[-1])                          # A[k] = (J Phi)^(k+1)
    out = []
    for src in ("R", "C"):
        for k in range(K):
            s = (-1.0) ** k
            pre = [-c] + [(-1.0) ** i * (c @ A[i]) for i in range(k)]
            crk = cr @ A[k]                           # c Phi^i A_k
            for j in range(2, N + 1):
                sel = rows.get("1," * k + f"RR{j}", default_rows(j, k_rows))
                E = _unit(np.vstack(pre + [s * crk[list(sel)], -s * crk[j][None, :]]))
                out.append(MacroTransition("RR", j, src, "R", pw[j - 1] @ A[k], tuple(sel), E,
                                           ones=k))
            sel = rows.get("1," * k + "RT", default_rows(N + 1, k_rows))
            E = _unit(np.vstack(pre + [s * crk[list(sel)]]))
            out.append(MacroTransition("RT", N, src, "T", pw[N] @ A[k], tuple(sel), E, ones=k))
            W = scipy.linalg.null_space((c @ Phi @ (A[k - 1] if k else np.eye(n)))[None, :])
            out.append(MacroTransition("RZ", 0, src, "T", Phi @ A[k], (), None, W, ones=k))
        E = _unit(np.vstack([-c] + [(-1.0) ** i * (c @ A[i]) for i in range(K)]
                            + [(-1.0) ** K * (c @ Phi @ A[K - 1])]))
        out.append(MacroTransition("RC", K, src, "C", A[K - 1], (), E))
    for tr in _transitions(loop, N, rows, (), k_rows):
        if tr.name in ("TR", "TT", "TZ"):
            out.append(tr)
    return out
