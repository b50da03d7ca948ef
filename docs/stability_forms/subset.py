"""Necessary-condition tests on subsets of transitions (a subset is a relaxation: infeasible on
a subset => infeasible on all). Forms compared on the R->R transitions of the chattering cycle:
  single : one V_R (today's form)
  future : V indexed by the class of the NEXT interval (piecewise quadratic on the cones), pair
           conditions with the sign rows of both intervals
  memory : V indexed by the class of the PREVIOUS interval, rows of the current interval only
"""
import sys
import time

import numpy as np
from common import load, maps

from cloc_cli.stability.reset_map_lmi import Transition, _solve_lmi, _unit, lmi_size

name = sys.argv[1]
form = sys.argv[2]
js = [int(s) for s in sys.argv[3].split(",")]
zl, _, _ = load(name)
n = zl.n
Phi, J, c = zl.Phi, zl.J, zl.c
M_of, E_of = maps(zl)


trs = []
if form == "single":
    for j in js:
        trs.append(Transition("RR", j, "R", "R", M_of(j), tuple(range(j)), _unit(E_of(j))))
elif form == "memory":
    for a in js:
        for b in js:
            trs.append(Transition("RR", b, f"R{a}", f"R{b}", M_of(b), tuple(range(b)),
                                  _unit(E_of(b))))
elif form == "future":
    for a in js:
        for b in js:
            E = np.vstack([E_of(a), -E_of(b) @ M_of(a)])
            trs.append(Transition("RR", a, f"R{a}", f"R{b}", M_of(a), (), _unit(E)))
sz = lmi_size(trs, n)
print(form, js, len(trs), "transitions", sz, flush=True)
t0 = time.time()
sol = _solve_lmi(trs, n, t_min=1e-6)
print(form, "status", sol.status, "t", sol.t, f"{time.time() - t0:.1f} s", flush=True)
if sol.duals.sum() > 0:
    w = sol.duals / sol.duals.sum()
    o = np.argsort(-w)[:8]
    print("dual weight", [(trs[q].kind_in, trs[q].kind_out, trs[q].j, round(float(w[q]), 3))
                          for q in o])
