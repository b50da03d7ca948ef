"""Transitions over a *path* of consecutive reset intervals: map and sign rows (one per sample,
sign flipping at every reset) of the R checkpoint v (state one sample before a reset, e(v) <= 0
by symmetry) to the R checkpoint at the end of the path."""
import numpy as np

from cloc_cli.stability.reset_map_lmi import Transition, _unit


def path_map_rows(zl, path, rows_per=None):
    """(M, E) of the path (list of interval lengths, samples). ``rows_per``: if given, a
    function j -> selected sample offsets 0..j-1 inside an interval of length j (the last sample
    offset j is always kept: the sign change)."""
    Phi, J, c = zl.Phi, zl.J, zl.c
    n = zl.n
    x = np.eye(n)          # state as a function of v, at the current sample (after its reset)
    rows = [-c]            # e(v) <= 0
    s = 1.0
    x = J @ Phi @ x        # first reset one sample after v (e there >= 0: row i = 0 below)
    for q, j in enumerate(path):
        sel = range(j) if rows_per is None else rows_per(j)
        xs = [x]
        for _ in range(j):
            xs.append(Phi @ xs[-1])
        for i in sel:
            rows.append(s * (c @ xs[i]))
        rows.append(-s * (c @ xs[j]))      # sign change at the end
        if q == len(path) - 1:
            M = xs[j - 1]                  # one sample before the reset that ends the path
        else:
            x = J @ xs[j]
        s = -s
    E = np.array(rows)
    # drop exact duplicates (the last row of an interval = the first of the next, up to sign)
    E = _unit(E)
    keep = []
    for i, r in enumerate(E):
        if not any(np.allclose(r, E[k]) for k in keep):
            keep.append(i)
    return M, E[keep]


def path_transition(zl, path, kind_in, kind_out, rows_per=None):
    M, E = path_map_rows(zl, path, rows_per)
    return Transition("PATH", len(path), kind_in, kind_out, M, tuple(path), E)
