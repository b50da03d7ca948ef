"""Check the macro checkpoint rule of ``simulate_sampled(..., macro=K)`` against the macro
transitions: every pair of consecutive checkpoints of the 48 runs must be the map of one
transition of ``_macro_transitions`` with matching kinds, and its sign rows must hold there.

usage: macrorule.py LOOP K N"""
import sys
from collections import Counter

import numpy as np
from common import load, starts

from cloc_cli.stability.sampled_runs import simulate_sampled
from cloc_cli.stability.sampled_transitions import _macro_transitions

name, K, N = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
zl, _, _ = load(name)
runs = simulate_sampled(zl, starts(name), 3000, n_tail=N, macro=K)
trs = _macro_transitions(zl, N, K, {})
used, bad, rows_bad, total = Counter(), 0, 0, 0
for kinds, states, logs, _ in runs.checkpoints:
    for a in range(len(kinds) - 1):
        xa, xb = states[a], states[a + 1] * np.exp(logs[a + 1] - logs[a])
        total += 1
        for tr in trs:
            if tr.kind_in == kinds[a] and tr.kind_out == kinds[a + 1] and \
                    np.linalg.norm(tr.M @ xa - xb) < 1e-8 * np.linalg.norm(xb):
                used[tr.label] += 1
                if tr.E is not None:                      # the symmetry x -> -x: either sign
                    rows_bad += bool(max(np.min(tr.E @ xa), np.min(-tr.E @ xa))
                                     < -1e-9 * np.linalg.norm(xa))
                break
        else:
            bad += 1
print(f"{total} checkpoint pairs, {bad} without a transition, {rows_bad} violating its rows;"
      f" kinds {dict(Counter(k for ks, *_ in runs.checkpoints for k in ks))}")
print(used.most_common(12))
