"""Shared helpers of the scripts of docs/stability_forms (issue 21): load a saved loop, the
reset-to-reset maps and their sign rows, simulate the sampled reset law recording the interval
sequence or the states at every reset, count the paths between long intervals."""
from collections import Counter

import numpy as np

from cloc_cli.stability.sampled_loop import SampledLoop
from cloc_cli.stability.sampled_runs import initial_states


def load(name):
    d = np.load(f"results/stability_forms/loops/{name}.npz")
    zl = SampledLoop(d["Phi"], d["J"], d["c"], d["b_d"], float(d["sample_time"]), "tustin",
                     0.2, 0, 0, True)
    x0l = SampledLoop(d["Phi0"], d["J0"], d["c0"], d["b_d0"], float(d["sample_time"]),
                      "tustin", 0.2, 0, 0, True)
    return zl, x0l, d["T"]


def starts(name, n_runs=48, seed=0):
    zl, x0l, T = load(name)
    return initial_states(x0l, T, n_runs, seed) @ T.T


def interval_sequences(zl, x0, K):
    """Per run: list of (reset sample, state one sample before the reset (after any reset
    there)) and the interval sequence."""
    x = x0.copy()
    R = x.shape[0]
    e_prev = np.zeros(R)
    last = np.full(R, -1)
    seqs = [[] for _ in range(R)]
    for k in range(K):
        e = x @ zl.c
        reset = (e == 0) | (e * e_prev < 0)
        for r in np.flatnonzero(reset):
            if last[r] >= 0:
                seqs[r].append(k - last[r])
            last[r] = k
        x[reset] = x[reset] @ zl.J.T
        e_prev = e
        x = x @ zl.Phi.T
        if k % 16 == 15:
            nr = np.linalg.norm(x, axis=1)
            x /= nr[:, None]
            e_prev /= nr
    return seqs


def maps(zl):
    """``(M_of, E_of)``: the map ``Phi^(j-1) J Phi`` of an ``R -> R`` transition over ``j``
    samples and its sign rows (``e`` keeps its sign before the reset, changes it at it)."""
    Phi, J, c = zl.Phi, zl.J, zl.c
    mp = np.linalg.matrix_power
    JP = J @ Phi

    def M_of(j):
        return mp(Phi, j - 1) @ JP

    def E_of(j):
        return np.vstack([-c] + [c @ mp(Phi, i) @ JP for i in range(j)]
                         + [-(c @ mp(Phi, j) @ JP)])

    return M_of, E_of


def record(zl, x0, K=2000):
    """Per run: ``(sample of reset i, unit state one sample before it, its log scale, interval
    ending at reset i (0 for the first))`` for every reset (the state renormalised each
    sample, its scale kept in logs)."""
    R = x0.shape[0]
    Phi, J, c = zl.Phi, zl.J, zl.c
    x = x0.copy()
    e_prev = np.zeros(R)
    last = np.full(R, -1)
    logs = np.zeros(R)
    prev_state, prev_log = x.copy(), logs.copy()
    recs = [[] for _ in range(R)]
    for k in range(K):
        e = x @ c
        reset = (e == 0) | (e * e_prev < 0)
        for r in np.flatnonzero(reset):
            j = k - last[r] if last[r] >= 0 else 0
            recs[r].append((k, prev_state[r].copy(), prev_log[r], j))
            last[r] = k
        x[reset] = x[reset] @ J.T
        e_prev = e
        prev_state, prev_log = x.copy(), logs.copy()
        x = x @ Phi.T
        nr = np.linalg.norm(x, axis=1)
        x /= nr[:, None]
        e_prev /= nr
        logs += np.log(nr)
    return recs


def path_counts(seqs, L):
    """How often each path (the intervals after one interval of ``L`` samples or more, up to
    and with the next such) occurs in the interval sequences ``seqs``."""
    paths = Counter()
    for s in seqs:
        cut = [i for i, j in enumerate(s) if j >= L]
        for a, b in zip(cut[:-1], cut[1:], strict=False):
            paths[tuple(int(v) for v in s[a + 1:b + 1])] += 1
    return paths


def used_transitions(trs, runs):
    """How often each transition (index into ``trs``) carries one recorded checkpoint of
    ``runs`` to the next (its kinds match and its map gives the next state to 1e-8)."""
    used = Counter()
    for kinds, states, logs, _ in runs.checkpoints:
        for a in range(len(kinds) - 1):
            xa, xb = states[a], states[a + 1] * np.exp(logs[a + 1] - logs[a])
            for q, tr in enumerate(trs):
                if tr.kind_in == kinds[a] and tr.kind_out == kinds[a + 1] and \
                        np.linalg.norm(tr.M @ xa - xb) < 1e-8 * np.linalg.norm(xb):
                    used[q] += 1
                    break
    return used


def logger(log_name: str):
    """``say(*parts)``: print a line and append it to ``docs/stability_forms/<log_name>``."""
    from pathlib import Path

    log = Path(__file__).with_name(log_name)

    def say(*parts):
        line = " ".join(str(v) for v in parts)
        print(line, flush=True)
        with log.open("a") as f:
            f.write(line + "\n")

    return say
