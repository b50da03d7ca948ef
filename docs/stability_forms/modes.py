import sys

import numpy as np
from common import load

zl, _, _ = load(sys.argv[1])
Phi, J, c = zl.Phi, zl.J, zl.c
A = J @ Phi
w, V = np.linalg.eig(A)
o = np.argsort(-abs(w))
for k in o:
    v = V[:, k] / np.linalg.norm(V[:, k])
    print(f"{w[k]:.6f}  |c v| = {abs(c @ v):.3e}  |c Phi v| = {abs(c @ Phi @ v):.3e}")
print("rank J - I", np.linalg.matrix_rank(J - np.eye(zl.n), 1e-9), "|c|", np.linalg.norm(c))
wp = np.linalg.eigvals(Phi)
print("Phi eig", np.sort_complex(wp)[::-1][:6])
