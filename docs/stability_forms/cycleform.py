"""Necessary test of the cycle-long form (checkpoints only after intervals >= L): one V_R, the
K most frequent simulated paths as transitions (every sign row), re-centred max t rounds.

usage: cycleform.py LOOP K [rounds] [L]"""
import sys
import time

import numpy as np
from common import interval_sequences, load, path_counts, starts
from forms import check
from paths import path_transition

from cloc_cli.stability.reset_map_lmi import _solve_lmi, lmi_size

name, K = sys.argv[1], int(sys.argv[2])
rounds = int(sys.argv[3]) if len(sys.argv) > 3 else 3
L = int(sys.argv[4]) if len(sys.argv) > 4 else 9
zl, _, _ = load(name)
seqs = interval_sequences(zl, starts(name), 2000)
paths = path_counts(seqs, L)
top = [list(p) for p, _ in paths.most_common(K)]
share = sum(c for _, c in paths.most_common(K)) / sum(paths.values())
print(name, f"{K} most frequent paths ({100 * share:.0f} % of the occurrences):", top, flush=True)
for r in range(rounds):
    trs = [path_transition(zl, p, "R", "R") for p in top]
    if r == 0:
        print(lmi_size(trs, zl.n), flush=True)
    t0 = time.time()
    sol = _solve_lmi(trs, zl.n, accept_unfinished=True, max_iter=150)
    print(f"round {r}: {sol.status} t = {sol.t:.5g}, {time.time() - t0:.1f} s", flush=True)
    if sol.P is None:
        break
    per = check(zl, trs, sol.P, sol.U)
    print(f"  numpy margin {per.min():.3g}", flush=True)
    if per.min() > 1e-9:
        print("  FEASIBLE (numpy-checked)")
        break
    Pk = (sol.P["R"] + sol.P["R"].T) / 2
    print(f"  re-centre (cond {np.linalg.cond(Pk):.3g})", flush=True)
    zl = zl.transformed(np.linalg.cholesky(Pk / np.linalg.eigvalsh(Pk)[0]).T)
