"""Runs of the sampled reset law (vectorised over runs) with the checkpoints of the sampled
certificate, and the seeded initial states they start from."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from .sampled_loop import SampledLoop

# ----------------------------------------------------------------------------------------------
# simulation with checkpoints (the sampled reset law, vectorised over runs)
# ----------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class SampledRuns:
    """Homogeneous runs of the sampled loop (``r = 0``) from given initial states.

    Attributes
    ----------
    intervals : ndarray of int
        Every interval between consecutive resets (samples), all runs.
    log_norm_final : ndarray, shape (R,)
        ``log(||x[K]|| / ||x[0]||)`` per run.
    decay_rate : ndarray, shape (R,)
        ``-log_norm_final / (K T)`` (1/s); positive = decaying.
    n_samples : int
    checkpoints : list of tuple or None
        Per run, ``(kinds, states, log_scales, samples)``: kinds ``"R"``, ``"R<j>"``, ``"T"``,
        ``"C"`` (the macro rule);
        unit states whose true norm is ``exp(log_scale)``; sample index. None unless ``n_tail``
        was given.
    max_clip : float
        Largest ``|u - sat(u)|`` over the runs (command units; 0 without ``u_limits``).
    """

    intervals: np.ndarray
    log_norm_final: np.ndarray
    decay_rate: np.ndarray
    n_samples: int
    checkpoints: list | None = None
    max_clip: float = 0.0


def simulate_sampled(loop: SampledLoop, x0: np.ndarray, n_samples: int,
                     n_tail: int | None = None, classes: tuple = (),
                     u_limits: tuple | None = None, macro: int = 0) -> SampledRuns:
    """Run the sampled reset law from the rows of ``x0`` (shape (R, n)), ``e[-1] = 0``.

    ``u_limits = (lo, hi)`` (command units, e.g. V or A): the applied command is
    ``clip(k_u x, lo, hi)`` (the command limit of the experiment, no anti-windup:
    :func:`cloc_cli.simulation.loop.reference_step`);
    the loop is then not homogeneous, so the states are not renormalised (``log_scales`` of
    the checkpoints stay 0) and ``max_clip`` records the largest ``|u - sat(u)|``.

    The order of operations is that of :func:`cloc_cli.simulation.loop.reference_step`: error,
    reset test against the previous sample's error, reset, then one sample of flow. States are
    renormalised per run (the loop is homogeneous). With ``n_tail = N`` the checkpoints of the
    certificate (module docstring) are recorded, an ``R`` checkpoint reached after an interval
    ``j`` in ``classes`` as kind ``"R<j>"``. With ``macro = K > 0`` the checkpoints are those of
    the macro form (:func:`cloc_cli.stability.sampled_transitions._macro_transitions`): no ``R``
    checkpoint before a reset that ends a one-sample interval (unless it is the first reset
    after a ``T`` checkpoint), except the ``K``-th such in a row since the last checkpoint,
    which is of kind ``"C"``.
    """
    x = np.array(x0, dtype=float, copy=True)
    R, n = x.shape
    Phi_t, J_t, c = loop.Phi.T, loop.J.T, loop.c
    saturated = u_limits is not None
    if saturated and (loop.k_u is None or loop.b_u is None):
        raise ValueError("a command limit needs the loop's command row k_u and input b_u")
    log_scale = np.log(np.linalg.norm(x, axis=1))
    if saturated:
        log_scale = np.zeros(R)
    x /= np.exp(log_scale)[:, None]
    max_clip = 0.0
    log0 = np.log(np.linalg.norm(x, axis=1)) if saturated else log_scale.copy()
    e_prev = np.zeros(R)
    last_reset = np.full(R, -1, dtype=np.int64)
    intervals = []
    record = n_tail is not None and loop.has_reset
    if record:
        cps = [([], [], [], []) for _ in range(R)]
        anchor = np.zeros(R, dtype=np.int64)   # sample of the last reset or T checkpoint
        fresh = np.ones(R, dtype=bool)         # a T checkpoint is due at this sample
        x_prev = x.copy()                      # state one sample earlier (after its reset)
        lp_prev = log_scale.copy()
        ones = np.zeros(R, dtype=np.int64)     # macro: one-sample intervals since a checkpoint
        since_t = np.ones(R, dtype=bool)       # macro: no reset since the last T checkpoint

        def add(rows, kind, states, logs, k):
            for r, s, lg in zip(rows, states, logs, strict=True):
                cps[r][0].append(kind)
                cps[r][1].append(s.copy())
                cps[r][2].append(lg)
                cps[r][3].append(k)
    for k in range(n_samples):
        e = x @ c
        if loop.has_reset:
            reset = (e == 0.0) | (e * e_prev < 0.0)
        else:
            reset = np.zeros(R, dtype=bool)
        if record:
            # T checkpoints: initial states, after an exact-zero reset, after N quiet samples
            tail = ~reset & ~fresh & (k - anchor == n_tail)
            due = fresh | tail
            if due.any():
                rows = np.flatnonzero(due)
                add(rows, "T", x[rows], log_scale[rows], k)
                anchor[rows] = k
                ones[rows] = 0
                since_t[rows] = True
            zero = reset & (e == 0.0)
            # R checkpoints: one sample before every reset, except an exact zero at a T
            # checkpoint (transition TZ)
            r_due = reset & ~(zero & fresh)
            if macro:
                one = r_due & ~since_t & (k - anchor == 1)
                ones = np.where(one, ones + 1, ones)
                c_due = one & (ones >= macro)
                r_only = r_due & ~one
                for r in np.flatnonzero(c_due | r_only):
                    add([r], "C" if c_due[r] else "R", x_prev[[r]], lp_prev[[r]], k - 1)
                ones[c_due | r_only] = 0
                anchor[r_due] = k
                since_t[reset] = False
            elif r_due.any():
                rows = np.flatnonzero(r_due)
                for r in rows:
                    add([r], _r_kind(int(k - anchor[r]), classes), x_prev[[r]], lp_prev[[r]],
                        k - 1)
                anchor[rows] = k
            fresh = zero.copy()
        if reset.any():
            rows = np.flatnonzero(reset)
            had = last_reset[rows] >= 0
            intervals.append(k - last_reset[rows][had])
            last_reset[rows] = k
            x[rows] = x[rows] @ J_t
        e_prev = e
        if record:
            x_prev = x.copy()
            lp_prev = log_scale.copy()
        if saturated:
            u = x @ loop.k_u
            dz = u - np.clip(u, u_limits[0], u_limits[1])
            x = x @ Phi_t - np.outer(dz, loop.b_u)
            if dz.size:
                max_clip = max(max_clip, float(np.max(np.abs(dz))))
            continue
        x = x @ Phi_t
        if k % 16 == 15 or k == n_samples - 1:
            nr = np.linalg.norm(x, axis=1)
            nr = np.where(nr > 0, nr, 1.0)
            x /= nr[:, None]
            e_prev = e_prev / nr
            log_scale = log_scale + np.log(nr)
    with np.errstate(divide="ignore"):  # a state that reached exactly 0: log 0 = -inf, rate inf
        final = np.log(np.linalg.norm(x, axis=1)) + log_scale - log0
    ints = np.concatenate(intervals) if intervals else np.zeros(0, dtype=np.int64)
    rate = -final / (n_samples * loop.sample_time)
    checkpoints = None
    if record:
        checkpoints = [(np.array(k_), np.array(s_).reshape(-1, n), np.array(l_),
                        np.array(i_, dtype=int)) for k_, s_, l_, i_ in cps]
    return SampledRuns(ints.astype(np.int64), final, rate, int(n_samples), checkpoints,
                       max_clip)


def initial_states(loop: SampledLoop, T: np.ndarray, n_runs: int, seed: int) -> np.ndarray:
    """Seeded initial states (shape (n_runs, n)): a third Gaussian in the scaled coordinates
    ``z = T x``, a third Gaussian in balanced coordinates, a third the state after a plant-input
    pulse of 1-50 samples from rest (REFERENCE.md: reset intervals depend on how initial states
    are drawn)."""
    rng = np.random.default_rng(seed)
    n = loop.n
    n_a = n_runs // 3
    n_b = n_runs // 3
    n_c = n_runs - n_a - n_b
    za = rng.standard_normal((n_a, n))
    xa = np.linalg.solve(T, za.T).T
    _, (d, _) = scipy.linalg.matrix_balance(loop.Phi, permute=False, separate=True)
    xb = rng.standard_normal((n_b, n)) * d[None, :]
    lengths = rng.integers(1, 51, n_c)
    signs = rng.choice([-1.0, 1.0], n_c)
    xc = np.zeros((n_c, n))
    for r in range(n_c):
        x = np.zeros(n)
        e_prev = 0.0
        for _ in range(int(lengths[r])):
            e = float(loop.c @ x)
            if loop.has_reset and (e == 0.0 or e * e_prev < 0.0):
                x = loop.J @ x
            e_prev = e
            x = loop.Phi @ x + loop.b_d * signs[r]
        xc[r] = x
    x0 = np.vstack([xa, xb, xc])
    nr = np.linalg.norm(x0 @ T.T, axis=1)
    return x0 / np.where(nr > 0, nr, 1.0)[:, None]


def _r_kind(j: int, classes: tuple) -> str:
    """Kind of the ``R`` checkpoint that ends a reset interval of ``j`` samples."""
    return f"R{j}" if j in classes else "R"
