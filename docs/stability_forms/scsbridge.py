"""Run the library's own LMI assembly (``reset_map_lmi._solve_lmi``) with SCS instead of Clarabel:
importing this module replaces ``clarabel.DefaultSolver`` and the two cone constructors by
stand-ins that reorder the same conic data for SCS (non-negative rows first; each PSD block from
Clarabel's upper triangle, column by column, to SCS's lower triangle, column by column, both
with off-diagonals times sqrt 2) and map the answer back (x, the dual z in Clarabel's row order,
a Clarabel-like status). SCS_EPS (default 1e-6) sets eps_abs = eps_rel; the iteration cap is
the settings' max_iter. The point is verified by numpy afterwards as always.

Why: on the whole macro form Clarabel ends in NumericalError after 30-60 iterations in every
setting tried (macroconv.log), while cvxpy's own SCS formulation has 9.6e6 non-zeros
(scsfull.log); this one has those of Clarabel's data."""
import os

import clarabel
import numpy as np
import scipy.sparse as sp
import scs

LAST = {}
_STATUS = {"solved": "Solved", "solved_inaccurate": "AlmostSolved",
           "infeasible": "PrimalInfeasible", "infeasible_inaccurate": "AlmostPrimalInfeasible",
           "unbounded": "DualInfeasible", "unbounded_inaccurate": "AlmostDualInfeasible"}


def _psd(size):
    return ("s", int(size))


def _nonneg(size):
    return ("l", int(size))


class _Result:
    def __init__(self, status, x, z, iterations):
        self.status, self.x, self.z, self.iterations = status, x, z, iterations


class _SCS:
    def __init__(self, P, q, A, b, cones, settings):
        self.q, self.A, self.b, self.cones = q, sp.csc_matrix(A), np.asarray(b), cones
        self.max_iter = int(settings.max_iter)

    def solve(self):
        lin, psd, sizes = [], [], []
        r0 = 0
        for kind, size in self.cones:
            if kind == "l":
                lin.append(np.arange(r0, r0 + size))
                r0 += size
                continue
            d, ln = size, size * (size + 1) // 2
            perm = [r * (r + 1) // 2 + c for c in range(d) for r in range(c, d)]
            psd.append(r0 + np.array(perm))
            sizes.append(d)
            r0 += ln
        rows = np.concatenate(lin + psd)
        eps = float(os.environ.get("SCS_EPS", "1e-6"))
        data = dict(A=self.A[rows].tocsc(), b=self.b[rows], c=np.asarray(self.q, float))
        cone = dict(l=int(sum(len(v) for v in lin)), s=sizes)
        solver = scs.SCS(data, cone, eps_abs=eps, eps_rel=eps, max_iters=self.max_iter,
                         verbose=bool(os.environ.get("SCS_VERBOSE")))
        out = solver.solve()
        info = out["info"]
        status = _STATUS.get(info["status"], "MaxIterations")
        z = np.zeros(len(rows))
        z[rows] = out["y"]
        LAST.update(status=f"SCS {info['status']}", iterations=int(info["iter"]),
                    pobj=info.get("pobj"), res_pri=info.get("res_pri"),
                    res_dual=info.get("res_dual"))
        return _Result(status, np.asarray(out["x"]), z, int(info["iter"]))


clarabel.DefaultSolver = _SCS
clarabel.PSDTriangleConeT = _psd
clarabel.NonnegativeConeT = _nonneg
