"""Interval statistics of the simulated testbed loop: pair counts (previous -> next interval)."""
import sys
from collections import Counter

import numpy as np
from common import interval_sequences, load, starts

name = sys.argv[1] if len(sys.argv) > 1 else "CLOC-PI_1_testbed"
zl, _, _ = load(name)
seqs = interval_sequences(zl, starts(name), 2000)
allj = np.concatenate([np.array(s) for s in seqs])
print("intervals", allj.size, "max", allj.max(), Counter(allj.tolist()).most_common(12))
pairs = Counter()
for s in seqs:
    for a, b in zip(s[:-1], s[1:], strict=False):
        pairs[(a, b)] += 1
print("pairs", pairs.most_common(30))
# late part of runs (after transient): last 200 intervals
late = Counter()
for s in seqs:
    late.update(s[-60:])
print("late", late.most_common(15))
print("example run tail", seqs[0][-60:])
print("example run head", seqs[0][:60])
