"""Shared helpers of the scripts of docs/stability_forms (issue 21): load a saved loop,
simulate the sampled reset law recording the interval sequence."""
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
