"""How nearly dependent the unit sign rows of each transition are (largest |cos| between two
rows, smallest singular value of E), for the macro form (K = 3) and today's form of a loop
(issue 21: why an interior-point method meets degenerate KKT systems on CLOC-PI 1).

usage: rowcond.py [LOOP]"""
import sys

import numpy as np
from common import load

from cloc_cli.stability.sampled import _transitions
from cloc_cli.stability.sampled_transitions import _macro_transitions

name = sys.argv[1] if len(sys.argv) > 1 else "CLOC-PI_1_testbed"
zl, _, _ = load(name)
for lab, trs in [("macro K = 3", _macro_transitions(zl, 49, 3, {})),
                 ("today", _transitions(zl, 49, {}))]:
    worst = []
    for tr in trs:
        if tr.E is None:
            continue
        G = tr.E @ tr.E.T
        np.fill_diagonal(G, 0)
        worst.append((float(np.abs(G).max()), tr.label, tr.E.shape[0],
                      float(np.linalg.svd(tr.E, compute_uv=False)[-1])))
    worst.sort(reverse=True)
    print(lab, [(f"{w[0]:.4f}", w[1], w[2], f"{w[3]:.2g}") for w in worst[:3]],
          "median largest |cos|", f"{np.median([w[0] for w in worst]):.3f}",
          "median smallest singular value", f"{np.median([w[3] for w in worst]):.2g}")
ev = np.linalg.eigvals(zl.J @ zl.Phi)
print("||J||", f"{np.linalg.norm(zl.J, 2):.3g}", "||Phi||", f"{np.linalg.norm(zl.Phi, 2):.3g}",
      "||Phi^48||", f"{np.linalg.norm(np.linalg.matrix_power(zl.Phi, 48), 2):.3g}",
      "largest eigenvalues of J Phi", np.round(ev[np.argsort(-abs(ev))][:3], 6))
v = np.real(np.linalg.eig(zl.J @ zl.Phi)[1][:, np.argmax(abs(ev))])
v /= np.linalg.norm(v)
tr = next(t for t in _macro_transitions(zl, 49, 3, {}) if t.key == "1,1,RR49")
_, s, vt = np.linalg.svd(tr.E)
print("1,1,RR49: smallest singular value", f"{s[-1]:.3g}", "overlap of its right singular vector"
      " with the eigenvector of J Phi at", f"{np.max(abs(ev)):.6f}:", f"{abs(vt[-1] @ v):.3g}")
