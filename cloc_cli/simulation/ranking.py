"""The one ranking rule of cloc: ranks, first places and Kendall's tau against a reference.

Every comparison of controllers by a Table II-like figure (``cloc table2``, ``cloc campaign``,
``cloc predict``'s periodic references) uses the functions here, and so one rule:

* **Lower is better.** Values are errors (nm): the smallest ranks first.
* **Diverged = worst.** A value that is not finite (NaN, +-inf: the run diverged or produced no
  number) ranks worse than every finite value; all such values tie with each other. A caller
  whose NaN means "not computed" rather than "diverged" leaves that entry out with ``include``.
* **Ties share.** Tied values share the average of their ranks (``scipy.stats.rankdata``
  ``method="average"``); a tie for first gives ``1/k`` of the first place to each of the ``k``
  tied.
* **Kendall tau** is tau-b (ties corrected) between the values, with the rule above (diverged =
  +inf), and the reference values (e.g. the paper's column), over the entries that are included
  and have a finite reference value (a controller not in the paper is left out). It is
  **undefined** (NaN) when fewer than two entries remain, when the reference is constant over
  them (the paper's ref. 1 max column, all 500 nm), or when the values are all tied over them
  (e.g. every run diverged). It is rounded to 12 decimals: tau is a ratio of small integers, and
  12 digits keep -0.5 from printing as -0.49999....

Before this module ``cloc table2`` dropped diverged runs from its tau, while ``cloc campaign``
counted them as worst; the campaign's rule is the one kept (a diverged loop did not track
better than one that converged).
"""

from __future__ import annotations

import numpy as np

#: Decimals tau is rounded to.
TAU_DECIMALS = 12


def ranking_values(values) -> np.ndarray:
    """``values`` as floats with every non-finite entry (a diverged run) replaced by +inf.

    Parameters
    ----------
    values : array_like, shape (n,)

    Returns
    -------
    ndarray of float, shape (n,)
    """
    v = np.asarray(values, dtype=float)
    return np.where(np.isfinite(v), v, np.inf)


def ranks(values) -> np.ndarray:
    """Ranks of ``values`` (1 = best = lowest; diverged worst; ties share the average rank).

    Parameters
    ----------
    values : array_like, shape (n,)

    Returns
    -------
    ndarray of float, shape (n,)
    """
    import scipy.stats

    v = ranking_values(values)
    if v.size == 0:
        return v
    return scipy.stats.rankdata(v, method="average").astype(float)


def first_shares(values) -> np.ndarray:
    """Share of the first place of each entry: ``1/k`` to each of the ``k`` entries tied for
    the lowest value (diverged worst: when every run diverged, all ``n`` tie for first).

    Parameters
    ----------
    values : array_like, shape (n,)

    Returns
    -------
    ndarray of float, shape (n,)
        Sums to 1 (for ``n >= 1``).
    """
    v = ranking_values(values)
    out = np.zeros(v.shape)
    if v.size:
        best = v == np.min(v)
        out[best] = 1.0 / best.sum()
    return out


def compared(values, reference, include=None) -> np.ndarray:
    """Mask of the entries :func:`kendall_tau` compares: included and with a finite reference.

    Parameters
    ----------
    values, reference : array_like, shape (n,)
    include : array_like of bool, shape (n,), optional
        Entries to consider (default: all).

    Returns
    -------
    ndarray of bool, shape (n,)
    """
    v = np.asarray(values, dtype=float)
    ref = np.asarray(reference, dtype=float)
    if v.shape != ref.shape or v.ndim != 1:
        raise ValueError(f"expected values and reference of one shape (n,); found {v.shape} "
                         f"and {ref.shape}")
    ok = np.isfinite(ref)
    if include is not None:
        ok &= np.asarray(include, dtype=bool)
    return ok


def kendall_tau(values, reference, include=None) -> float:
    """Kendall's tau-b between ``values`` and ``reference`` by the module's rule.

    Parameters
    ----------
    values : array_like, shape (n,)
        The compared values (lower is better; non-finite = diverged = worst).
    reference : array_like, shape (n,)
        The reference values (e.g. the paper's column); NaN = no reference, left out.
    include : array_like of bool, shape (n,), optional
        Entries to consider (default: all); e.g. to leave out a value that was not computed.

    Returns
    -------
    float
        In [-1, 1], rounded to :data:`TAU_DECIMALS`; NaN when undefined (fewer than two compared
        entries, a constant reference, or all values tied).
    """
    import scipy.stats

    ok = compared(values, reference, include)
    v = ranking_values(values)[ok]
    ref = np.asarray(reference, dtype=float)[ok]
    if v.size < 2 or np.ptp(ref) == 0 or np.unique(v).size < 2:
        return float("nan")
    return round(float(scipy.stats.kendalltau(v, ref).statistic), TAU_DECIMALS)


def kendall_taus(values, reference, include=None) -> np.ndarray:
    """:func:`kendall_tau` of every column: ``values``/``reference`` of shape (n, m) give
    shape (m,).

    Parameters
    ----------
    values, reference : array_like, shape (n, m)
    include : array_like of bool, shape (n,) or (n, m), optional
    """
    v = np.asarray(values, dtype=float)
    ref = np.asarray(reference, dtype=float)
    if v.ndim != 2 or v.shape != ref.shape:
        raise ValueError(f"expected values and reference of one shape (n, m); found {v.shape} "
                         f"and {ref.shape}")
    inc = None if include is None else np.broadcast_to(
        np.asarray(include, dtype=bool).reshape(v.shape[0], -1), v.shape)
    return np.array([kendall_tau(v[:, j], ref[:, j], None if inc is None else inc[:, j])
                     for j in range(v.shape[1])], dtype=float)
