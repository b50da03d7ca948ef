"""Spectral radii of single maps and of the simulated cycle; admissible periodic orbits."""
import itertools
import sys

import numpy as np
from common import load, maps

name = sys.argv[1]
zl, _, _ = load(name)
Phi, J, c = zl.Phi, zl.J, zl.c
M_of, E_of = maps(zl)


def rho(A):
    return float(np.max(np.abs(np.linalg.eigvals(A))))
for j in (1, 2, 3, 5, 7, 15, 16, 20, 30):
    print(j, "rho(M_j)", rho(M_of(j)), "||M_j||", np.linalg.norm(M_of(j), 2))


def seq_map(seq):
    P = np.eye(zl.n)
    for j in seq:
        P = M_of(j) @ P
    return P


def admissible(seq, v):
    """v at an R checkpoint with e <= 0 before; the sequence's exact sign rows (flip per
    interval); returns min over rows of normalised sign values."""
    worst = np.inf
    x = v.copy()
    s = 1.0
    for j in seq:
        vals = s * (E_of(j) @ x) / np.linalg.norm(x)
        worst = min(worst, vals.min())
        x = M_of(j) @ x
        s = -s
    return worst


for cyc in ([15, 2, 2, 1, 1, 1, 1, 1], [16, 2, 2, 1, 1, 1, 1, 1], [1], [2], [1, 1], [2, 2],
            [2, 1], [7, 1], [1, 7]):
    A = seq_map(cyc)
    w, V = np.linalg.eig(A)
    k = np.argmax(abs(w))
    print(cyc, "rho", rho(A), "per sample", rho(A) ** (1 / sum(cyc)), "lead", w[k])
# periodic orbits of short patterns: real eigenvalues, both signs of eigenvector
print("search admissible periodic orbits with |lambda| > 0.9:")
alphabet = [1, 2, 3, 4, 5, 6, 7, 8, 14, 15, 16, 17]
found = 0
for p in range(1, 7):
    for seq in itertools.product(alphabet, repeat=p):
        A = seq_map(seq)
        w, V = np.linalg.eig(A)
        for k in np.flatnonzero((abs(w.imag) < 1e-12) & (abs(w) > 0.9)):
            v = V[:, k].real
            # period p: parity: the sign flips once per interval; for odd p the eigenvector
            # must satisfy v -> lambda v with lambda < 0 to be consistent
            for sgn in (1, -1):
                a = admissible(seq, sgn * v)
                if a > -1e-12:
                    found += 1
                    print(seq, "lambda", w[k].real, "admissible margin", a)
print("found", found)
