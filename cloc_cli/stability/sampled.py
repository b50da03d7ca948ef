"""Certificate of the *sampled* reset loop: a reset-map LMI with copositive sign conditions.

The loop is exactly the one :func:`cloc_cli.simulation.loop.simulate` runs, with ``r = 0`` and no
quantisation, noise or saturation (:func:`sampled_loop` takes its matrices from
:func:`cloc_cli.simulation.discrete.discretise_loop`, never re-derives them). Per sample ``k``,
with the state ``x = [x_p; x_c]`` (plus the held command ``u_prev`` with a one-sample computation
delay):

* ``e[k] = c x[k]``; a reset ``x <- J x`` at sample ``k`` when ``e[k] = 0`` or ``e[k] e[k-1] < 0``
  (``e[-1] = 0``: no reset at the first sample unless ``e = 0``); ``J`` is the Tustin or ZOH reset
  map of the simulation (for Tustin it also acts through ``e``), it leaves ``x_p`` and so ``e[k]``
  unchanged;
* ``x[k+1] = Phi x[k]`` (``Phi`` = :meth:`DiscreteLoop.base_linear_matrix`).

**Checkpoints and transitions.** Two kinds of checkpoint carry two quadratic forms:

* ``R``: the state ``v`` one sample before a reset (after any reset at that sample):
  ``V_R = v' P_R v``;
* ``T``: the initial state, a state after ``N`` samples without a reset, or the state one sample
  after a reset at an exact zero of ``e`` (which the simulation treats like a fresh start):
  ``V_T = x' P_T x``.

By the symmetry ``x -> -x`` one sign suffices. Every trajectory is a chain of the transitions

========  ====================================  =============================================
name      map (next checkpoint)                 sign rows ``E x >= 0`` (all rows: ``c Phi^i``)
========  ====================================  =============================================
RR j      ``Phi^(j-1) J Phi`` (j = 1..N)        ``-c``; ``c Phi^i J Phi``, i < j; ``-c Phi^j J Phi``
RT        ``Phi^N J Phi``                       ``-c``; ``c Phi^i J Phi``, i <= N
TR j      ``Phi^(j-1)``                         ``c Phi^i``, i < j; ``-c Phi^j``
TT        ``Phi^N``                             ``c Phi^i``, i <= N
RZ        ``Phi J Phi``                         ``c Phi v = 0`` (reset at an exact zero)
TZ        ``Phi J``                             ``c x = 0``
========  ====================================  =============================================

(the sets are closed; each real step lies in at least one). For each transition
``P_in - M' P_out M - E' U E >= t I`` with ``U`` symmetric and elementwise non-negative (a
copositive S-procedure: ``x' E' U E x >= 0`` wherever ``E x >= 0``; the equality transitions are
restricted to the hyperplane instead). With ``t > 0``: ``V_out <= lambda V_in`` at every checkpoint,
``lambda = 1 - min_q lambda_min(Q_q) / lambda_max(P_in)``, checkpoints are at most ``N + 1``
samples apart and the state between two is a bounded image of the first, so the loop is globally
exponentially stable. Only a *subset* of the sign rows enters each ``E`` (sparse first, refined
where the dual of the LMI shows the transition is blocking); every subset gives a valid, more
conservative condition.

**The macro form** (``macro=K``, off by default; issue 21): a loop that chatters in one-sample
reset intervals (the testbed CLOC-PI loops) can contract only over a burst of them, so up to
``K - 1`` consecutive one-sample intervals are merged into the next transition (map
``M (J Phi)^k``, the sign rows of every reset of the burst) and a checkpoint of its own kind
``C`` follows ``K`` of them (:func:`_macro_transitions`; the checkpoint rule in
:func:`simulate_sampled`, the rebuild in :func:`_rebuild`). Tried only where the form above
fails, with the same cost rule and checks.

**Numerics** (REFERENCE.md "Numerical notes"): coordinates ``z = T x`` with ``T = chol(X)'``,
``X = A' X A + I``, ``A = Phi / (1.01 rho(Phi))`` (after diagonal balancing), sign rows scaled to
unit norm, ``I <= P <= p_max I``.

**Verification** (:func:`verify_sampled_certificate`, numpy only): the maps and rows are rebuilt
from the loop with :func:`numpy.linalg.matrix_power` (not the solver's matrices), the negative
entries of every ``U`` are clipped to zero, and the smallest eigenvalue of every ``Q_q`` must be at
least ``VERIFY_MARGIN`` times ``lambda_max(P_in)``; ``P_R, P_T`` positive definite. Then ``V`` is
evaluated along simulated trajectories at every checkpoint and must shrink by ``lambda`` each time.
"""

from __future__ import annotations

import dataclasses
import re
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..errors import AnalysisError
from .reset_map_lmi import (  # noqa: F401  (re-exported: the sampled certificate's namespace)
    Transition,
    _solve_lmi,
    _solve_lmi_cvxpy,
    _unit,
    default_rows,
    estimate_seconds,
    lmi_size,
)
from .sampled_check import (  # noqa: F401
    TRAJECTORY_TOL,
    VERIFY_MARGIN,
    SampledCheck,
    TrajectoryCheck,
    _rebuild,
    check_trajectories,
    verify_sampled_certificate,
)
from .sampled_loop import (  # noqa: F401
    JOINT_SCALING_COND,
    SampledLoop,
    certificate_scaling,
    joint_scaling,
    lyapunov_scaling,
    sampled_loop,
    spectral_radius_reset_maps,
)
from .sampled_runs import SampledRuns, initial_states, simulate_sampled  # noqa: F401
from .sampled_transitions import (  # noqa: F401
    SIGN_ROWS,
    MacroTransition,
    _macro_transitions,
    _refine,
    _transitions,
)

VERDICT_SAMPLED = "certified stable (sampled, reset-map LMI)"
#: largest ``N n^2`` attempted (memory and time of the LMI: about 2N blocks of n x n)
MAX_TAIL_SIZE = 150_000
#: ``t`` demanded by the feasibility solve (units where ``P >= I``): a feasibility problem
#: instead of maximising ``t``, which ends in Clarabel NumericalError on CLOC-PI 1 and 2
T_FEASIBLE = 1e-6
#: upper bound of ``P`` in the improvement solve (coordinates where the feasible ``V_T`` is
#: ``I``): 1e3 gave margin 2e-3 on CLOC-PI 1 against 4e-9 of the feasible point (issue 21)
IMPROVE_P_MAX = 1e3
#: without a time limit, a loop whose first solve is estimated (:func:`estimate_seconds`, a
#: deterministic function of the LMI's size, so the verdict is too) above this is not attempted:
#: the largest certified so far is the voice-coil CgLp-PID (5.3e8 work units, 107 s estimated,
#: 187 s measured); every LMI above it tried so far (designed CLOC-PI 1/2 on the exact and
#: testbed models, 5.7e8-1.6e9 units, 114-312 s estimated) ended in NumericalError or
#: InsufficientProgress after 574-2357 s; the voice-coil CLOC-PI (9.1e8 units, 181 s) is above
#: it (issue 21)
UNTIMED_MAX_ESTIMATE_S = 150.0
#: without a time limit, the budget (s) of all solves of one loop (a Clarabel time limit on each
#: solve and the "not attempted" rule on the refinements): 6 times the largest estimate admitted
#: (8 times the largest certified one, VC CgLp-PID's 107 s), 5-20 times what the certified paper
#: loops take
UNTIMED_LOOP_LIMIT_S = 6 * UNTIMED_MAX_ESTIMATE_S
#: iterations of the improvement solve: its iterate is verified independently, so it need not
#: converge (Clarabel takes about 54 iterations to "AlmostSolved" on CgLp-PI)
IMPROVE_ITERATIONS = 400


# ----------------------------------------------------------------------------------------------
# the certificate
# ----------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class SampledCertificate:
    """Result of :func:`sampled_certificate`.

    Attributes
    ----------
    certified : bool
        The LMI was solved with ``t > 0``, the numpy check passed and ``V`` shrank at every
        simulated checkpoint (and no simulation diverged).
    N : int
        Tail length (samples).
    lambda_factor : float
        Verified decrease of ``V`` per checkpoint (< 1 when certified).
    margin : float
        Verified relative eigenvalue margin (``SampledCheck.margin``).
    t : float
        The solver's margin (scaled coordinates, ``P >= I``).
    solve_seconds : float
        Wall time of all LMI solves.
    n_solves : int
    n_transitions : int
    n_sign_rows : int
        Sign rows over all transitions in the last solve.
    status : str
        Solver status of the last solve.
    blocking : tuple of str
        Transitions carrying most of the dual weight in the last solve (what blocks when
        infeasible).
    check : SampledCheck or None
    trajectories : TrajectoryCheck or None
    simulated_intervals : tuple of int
        Shortest and longest reset interval (samples) in the simulations.
    simulated_decay_rate : float
        Worst decay rate of ``||x||`` over the simulations (1/s; negative = growth).
    diverged : bool
        Some simulation grew by more than 1e3 (negative rate).
    all_decay : bool
        Every simulation dropped by more than 1e3 with a positive rate.
    spectral_radius : ndarray
        ``rho(J Phi^j)``, ``j = 1..N`` (scaled coordinates; similarity-invariant).
    P : dict of str to ndarray, or None
        The quadratic forms per checkpoint kind (``"R"``, ``"R<j>"``, ``"T"``), scaled
        coordinates ``z = T x``.
    classes : tuple of int
        Short reset intervals whose ``R`` checkpoints have their own form.
    T : ndarray
        The scaling.
    transitions : list of Transition
    U : list
    note : str
    size : dict
        Size of the LMI (:func:`cloc_cli.stability.reset_map_lmi.lmi_size`).
    estimate_seconds : float
        Estimated time of one solve (s), given before solving.
    feasible_margin : float
        Verified margin of the feasibility solve's point (before the improvement).
    margin_note : str
        Why the certificate is the feasibility solve's point (its margin not raised): the
        improvement not asked for, not fitting the time left, or not raising it; empty when the
        improvement raised the margin.
    macro : int
        ``K`` of the macro form (:func:`_macro_transitions`) when the certificate is of that
        form (checkpoint kinds ``"R"``, ``"C"``, ``"T"``); 0 for the form of the module
        docstring.
    """

    certified: bool
    N: int
    lambda_factor: float
    margin: float
    t: float
    solve_seconds: float
    n_solves: int
    n_transitions: int
    n_sign_rows: int
    status: str
    blocking: tuple
    check: SampledCheck | None
    trajectories: TrajectoryCheck | None
    simulated_intervals: tuple
    simulated_decay_rate: float
    diverged: bool
    spectral_radius: np.ndarray = field(repr=False)
    P: dict | None = field(repr=False, default=None)
    classes: tuple = ()
    T: np.ndarray | None = field(repr=False, default=None)
    transitions: list = field(repr=False, default_factory=list)
    U: list = field(repr=False, default_factory=list)
    note: str = ""
    size: dict = field(default_factory=dict)
    estimate_seconds: float = np.nan
    feasible_margin: float = np.nan
    all_decay: bool = False
    margin_note: str = ""
    macro: int = 0

    def describe(self, timing: bool = True) -> str:
        """One sentence for the report; ``timing=False`` leaves out the wall time (the CSV
        keeps it in timing.csv, so that summary.csv is byte-stable)."""
        if self.certified:
            took = f", {self.solve_seconds:.1f} s" if timing else ""
            why = self.margin_note if timing else _untimed(self.margin_note)
            why = f"; the feasible point: {why}" if why else ""
            form = (f", macro form K = {self.macro}: {self.n_transitions} transitions, "
                    f"{self.size.get('variables', 0)} variables" if self.macro else "")
            return (f"V shrinks by lambda = {self.lambda_factor:.9g} per checkpoint (N = {self.N}"
                    f" samples{form}, margin {self.margin:.3g}{took}{why})")
        return f"not certified: {self.note if timing else _untimed(self.note)}"


def _untimed(text: str) -> str:
    """``text`` without the seconds a time limit left, which vary from run to run (the
    sentence of summary.csv stays byte-stable)."""
    text = re.sub(r"time limit of [0-9.e+-]+ s", "time limit", text)
    text = re.sub(r"against [0-9.e+-]+ s left of the time limit",
                  "against what was left of the time limit", text)
    return re.sub(r"the [0-9.e+-]+ s left", "the time left", text)


def sampled_certificate(loop: SampledLoop, seed: int = 0, n_runs: int = 48,
                        N: int | None = None, tail_factor: float = 1.5, max_refinements: int = 4,
                        n_samples: int | None = None, solve_if_diverged: bool = False,
                        classes: tuple = (), *, sign_rows: int = SIGN_ROWS,
                        improve: bool = True, n_check_runs: int | None = None,
                        time_limit_s: float | None = None,
                        progress: Callable[[str], None] | None = None,
                        macro: int = 0, macro_first: bool = False) -> SampledCertificate:
    """Search, verify and test a certificate for the sampled loop (module docstring).

    Parameters
    ----------
    loop : SampledLoop
    seed : int
        Seed of the initial states of the simulations.
    n_runs : int
        Simulations (initial states: :func:`initial_states`).
    N : int, optional
        Tail length (samples); default ``ceil(tail_factor * longest simulated interval) + 2``.
    tail_factor : float
    max_refinements : int
        Re-solves with denser sign rows on the blocking transitions when ``t <= 0``.
    n_samples : int, optional
        Simulation length (samples); default 40 times the longest interval, 2000 to 100000.
    solve_if_diverged : bool
        Solve the LMI even when a simulation diverges (it can then only fail; by default the
        divergence decides and no solver time is spent).
    classes : tuple of int
        Short intervals (samples) whose ``R`` checkpoints get their own quadratic form
        (:func:`_transitions`); ``()``: one ``V_R``.
    sign_rows : int
        Sign rows per interval and tail at first (spread evenly).
    improve : bool
        After a feasible point, maximise ``t`` in the coordinates where that point's ``V_T``
        is the identity (``P <= IMPROVE_P_MAX``); kept when its verified margin is larger.
    n_check_runs : int, optional
        Runs (another seed) along which ``V`` is checked at every checkpoint; default the
        ``n_runs`` simulations themselves.
    time_limit_s : float, optional
        Wall-time budget of the solves (s): a solve estimated at more than 3 times what is
        left is not attempted, Clarabel stops at what is left. Without it, a loop whose first
        solve is estimated above :data:`UNTIMED_MAX_ESTIMATE_S` is not attempted (the reason,
        with the LMI's size, is the certificate's note) and the loop's solves share
        :data:`UNTIMED_LOOP_LIMIT_S`.
    progress : callable, optional
        ``progress(message)`` before each solve (with the problem size and the estimate).
    macro : int
        ``K`` of the macro form (:func:`_macro_transitions`: up to ``K - 1`` consecutive
        one-sample intervals merged into the next transition), tried only when the form of the
        module docstring fails on a loop whose simulations show one-sample intervals (same cost
        rule, time budget and checks); 0 (default): never. Not with ``classes``.
    macro_first : bool
        With ``macro``: the macro form only (the form of the module docstring not tried).
    """
    if macro and classes:
        raise AnalysisError("the macro form has one R kind: give macro or classes, not both")
    if macro < 0:
        raise AnalysisError(f"expected macro = K >= 0 merged intervals; found {macro}")
    if not loop.has_reset:
        raise AnalysisError("the sampled reset-map LMI needs a controller with reset states")
    T = certificate_scaling(loop.Phi, loop.J)
    zl = loop.transformed(T)
    x0 = initial_states(loop, T, n_runs, seed) @ T.T
    K = 2000 if n_samples is None else int(n_samples)
    runs = simulate_sampled(zl, x0, K)
    if n_samples is None and (not runs.intervals.size or 40 * runs.intervals.max() > K):
        K = int(min(100_000, 40 * runs.intervals.max() if runs.intervals.size else 100_000))
        runs = simulate_sampled(zl, x0, K)
    ints = runs.intervals
    longest = int(ints.max()) if ints.size else 1
    shortest = int(ints.min()) if ints.size else 0
    worst_rate = float(np.min(runs.decay_rate))
    # the one rule of cloc stability (sampled_verdict.VERDICT_RULE)
    diverged = bool(np.any((runs.decay_rate < 0) & (runs.log_norm_final > np.log(1e3))))
    all_decay = bool(np.all(runs.decay_rate > 0) & np.all(runs.log_norm_final < -np.log(1e3)))
    N_given = N
    if N is None:
        N = int(np.ceil(tail_factor * longest)) + 2
    N = int(N)
    if N < 1:
        raise AnalysisError(f"expected a tail length N >= 1; found {N}")
    rho = spectral_radius_reset_maps(zl, min(N, 5000))
    common = dict(N=N, simulated_intervals=(shortest, longest),
                  simulated_decay_rate=worst_rate, diverged=diverged, spectral_radius=rho,
                  all_decay=all_decay)
    if not ints.size and N_given is None:
        return SampledCertificate(False, lambda_factor=np.nan, margin=np.nan, t=np.nan,
                                  solve_seconds=0.0, n_solves=0, n_transitions=0, n_sign_rows=0,
                                  status="not solved", blocking=(), check=None,
                                  trajectories=None, note=f"no two resets within {K} samples "
                                  f"({K * loop.sample_time:.3g} s) of any simulation: no tail "
                                  "length to choose (give N)", T=T, **common)
    if N * zl.n**2 > MAX_TAIL_SIZE:
        return SampledCertificate(False, lambda_factor=np.nan, margin=np.nan, t=np.nan,
                                  solve_seconds=0.0, n_solves=0, n_transitions=0, n_sign_rows=0,
                                  status="not solved", blocking=(), check=None,
                                  trajectories=None, note=f"N = {N} samples for {zl.n} states "
                                  f"exceeds the LMI size limit (N n^2 <= {MAX_TAIL_SIZE}); a "
                                  "lower sample rate shortens the intervals in samples",
                                  T=T, **common)
    if diverged and not solve_if_diverged:
        return SampledCertificate(False, lambda_factor=np.nan, margin=np.nan, t=np.nan,
                                  solve_seconds=0.0, n_solves=0, n_transitions=0, n_sign_rows=0,
                                  status="not solved", blocking=(), check=None,
                                  trajectories=None, note="a simulation diverges (LMI not "
                                  "solved)", T=T, **common)
    start = time.perf_counter()

    untimed = time_limit_s is None
    budget = UNTIMED_LOOP_LIMIT_S if untimed else time_limit_s

    def remaining():
        return budget - (time.perf_counter() - start)

    def say(msg):
        if progress is not None:
            progress(msg)

    def attempt(build, sim_kw, form):
        """Search (feasibility solves with refinements), improve, verify one form."""
        rows: dict = {}
        seconds = 0.0
        n_solves = 0
        sol = None
        trs = []
        size = {}
        estimate = np.nan
        note_stop = ""
        for it in range(max_refinements + 1):
            trs = build(zl, rows)
            size = lmi_size(trs, zl.n)
            estimate = estimate_seconds(trs, zl.n)
            left = remaining()
            if untimed and it == 0 and estimate > UNTIMED_MAX_ESTIMATE_S:
                note_stop = (f"not attempted: N = {N} samples for {zl.n} states make "
                             f"{len(trs)} transitions, {size['variables']} variables, "
                             f"{size['work']:.2g} work units; one solve is estimated at "
                             f"{estimate:.0f} s, above the {UNTIMED_MAX_ESTIMATE_S:g} s a loop "
                             "gets without a time limit (a time limit lifts this rule)")
                break
            if estimate > 3 * left:
                note_stop = (f"not attempted: solve {it + 1} estimated at {estimate:.0f} s "
                             f"({size['variables']} variables, {len(trs)} transitions) against "
                             f"{max(left, 0):.0f} s left of the time limit")
                break
            say(f"solve {it + 1}: {len(trs)} transitions of {zl.n} states, {size['variables']} "
                f"variables; estimate {estimate:.0f} s")
            sol = _solve_lmi(trs, zl.n, t_min=T_FEASIBLE, time_limit_s=left)
            seconds += sol.seconds
            n_solves += 1
            if sol.P is not None or "Infeasible" not in sol.status:
                break
            order = np.argsort(-sol.duals)
            weight = sol.duals[order] / max(sol.duals.sum(), 1e-300)
            changed = False
            for q, w in zip(order, weight, strict=True):
                if w < 0.02:
                    break
                changed |= _refine(rows, trs[q])
            if not changed:
                break
        if sol is None:
            return SampledCertificate(False, lambda_factor=np.nan, margin=np.nan, t=np.nan,
                                      solve_seconds=0.0, n_solves=0, n_transitions=len(trs),
                                      n_sign_rows=0, status="not solved", blocking=(), check=None,
                                      trajectories=None, note=note_stop, size=size,
                                      estimate_seconds=estimate, T=T, **common)
        n_rows = sum(tr.E.shape[0] for tr in trs if tr.E is not None)
        blocking = ()
        if sol.duals.sum() > 0:
            order = np.argsort(-sol.duals)
            share = sol.duals[order] / sol.duals.sum()
            blocking = tuple(f"{trs[q].label} ({100 * s:.0f} %)" for q, s in zip(order[:4],
                                                                                  share[:4],
                                                                                  strict=True)
                             if s >= 0.01)
        base = dict(common, solve_seconds=seconds, n_solves=n_solves, n_transitions=len(trs),
                    n_sign_rows=n_rows, blocking=blocking, classes=tuple(classes), size=size, T=T,
                    estimate_seconds=estimate)
        if sol.P is None:
            if "Infeasible" in sol.status:
                note = (f"LMI infeasible after {n_solves} solves (blocking: "
                        f"{', '.join(blocking) or '-'})")
            elif "Time" in sol.status or remaining() <= 0:
                note = (f"the {budget:g} s budget of a loop without a time limit reached in solve "
                        f"{n_solves} (time_limit_s, --time-limit, sets another)" if untimed else
                        f"time limit of {budget:g} s reached in solve {n_solves}")
            else:
                note = f"solver: {sol.status}"
                if blocking:
                    note += f" (dual weight at its last iterate: {', '.join(blocking)})"
            return SampledCertificate(False, lambda_factor=np.nan, margin=np.nan, t=sol.t,
                                      check=None, trajectories=None, note=note, status=sol.status,
                                      transitions=trs, **base)
        check = verify_sampled_certificate(zl, trs, sol.P, sol.U)
        best = (check, zl, trs, sol, T)
        feasible_margin = check.margin
        # improve: in the coordinates where the feasible V_T is the identity, maximise t with
        # I <= P <= IMPROVE_P_MAX I (a well-conditioned problem; the solver's status may read
        # "inaccurate": the numpy check decides)
        left = remaining()
        margin_note = "" if improve else "the improvement was not asked for (improve=False)"
        if improve and not estimate < left:
            margin_note = (f"the improvement solve, estimated at {estimate:.0f} s, did not fit the "
                           f"{left:.0f} s left")
        elif improve:
            PT = (sol.P["T"] + sol.P["T"].T) / 2
            L = np.linalg.cholesky(PT / np.linalg.eigvalsh(PT)[0]).T
            zl2 = zl.transformed(L)
            trs2 = build(zl2, rows)
            say(f"improving the margin (feasible margin {check.margin:.3g}); estimate "
                f"{estimate:.0f} s")
            sol2 = _solve_lmi(trs2, zl2.n, p_max=IMPROVE_P_MAX, time_limit_s=left,
                              max_iter=IMPROVE_ITERATIONS, accept_unfinished=True)
            seconds += sol2.seconds
            n_solves += 1
            margin_note = f"the improvement solve did not raise the margin ({sol2.status})"
            if sol2.P is not None:
                check2 = verify_sampled_certificate(zl2, trs2, sol2.P, sol2.U)
                if check2.passed and check2.margin > check.margin:
                    best = (check2, zl2, trs2, sol2, L @ T)
                    margin_note = ""
        check, zl_c, trs_c, sol_c, T_c = best
        base.update(solve_seconds=seconds, n_solves=n_solves, t=sol_c.t, status=sol_c.status,
                    transitions=trs_c, U=sol_c.U, P=sol_c.P, T=T_c, feasible_margin=feasible_margin,
                    margin_note=margin_note)
        traj = None
        if check.passed:
            say("checking V along the simulations")
            x0c = initial_states(loop, T, n_check_runs or n_runs, seed + (1 if n_check_runs else 0))
            runs_cp = simulate_sampled(zl_c, x0c @ T_c.T, K, n_tail=N, **sim_kw)
            traj = check_trajectories(runs_cp, sol_c.P, check.lambda_factor)
        certified = bool(check.passed and traj is not None and traj.passed and not diverged)
        note = ""
        if not check.passed:
            note = (f"numpy check failed (margin {check.margin:.3g} < {VERIFY_MARGIN:g} at "
                    f"{check.worst})")
        elif not traj.passed:
            note = f"V grew along a simulation (ratio {traj.max_ratio:.6g})"
        elif diverged:
            note = "a simulation diverges"
        return SampledCertificate(certified, lambda_factor=check.lambda_factor, margin=check.margin,
                                  check=check, trajectories=traj, note=note, macro=form, **base)

    def macro_form():
        say(f"the macro form (K = {macro}: up to {macro - 1} one-sample intervals merged)")
        return attempt(lambda z, rows: _macro_transitions(z, N, macro, rows, k_rows=sign_rows),
                       {"macro": macro}, macro)

    if macro and macro_first:
        return macro_form()
    cert = attempt(lambda z, rows: _transitions(z, N, rows, classes, k_rows=sign_rows),
                   {"classes": tuple(classes)}, 0)
    # the macro form only where this one fails on a loop that chatters (one-sample intervals
    # in the simulations): the loops it certifies keep their certificates
    if cert.certified or not macro or shortest != 1:
        return cert
    alt = macro_form()
    spent = dict(solve_seconds=cert.solve_seconds + alt.solve_seconds,
                 n_solves=cert.n_solves + alt.n_solves)
    if alt.certified:
        return dataclasses.replace(alt, **spent)
    return dataclasses.replace(cert, note=f"{cert.note}; the macro form (K = {macro}): "
                               f"{alt.note}", **spent)
