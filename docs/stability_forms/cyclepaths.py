"""Size of a form with checkpoints only after long intervals (>= L samples): the distinct
paths (bursts of short intervals, then one long interval) seen in the 48 simulated runs, with
their sign rows; every one of them (and every admissible one not seen) would be a transition."""
import sys
from collections import Counter

import numpy as np
from common import interval_sequences, load, path_counts, starts
from paths import path_transition

from cloc_cli.stability.reset_map_lmi import lmi_work

name = sys.argv[1]
L = int(sys.argv[2]) if len(sys.argv) > 2 else 9
zl, _, _ = load(name)
seqs = interval_sequences(zl, starts(name), 2000)
paths = path_counts(seqs, L)
lengths = Counter(len(p) for p in paths)
print(f"{name}: {len(paths)} distinct paths between intervals >= {L} "
      f"({sum(paths.values())} occurrences); paths by number of intervals "
      f"{sorted(lengths.items())}")
print("most frequent", [(list(map(int, p)), c) for p, c in paths.most_common(6)])
rows = [int(path_transition(zl, list(p), "R", "R").E.shape[0]) for p in paths]
trs = [path_transition(zl, list(p), "R", "R") for p in list(paths)[:200]]
w = lmi_work(trs, zl.n) * len(paths) / len(trs)
print(f"sign rows per path {min(rows)}-{max(rows)} (median {int(np.median(rows))}); "
      f"work of the seen paths alone {w:.3g} units = {2e-7 * w:.0f} s estimated per solve")
