"""Reset events along the exact flow: where ``e`` leaves zero after a reset, and every zero of
``e`` inside a stretch (sign changes on a grid, and minima of ``|e|`` between grid points that
dip through zero).

Every zero of ``e`` resets the loop; after a reset ``e`` may leave zero on either side (a
relative-degree-one plant bounces back when the reset reverses ``e'``).
"""

from __future__ import annotations

import numba
import numpy as np
from scipy.optimize import brentq, minimize_scalar

from ..simulation.exact import MERGE_BITS
from .flow import NEAR_RESET, Flow
from .newton import _ends
from .segments import (
    _NEAR,
    _REFRESH,
    _SQUARED_NEAR,
    _dot_modes,
    _pairs,
    _powers,
    _ragged,
    _square_modes,
    _step_modes,
    along,
    signals_at,
)


@numba.njit(cache=True)
def _suspects_kernel(lam_r, lam_re, lam_im, er, ed_re, ed_im, dr, dd_re, dd_im, spans,
                     count, noise, probes, near, bad):  # pragma: no cover - compiled
    """:func:`cloc_cli.steady.events._suspects` per segment (``bad[i]``): no leaving offset
    among ``probes`` (below one grid step) clear of ``noise[i]``, or on the grid (the offset,
    the ``near`` probes past it, the uniform grid) a non-finite value, a zero at its start, a
    sign change or a dip of ``|e|`` (``e e'`` changes sign). ``e`` and ``e'`` (rows ``d``)
    share the exponentials; the uniform grid uses powers of one step's (:data:`_REFRESH`)."""
    m = spans.size
    nr, nc = lam_r.size, lam_re.size
    pr, pc_re, pc_im = np.empty(nr), np.empty(nc), np.empty(nc)
    sr, sc_re, sc_im = np.empty(nr), np.empty(nc), np.empty(nc)
    for i in range(m):
        c = count[i]
        step = spans[i] / c
        lead = -1.0
        for q in range(probes.size):
            u = probes[q]
            if not u < step:
                continue
            _powers(lam_r, lam_re, lam_im, u, pr, pc_re, pc_im)
            if abs(_dot_modes(er, ed_re, ed_im, i, pr, pc_re, pc_im)) > noise[i]:
                lead = u
                break
        if lead < 0:
            bad[i] = True
            continue
        flag = False
        first = True
        prev_e = prev_de = 0.0
        n_total = 1 + near.size + c - 1
        chained = False  # the powers in pr are those of the previous near probe
        for p in range(n_total):
            if p == 0:
                s = lead
            elif p <= near.size:
                s = step * near[p - 1]
                if not s > lead:
                    continue
            else:
                s = step * (p - near.size)
            j = p - near.size  # uniform index (1 .. c - 1)
            if p > near.size and (j - 1) % _REFRESH != 0:
                _step_modes(pr, pc_re, pc_im, sr, sc_re, sc_im)
            elif chained and p <= near.size and near[p - 1] <= 2.0 ** -_SQUARED_NEAR:
                # each near probe twice the one before: its powers are their squares (up to
                # 2^-_SQUARED_NEAR steps, as :func:`_segment_kernel`'s probes)
                _square_modes(pr, pc_re, pc_im)
            else:
                _powers(lam_r, lam_re, lam_im, s, pr, pc_re, pc_im)
            chained = 1 <= p <= near.size
            if p == near.size + 1:
                _powers(lam_r, lam_re, lam_im, step, sr, sc_re, sc_im)
            e = _dot_modes(er, ed_re, ed_im, i, pr, pc_re, pc_im)
            de = _dot_modes(dr, dd_re, dd_im, i, pr, pc_re, pc_im)
            if not (np.isfinite(e) and np.isfinite(de)):
                flag = True
                break
            if first:
                if e == 0:
                    flag = True
                    break
                first = False
            else:
                sg = np.sign(prev_e)
                if sg * np.sign(e) <= 0:
                    flag = True
                    break
                if sg * prev_de < 0 and sg * de > 0:
                    flag = True
                    break
            prev_e, prev_de = e, de
        bad[i] = flag


def suspects(F: Flow, Z0, spans, count, noise, probes) -> np.ndarray:
    """:func:`_suspects_kernel` on the segments starting at ``Z0`` (balanced, shape (m, N)):
    which may hold a zero of ``e`` (bool, shape (m,)). Requires :func:`_pairs`."""
    real, upper, partner = _pairs(F)
    lam = F.lam
    C = Z0 @ F.Vinv.T
    rows = []
    for key in ("e", "de"):
        coef = C * F.rowsV[key]
        d = coef[:, upper] + np.conj(coef[:, partner])
        rows += [np.ascontiguousarray(coef[:, real].real), np.ascontiguousarray(d.real),
                 np.ascontiguousarray(d.imag)]
    bad = np.zeros(spans.size, dtype=np.bool_)
    _suspects_kernel(np.ascontiguousarray(lam[real].real), np.ascontiguousarray(lam[upper].real),
                     np.ascontiguousarray(lam[upper].imag), *rows,
                     np.ascontiguousarray(spans, dtype=float),
                     np.ascontiguousarray(count, dtype=np.int64),
                     np.ascontiguousarray(noise, dtype=float),
                     np.ascontiguousarray(probes, dtype=float), _NEAR, bad)
    return bad


def probe_offsets(period: float) -> np.ndarray:
    """Offsets after a reset at which ``e`` is probed for the side it leaves zero to (s):
    ``T 2^-q`` growing from ``T 2^-33`` (:data:`~cloc_cli.simulation.exact.MERGE_BITS`: zeros
    before it are that reset) in steps of ``2^3``, up to ``T 2^-9``."""
    return period * 2.0 ** -np.arange(MERGE_BITS, 8, -3, dtype=float)


def noise_floor(h: np.ndarray, Z: np.ndarray) -> np.ndarray:
    """The level ``e = h z`` must stand clear of at a probe after a reset at ``z`` (rows of
    ``Z``): its rounding (``64 eps sum |h_i z_i|``) and ten times the solver's residual
    ``|e(0)|`` (a reset is a zero only to ~1e-14)."""
    return np.maximum(64 * np.finfo(float).eps * (np.abs(Z) @ np.abs(h)), 10 * np.abs(Z @ h))


def _leaving_offset(F: Flow, z0, limit):
    """Smallest probe offset after a reset at which ``e`` stands clear of its rounding level
    (:func:`probe_offsets`, :func:`noise_floor`), or None if none below ``limit``. Zeros of
    ``e`` before that offset are not new events (:data:`MERGE_BITS`)."""
    noise = float(noise_floor(F.h, z0))
    u = probe_offsets(F.period)
    u = u[u < limit]
    clear = np.flatnonzero(np.abs(F.signal(z0, u)) > noise) if u.size else []
    return float(u[clear[0]]) if len(clear) else None


def _deep(s, v, dv, idx) -> np.ndarray:
    """Which intervals ``[s_j, s_j+1]`` (``j`` in ``idx``) hold a minimum of ``v > 0`` that the
    cubic Hermite interpolant of ``v, v'`` puts below half the smaller end value: only those
    can dip through zero between grid points 16 times finer than the fastest mode."""
    if idx.size == 0:
        return np.zeros(0, dtype=bool)
    h = s[idx + 1] - s[idx]
    u = np.linspace(0.0, 1.0, 17)[None, :]
    v0, v1, d0, d1 = v[idx, None], v[idx + 1, None], dv[idx, None] * h[:, None], \
        dv[idx + 1, None] * h[:, None]
    h00, h10 = 2 * u**3 - 3 * u**2 + 1, u**3 - 2 * u**2 + u
    h01, h11 = -2 * u**3 + 3 * u**2, u**3 - u**2
    low = np.min(h00 * v0 + h10 * d0 + h01 * v1 + h11 * d1, axis=1)
    return low < 0.5 * np.minimum(v[idx], v[idx + 1])


def _zeros_along(F: Flow, z0, span, points_per_period, from_reset: bool = True,
                 first_only: bool = False, include_end: bool = False):
    """Zeros of ``e`` in ``(0, span)`` along the flow from ``z0`` (``(0, span]`` with
    ``include_end``; a segment between resets ends at a zero by construction).

    The grid is uniform, refined geometrically towards a reset (where the command's jump turns
    ``e`` fastest) and starts, after a reset, where ``e`` stands clear of zero (earlier zeros
    are the reset itself, :data:`MERGE_BITS`). Besides sign changes on the grid, every
    minimum of ``|e|`` between grid points (``e e'`` changes sign) is refined: it may dip
    through zero between two grid points of one sign.

    Returns
    -------
    zeros : list of float
        Offsets (s), ascending (only the first with ``first_only``).
    ok : bool
        False where ``e`` does not leave zero or is not finite.
    """
    T = F.period
    count = F.points(span, points_per_period)
    step = span / count
    s = step * np.arange(1, count)
    if from_reset:
        lead = _leaving_offset(F, z0, step)
        if lead is None:
            return [], False
        near = step * NEAR_RESET
        s = np.concatenate([[lead], near[near > lead], s])
    else:  # a stretch continuing the flow: e is clear of zero at its start
        s = np.concatenate([[0.0], s])
    if include_end:
        s = np.append(s, span)
    e, de = F.signals(z0, s, ("e", "de"))
    if not np.all(np.isfinite(e)) or e[0] == 0:
        return [], False
    f = along(F, z0)
    sign = np.sign(e)
    zeros = []
    first_change = np.flatnonzero(sign[:-1] * sign[1:] <= 0)
    stop = first_change[0] if first_only and first_change.size else s.size - 1
    # minima of |e| between grid points before the first sign change
    sg = sign[:-1]
    dips = np.flatnonzero((sg * de[:-1] < 0) & (sg * de[1:] > 0) & (sign[:-1] == sign[1:]))
    dips = dips[dips <= stop]
    for j in dips[_deep(s, np.abs(e), sign * de, dips)]:
        a, b = s[j], s[j + 1]
        opt = minimize_scalar(lambda u, g=sg[j]: g * f(u), bounds=(a, b), method="bounded",
                              options={"xatol": 1e-14 * T})
        if opt.fun < 0:
            zeros.append(brentq(f, a, opt.x, xtol=1e-15 * T))
            zeros.append(brentq(f, opt.x, b, xtol=1e-15 * T))
            if first_only:
                return zeros[:1], True
    for j in first_change:
        zeros.append(s[j] if e[j] == 0 else brentq(f, s[j], s[j + 1], xtol=1e-15 * T,
                                                   maxiter=200))
        if first_only:
            break
    zeros.sort()
    return (zeros[:1] if first_only else zeros), True


def _suspects(F: Flow, times, X, spans, points_per_period, kernel: bool = True) -> np.ndarray:
    """Segments on which :func:`_zeros_along` may find a zero or fail, from one batched
    evaluation of its grid on all segments (closed-form flow): every segment but those whose
    leaving offset exists and whose grid shows no sign change, no zero and no dip of ``|e|``
    between grid points (those :func:`_zeros_along` answers with no zero and ``ok``).

    With ``kernel`` (and a spectrum of real modes and conjugate pairs) one numba kernel over
    all segments (:func:`suspects`), otherwise numpy (its reference).

    Returns the indices (ascending)."""
    m = times.size
    T = F.period
    Z0 = np.concatenate([X[:m], F.gen_batch(times)], axis=1)
    count = F.points_many(spans, points_per_period)
    u = probe_offsets(T)
    noise = noise_floor(F.h, Z0)
    if kernel and _pairs(F) is not None:
        return np.flatnonzero(suspects(F, Z0, spans, count, noise, u))
    C = Z0 @ F.Vinv.T
    ce, cde = C * F.rowsV["e"], C * F.rowsV["de"]
    step = spans / count
    # the leaving offset (:func:`_leaving_offset`), for every segment
    (e_u,) = signals_at(F, [ce], np.repeat(np.arange(m), u.size), np.tile(u, m))
    clear = (np.abs(e_u.reshape(m, u.size)) > noise[:, None]) & (u[None, :] < step[:, None])
    has_lead = np.any(clear, axis=1)
    lead = u[np.argmax(clear, axis=1)]
    # the grid of :func:`_zeros_along`: the lead, the geometric probes past it, the uniform grid
    near = NEAR_RESET
    n_pts = 1 + near.size + count - 1
    seg, pos = _ragged(n_pts)
    k = pos - 1 - near.size  # uniform index - 1 (j = k + 1 = 1 .. count - 1)
    sg = step[seg]
    s = np.where(pos == 0, lead[seg], np.where(k < 0, sg * near[np.clip(pos - 1, 0, 11)],
                                               sg * (k + 1)))
    keep = (pos == 0) | (k >= 0) | (s > lead[seg])
    seg, s = seg[keep], s[keep]
    e, de = signals_at(F, [ce, cde], seg, s)
    bad = ~has_lead
    bad |= np.bincount(seg, weights=~np.isfinite(e) | ~np.isfinite(de), minlength=m) > 0
    first = np.concatenate([[0], np.cumsum(np.bincount(seg, minlength=m))[:-1]])
    bad |= e[first] == 0
    sign = np.sign(e)
    same = seg[:-1] == seg[1:]
    change = same & (sign[:-1] * sign[1:] <= 0)
    dip = same & (sign[:-1] * de[:-1] < 0) & (sign[:-1] * de[1:] > 0) & \
        (sign[:-1] == sign[1:])
    bad |= np.bincount(seg[:-1], weights=change | dip, minlength=m) > 0
    return np.flatnonzero(bad)


def _zeros_inside(F: Flow, times, X, P, points_per_period):
    """Zeros of ``e`` strictly inside the segments (each would have reset the loop).

    With the closed-form flow, only the segments :func:`_suspects` names are searched one by
    one (a converged chattering orbit has a thousand segments and usually none).

    Returns ``(zeros, ok)``: the instants found (s) and whether every segment leaves zero.
    """
    ends = _ends(times, P)
    found = []
    with np.errstate(all="ignore"):
        which = _suspects(F, times, X, ends - times, points_per_period) if F.eig else \
            range(times.size)
    for i in which:
        zeros, ok = _zeros_along(F, F.z(X[i], times[i]), ends[i] - times[i], points_per_period)
        if not ok:
            return [], False
        found += [times[i] + u for u in zeros]
    return found, True
