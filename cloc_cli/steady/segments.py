"""The orbit's numbers on all its segments at once (closed-form flow): Fourier coefficients,
the integral of ``e^2`` and the peaks of ``|e|`` and ``|u|``.

The same quantities, grids and quadrature as the per-segment loop of
:func:`cloc_cli.steady.orbit._orbit_quantities` (which keeps the loop for loops whose
eigenvectors are ill conditioned), evaluated for every segment in one batch: a chattering orbit
has over a thousand segments per period, and one Python call per segment and quantity was most
of the exact path's time. The peaks are refined by a golden-section search run on all the
candidate segments together (the value at a maximum does not depend on its instant to first
order: the bounded search's ``xatol`` changes it by far less than rounding).
"""

from __future__ import annotations

import numba
import numpy as np

from .flow import CHUNK, GEOMETRIC_EDGES, NEAR_RESET, SMOOTH_STEP, Flow, _exp, _phi1

#: Gauss-Legendre nodes per interval of the RMS quadrature (as :func:`.orbit._energy`)
GL_NODES, GL_WEIGHTS = np.polynomial.legendre.leggauss(6)
#: geometric refinement after a reset, intervals ``step 2^-12 .. step``, and probes right after
#: it for the peaks, ``step 2^-12 .. step 2^-1`` (:data:`.flow.GEOMETRIC_EDGES`,
#: :data:`.flow.NEAR_RESET`)
_GEOMETRIC, _NEAR = GEOMETRIC_EDGES, NEAR_RESET
_GOLD = (np.sqrt(5.0) - 1) / 2


def _ragged(lengths: np.ndarray):
    """Segment index and position within the segment of every element of ragged rows of
    ``lengths``: ``(seg, pos)``, each of shape ``(lengths.sum(),)``."""
    seg = np.repeat(np.arange(lengths.size), lengths)
    first = np.concatenate([[0], np.cumsum(lengths)[:-1]])
    return seg, np.arange(seg.size) - first[seg]


def _pairs(F: Flow):
    """The real eigenvalues of ``F.M`` and the upper members of its conjugate pairs with their
    partners, ``(real, upper, partner)`` index arrays, or None if the spectrum does not split
    exactly (then the modal sums stay complex)."""
    if not hasattr(F, "_pairs"):
        lam = F.lam
        real, upper = np.flatnonzero(lam.imag == 0), np.flatnonzero(lam.imag > 0)
        lower = np.flatnonzero(lam.imag < 0)
        partner = [lower[lam[lower] == np.conj(lam[i])] for i in upper]
        F._pairs = (real, upper, np.array([p[0] for p in partner], dtype=int)) if \
            upper.size == lower.size and all(p.size == 1 for p in partner) else None
    return F._pairs


@numba.njit(cache=True)
def _modal_sum_kernel(lam_r, c_r, lam_re, lam_im, d_re, d_im, s, out):  # pragma: no cover
    """``out_p = sum_l c_r[p, l] e^{lam_r_l s_p} + sum_l e^{lam_re_l s_p} (d_re[p, l]
    cos(lam_im_l s_p) - d_im[p, l] sin(lam_im_l s_p))``, exponents floored at -700."""
    for p in range(s.size):
        sp = s[p]
        acc = 0.0
        for k in range(lam_r.size):
            acc += c_r[p, k] * np.exp(max(lam_r[k] * sp, -700.0))
        for k in range(lam_re.size):
            mag = np.exp(max(lam_re[k] * sp, -700.0))
            ph = lam_im[k] * sp
            acc += mag * np.cos(ph) * d_re[p, k] - mag * np.sin(ph) * d_im[p, k]
        out[p] = acc


@numba.njit(cache=True)
def _modal_point(lam_r, c_r, lam_re, lam_im, d_re, d_im, p, sp):  # pragma: no cover
    """One point of :func:`_modal_sum_kernel` (row ``p`` at offset ``sp``), the same sum."""
    acc = 0.0
    for k in range(lam_r.size):
        acc += c_r[p, k] * np.exp(max(lam_r[k] * sp, -700.0))
    for k in range(lam_re.size):
        mag = np.exp(max(lam_re[k] * sp, -700.0))
        ph = lam_im[k] * sp
        acc += mag * np.cos(ph) * d_re[p, k] - mag * np.sin(ph) * d_im[p, k]
    return acc


#: on the uniform grid of a segment the exponentials are powers of one step's, recomputed
#: directly every this many steps (the rounding of the products stays below ~16 ulp)
_REFRESH = 16
#: geometric intervals (after a reset) up to this index take squared exponentials, and the
#: probes after a reset up to ``2^-_SQUARED_NEAR`` steps (the relative rounding doubles with
#: each square: at most ~2^10 ulp on ``[step/4, step/2]``, which carries ~1/64 of a segment's
#: energy of 16 steps; probe values only choose the bracket of the bounded search)
_SQUARED, _SQUARED_NEAR = 11, 4
#: powers below this are flushed to zero (spares the slow subnormal path; ``e^-700`` is the
#: floor of the direct evaluation, both far below every other term)
_TINY = 1e-280


@numba.njit(cache=True)
def _powers(lam_r, lam_re, lam_im, s, pr, pc_re, pc_im):  # pragma: no cover - compiled
    """``e^{lam s}`` of the real modes (``pr``) and of the upper members of the pairs
    (``pc``), exponents floored at -700 as :func:`_modal_point`."""
    for k in range(lam_r.size):
        pr[k] = np.exp(max(lam_r[k] * s, -700.0))
    for k in range(lam_re.size):
        mag = np.exp(max(lam_re[k] * s, -700.0))
        ph = lam_im[k] * s
        pc_re[k] = mag * np.cos(ph)
        pc_im[k] = mag * np.sin(ph)


@numba.njit(cache=True)
def _square_modes(pr, pc_re, pc_im):  # pragma: no cover - compiled
    """``e^{lam s} -> e^{lam 2s}`` in place (the powers squared), flushed below :data:`_TINY`."""
    for r in range(pr.size):
        pr[r] *= pr[r]
        if pr[r] < _TINY:
            pr[r] = 0.0
    for r in range(pc_re.size):
        re = pc_re[r] * pc_re[r] - pc_im[r] * pc_im[r]
        im = 2.0 * pc_re[r] * pc_im[r]
        if abs(re) + abs(im) < _TINY:
            re = im = 0.0
        pc_re[r], pc_im[r] = re, im


@numba.njit(cache=True)
def _step_modes(pr, pc_re, pc_im, sr, sc_re, sc_im):  # pragma: no cover - compiled
    """``e^{lam s} -> e^{lam (s + h)}`` in place, times one step's powers ``sr, sc`` (``e^{lam
    h}``), flushed below :data:`_TINY`."""
    for k in range(pr.size):
        pr[k] *= sr[k]
        if pr[k] < _TINY:
            pr[k] = 0.0
    for k in range(pc_re.size):
        re = pc_re[k] * sc_re[k] - pc_im[k] * sc_im[k]
        im = pc_re[k] * sc_im[k] + pc_im[k] * sc_re[k]
        if abs(re) + abs(im) < _TINY:
            re = im = 0.0
        pc_re[k], pc_im[k] = re, im


@numba.njit(cache=True)
def _dot_modes(c_r, d_re, d_im, i, pr, pc_re, pc_im):  # pragma: no cover - compiled
    """``sum c_r e^{lam_r s} + Re sum d e^{lam s}`` of row ``i`` from the powers."""
    acc = 0.0
    for k in range(pr.size):
        acc += c_r[i, k] * pr[k]
    for k in range(pc_re.size):
        acc += pc_re[k] * d_re[i, k] - pc_im[k] * d_im[i, k]
    return acc


@numba.njit(cache=True)
def _segment_kernel(lam_r, lam_re, lam_im, er, ed_re, ed_im, ur, ud_re, ud_im, spans, count,
                    gl_x, gl_w, geometric, near, rho, smooth_step, energy, value, lo, hi,
                    bad):  # pragma: no cover
    """Per segment ``i``: ``int e^2`` (:data:`GL_NODES` on the intervals of
    :func:`_numbers_numpy`), and for ``e`` (row 0) and ``u`` (row 1) the largest ``|.|`` on
    the grid ``j span / count`` and on the probes ``step near``, with the bracket of the
    bounded search around it (as :func:`_numbers_numpy`); ``bad[0]``: some grid or probe value
    is not finite. The probes are evaluated directly, the uniform
    grid and its quadrature nodes from powers of one step's exponentials (:data:`_REFRESH`),
    the geometric intervals' nodes partly from squares (:data:`_SQUARED`). A segment whose
    step turns no mode by more than ``smooth_step`` (``rho step``, ``rho = max |lam|``) has no
    geometric intervals: its first step is one interval (:data:`.flow.SMOOTH_STEP`)."""
    m = spans.size
    nr, nc = lam_r.size, lam_re.size
    n_geo, n_near, n_gl = geometric.size, near.size, gl_x.size
    pr, pc_re, pc_im = np.empty(nr), np.empty(nc), np.empty(nc)
    sr, sc_re, sc_im = np.empty(nr), np.empty(nc), np.empty(nc)  # one step's
    qr, qc_re, qc_im = np.empty(nr), np.empty(nc), np.empty(nc)  # running powers
    nd_r, nd_re, nd_im = np.empty((n_gl, nr)), np.empty((n_gl, nc)), np.empty((n_gl, nc))
    tr, tc_re, tc_im = np.empty(nr), np.empty(nc), np.empty(nc)
    gr, gc_re, gc_im = np.empty((n_gl, nr)), np.empty((n_gl, nc)), np.empty((n_gl, nc))
    for i in range(m):
        c = count[i]
        span = spans[i]
        step = span / c
        acc = 0.0
        smooth = rho * step <= smooth_step
        # geometric intervals [0, g_0], ..., [g_11, g_12 = 1] (times step): the nodes of
        # [g_{q-1}, g_q] are twice those of the interval before, so their exponentials are
        # the squares of those (up to :data:`_SQUARED`); direct otherwise
        prev = 0.0
        for q in range(0 if smooth else n_geo):
            a, b = step * prev, step * geometric[q]
            part = 0.0
            for k in range(n_gl):
                if 2 <= q <= _SQUARED:
                    _square_modes(gr[k], gc_re[k], gc_im[k])
                else:
                    _powers(lam_r, lam_re, lam_im, a + (b - a) * (gl_x[k] + 1) / 2, gr[k],
                            gc_re[k], gc_im[k])
                v = _dot_modes(er, ed_re, ed_im, i, gr[k], gc_re[k], gc_im[k])
                part += v * v * gl_w[k]
            acc += part * (b - a)
            prev = geometric[q]
        # probes right after the reset, step 2^-12 .. 2^-1: each the square of the one before
        # up to 2^-_SQUARED_NEAR, then direct. (The max-tracking below and on the grid stays
        # inline: one helper updating arrays made CLOC-PI 2's exact path 20 % slower, measured.)
        fmax_e = fmax_u = -1.0
        k_e = k_u = 0
        for k in range(n_near):
            if 0 < k and near[k] <= 2.0 ** -_SQUARED_NEAR:
                _square_modes(pr, pc_re, pc_im)
            else:
                _powers(lam_r, lam_re, lam_im, step * near[k], pr, pc_re, pc_im)
            ve = abs(_dot_modes(er, ed_re, ed_im, i, pr, pc_re, pc_im))
            vu = abs(_dot_modes(ur, ud_re, ud_im, i, pr, pc_re, pc_im))
            if not (np.isfinite(ve) and np.isfinite(vu)):
                bad[0] = True
            if ve > fmax_e:
                fmax_e, k_e = ve, k
            if vu > fmax_u:
                fmax_u, k_u = vu, k
        # the uniform grid j step (j = 0..c) and the nodes of [j, j + 1] (j = 1..c - 1)
        _powers(lam_r, lam_re, lam_im, step, sr, sc_re, sc_im)
        for k in range(n_gl):
            _powers(lam_r, lam_re, lam_im, step * (gl_x[k] + 1) / 2, nd_r[k], nd_re[k],
                    nd_im[k])
        vmax_e = vmax_u = -1.0
        j_e = j_u = 0
        for j in range(c + 1):
            if j % _REFRESH == 0:
                _powers(lam_r, lam_re, lam_im, span * j / c, qr, qc_re, qc_im)
            else:
                _step_modes(qr, qc_re, qc_im, sr, sc_re, sc_im)
            ve = abs(_dot_modes(er, ed_re, ed_im, i, qr, qc_re, qc_im))
            vu = abs(_dot_modes(ur, ud_re, ud_im, i, qr, qc_re, qc_im))
            if not (np.isfinite(ve) and np.isfinite(vu)):
                bad[0] = True
            if ve > vmax_e:
                vmax_e, j_e = ve, j
            if vu > vmax_u:
                vmax_u, j_u = vu, j
            if 1 <= j < c or (smooth and j == 0):  # (the first step's nodes: smooth)
                part = 0.0
                for k in range(n_gl):
                    for r in range(nr):
                        tr[r] = qr[r] * nd_r[k, r]
                    for r in range(nc):
                        tc_re[r] = qc_re[r] * nd_re[k, r] - qc_im[r] * nd_im[k, r]
                        tc_im[r] = qc_re[r] * nd_im[k, r] + qc_im[r] * nd_re[k, r]
                    v = _dot_modes(er, ed_re, ed_im, i, tr, tc_re, tc_im)
                    part += v * v * gl_w[k]
                acc += part * step
        energy[i] = acc / 2
        for w in range(2):
            vmax, jmax = (vmax_e, j_e) if w == 0 else (vmax_u, j_u)
            fmax, kmax = (fmax_e, k_e) if w == 0 else (fmax_u, k_u)
            if fmax > vmax:
                value[w, i] = fmax
                lo[w, i] = near[kmax - 1] * step if kmax > 0 else 0.0
                hi[w, i] = near[kmax + 1] * step if kmax + 1 < n_near else step
            else:
                value[w, i] = vmax
                lo[w, i] = max(jmax - 1, 0) * step
                hi[w, i] = min(jmax + 1, c) * step


@numba.njit(cache=True)
def _golden_kernel(lam_r, lam_re, lam_im, c_r, d_re, d_im, lo, hi, steps, gold, out):
    """:func:`_golden_max` row by row (the same steps and arithmetic per row).
    """  # pragma: no cover
    for p in range(lo.size):
        a, b = lo[p], hi[p]
        c, d = b - gold * (b - a), a + gold * (b - a)
        fc = abs(_modal_point(lam_r, c_r, lam_re, lam_im, d_re, d_im, p, c))
        fd = abs(_modal_point(lam_r, c_r, lam_re, lam_im, d_re, d_im, p, d))
        best = max(abs(_modal_point(lam_r, c_r, lam_re, lam_im, d_re, d_im, p, a)),
                   abs(_modal_point(lam_r, c_r, lam_re, lam_im, d_re, d_im, p, b)))
        for _ in range(steps):
            if fc > fd:  # the maximum lies in [a, d]
                b = d
                keep = fc
                d = c
                c = b - gold * (b - a)
                fc = abs(_modal_point(lam_r, c_r, lam_re, lam_im, d_re, d_im, p, c))
                fd = keep
            else:
                a = c
                keep = fd
                c = d
                d = a + gold * (b - a)
                fd = abs(_modal_point(lam_r, c_r, lam_re, lam_im, d_re, d_im, p, d))
                fc = keep
        out[p] = max(best, max(fc, fd))


def _modal_sum_numpy(F: Flow, coef, s):
    """:func:`_modal_sum` in numpy (the reference of the kernel)."""
    real, upper, partner = _pairs(F)
    lam = F.lam
    out = np.einsum("pl,pl->p", np.exp(np.maximum(np.multiply.outer(s, lam[real].real),
                                                  -700.0)), coef[:, real].real)
    if upper.size:
        d = coef[:, upper] + np.conj(coef[:, partner])
        mag = np.exp(np.maximum(np.multiply.outer(s, lam[upper].real), -700.0))
        ph = np.multiply.outer(s, lam[upper].imag)
        out += np.einsum("pl,pl->p", mag * np.cos(ph), d.real)
        out -= np.einsum("pl,pl->p", mag * np.sin(ph), d.imag)
    return out


def _modal_sum(F: Flow, coef, s):
    """``Re sum_l coef_pl exp(lam_l s_p)`` for rows ``coef`` (P, N) and offsets ``s`` (P,).

    A conjugate pair contributes ``Re((c + conj(c')) exp(lam s))`` (exactly the sum of its two
    real parts), a real eigenvalue ``Re(c) exp(lam s)``: real exponentials and one cosine and
    sine per pair instead of a complex exponential per eigenvalue (exponents floored at -700
    as :func:`.flow._exp`)."""
    pairs = _pairs(F)
    if pairs is None:
        return np.einsum("pl,pl->p", _exp(np.multiply.outer(s, F.lam)), coef).real
    real, upper, partner = pairs
    lam = F.lam
    d = coef[:, upper] + np.conj(coef[:, partner])
    out = np.empty(s.size)
    _modal_sum_kernel(np.ascontiguousarray(lam[real].real), np.ascontiguousarray(
        coef[:, real].real), np.ascontiguousarray(lam[upper].real),
        np.ascontiguousarray(lam[upper].imag), np.ascontiguousarray(d.real),
        np.ascontiguousarray(d.imag), np.ascontiguousarray(s, dtype=float), out)
    return out


def along(F: Flow, z0: np.ndarray, which: str = "e"):
    """:meth:`Flow.along` (the scalar ``s -> e(s)`` from ``z0``) by :func:`_modal_point`:
    real exponentials and one cosine and sine per pair, compiled (a root finder calls it tens
    of times per zero: a fifth of the time of the numpy sum); :meth:`Flow.along` itself
    where the spectrum does not split."""
    pairs = _pairs(F) if F.eig else None
    if pairs is None:
        return F.along(z0, which)
    real, upper, partner = pairs
    coef = F.rowsV[which] * (F.Vinv @ z0)
    d = coef[upper] + np.conj(coef[partner])
    args = (np.ascontiguousarray(F.lam[real].real), np.ascontiguousarray(coef[None, real].real),
            np.ascontiguousarray(F.lam[upper].real), np.ascontiguousarray(F.lam[upper].imag),
            np.ascontiguousarray(d.real[None, :]), np.ascontiguousarray(d.imag[None, :]))
    return lambda s: _modal_point(*args, 0, float(s))


def signals_at(F: Flow, coefs, seg: np.ndarray, s: np.ndarray) -> list:
    """``Re sum_l coef[seg_p, l] exp(lam_l s_p)`` for each coefficient array of ``coefs``
    (shape (m, N) each), in chunks of :data:`.flow.CHUNK` points."""
    out = [np.empty(s.size) for _ in coefs]
    for a in range(0, s.size, CHUNK):
        idx = seg[a:a + CHUNK]
        for o, c in zip(out, coefs, strict=True):
            o[a:a + CHUNK] = _modal_sum(F, c[idx], s[a:a + CHUNK])
    return out


def _golden_max(F: Flow, coef, lo, hi, xatol: float) -> np.ndarray:
    """Largest ``|Re sum_l coef_rl exp(lam_l u)|`` found by golden-section search on
    ``[lo_r, hi_r]`` for every row ``r`` together (to ``xatol``), with the values at the
    bounds; shape (R,)."""

    def f(u):
        return np.abs(_modal_sum(F, coef, u))

    a, b = lo.astype(float), hi.astype(float)
    c, d = b - _GOLD * (b - a), a + _GOLD * (b - a)
    fc, fd = f(c), f(d)
    best = np.maximum(f(a), f(b))
    width = float(np.max(b - a, initial=0.0))
    steps = int(np.ceil(np.log(max(width / xatol, 1.0)) / -np.log(_GOLD))) + 2
    for _ in range(steps):
        left = fc > fd  # the maximum lies in [a, d]
        b = np.where(left, d, b)
        a = np.where(left, a, c)
        keep = np.where(left, fc, fd)
        c_new = np.where(left, b - _GOLD * (b - a), d)
        d_new = np.where(left, c, a + _GOLD * (b - a))
        probe = np.where(left, c_new, d_new)
        fp = f(probe)
        fc, fd = np.where(left, fp, keep), np.where(left, keep, fp)
        c, d = c_new, d_new
    return np.maximum(best, np.maximum(fc, fd))


def orbit_quantities(F: Flow, starts, X, ends, harmonics, points_per_period, peak_refine):
    """Harmonics, ``int e^2``, peaks of ``|e|`` and ``|u|`` over the segments
    ``[starts_i, ends_i)`` with post-reset states ``X`` (balanced), closed-form flow only
    (``F.eig``).

    Returns
    -------
    (fe, fu, energy, peak_e, peak_u)
        ``int e e^{-j n w t}`` and the same for ``u`` over the orbit (shape (H,)), ``int e^2``,
        and the largest ``|e|``, ``|u|``.
    """
    w = F.omega
    m = starts.size
    spans = ends - starts
    Z0 = np.concatenate([X[:m], F.gen_batch(starts)], axis=1)
    C = Z0 @ F.Vinv.T  # modal coordinates, (m, N)
    ce, cu = C * F.rowsV["e"], C * F.rowsV["u"]
    # Fourier integrals, closed form: int_0^span e^{lam s} e^{-j n w (t0 + s)} ds
    x = (F.lam[None, :, None] - 1j * harmonics[None, None, :] * w) * spans[:, None, None]
    base = spans[:, None, None] * _phi1(x) * np.exp(-1j * np.multiply.outer(starts, harmonics)
                                                    * w)[:, None, :]
    fe = np.einsum("ml,mlh->h", ce, base)
    fu = np.einsum("ml,mlh->h", cu, base)
    count = F.points_many(spans, points_per_period)
    numbers = _numbers_kernel if _pairs(F) is not None else _numbers_numpy
    energy, peak_e, peak_u = numbers(F, ce, cu, spans, count, peak_refine)
    return fe, fu, energy, peak_e, peak_u


def _numbers_kernel(F: Flow, ce, cu, spans, count, peak_refine):
    """``int e^2`` and the peaks of ``|e|``, ``|u|`` (:func:`orbit_quantities`) by the numba
    kernels: per segment the quadrature, the grid and probe maxima (:func:`_segment_kernel`),
    then the bounded search of the candidates (:func:`_golden_kernel`). The same points and
    arithmetic per point as :func:`_numbers_numpy` (the sums' order differs: rounding)."""
    real, upper, partner = _pairs(F)
    lam = F.lam
    m = spans.size
    lam_r = np.ascontiguousarray(lam[real].real)
    lam_re, lam_im = np.ascontiguousarray(lam[upper].real), np.ascontiguousarray(lam[upper].imag)
    parts = []
    for coef in (ce, cu):
        d = coef[:, upper] + np.conj(coef[:, partner])
        parts += [np.ascontiguousarray(coef[:, real].real), np.ascontiguousarray(d.real),
                  np.ascontiguousarray(d.imag)]
    energy = np.empty(m)
    value, lo, hi = np.empty((2, m)), np.empty((2, m)), np.empty((2, m))
    bad = np.zeros(1, dtype=np.bool_)
    _segment_kernel(lam_r, lam_re, lam_im, *parts, np.ascontiguousarray(spans, dtype=float),
                    np.ascontiguousarray(count, dtype=np.int64), GL_NODES, GL_WEIGHTS,
                    _GEOMETRIC, _NEAR, float(np.max(np.abs(F.lam))), SMOOTH_STEP, energy,
                    value, lo, hi, bad)
    total = float(np.sum(energy))
    if bad[0]:
        return total, np.nan, np.nan  # never reported (``_consistent``)
    tops = value.max(axis=1)
    # 16 grid points per period of the fastest mode: a grid maximum may lie up to 1.9 % below
    # the true one; the refinement never lowers the largest value
    cand = [np.flatnonzero(value[w] >= peak_refine * tops[w]) for w in range(2)]
    width = max(float(np.max(hi[w, c] - lo[w, c], initial=0.0)) for w, c in enumerate(cand))
    steps = int(np.ceil(np.log(max(width / (1e-13 * F.period), 1.0)) / -np.log(_GOLD))) + 2
    peaks = []
    for w, c in enumerate(cand):
        out = np.empty(c.size)
        _golden_kernel(lam_r, lam_re, lam_im, *(np.ascontiguousarray(a[c]) for a in
                                                parts[3 * w:3 * w + 3]),
                       np.ascontiguousarray(lo[w, c]), np.ascontiguousarray(hi[w, c]), steps,
                       _GOLD, out)
        peaks.append(max(float(tops[w]), float(np.max(out, initial=-np.inf))))
    return total, peaks[0], peaks[1]


def _numbers_numpy(F: Flow, ce, cu, spans, count, peak_refine):
    """:func:`_numbers_kernel` in numpy (the reference of the kernels, and the path of a
    spectrum that does not split exactly into real modes and conjugate pairs)."""
    T = F.period
    m = spans.size
    step = spans / count
    # energy: intervals [0, step 2^-12], doubling to step, then the uniform grid to span (the
    # uniform grid alone on a smooth segment, :data:`.flow.SMOOTH_STEP`)
    smooth = np.max(np.abs(F.lam)) * step <= SMOOTH_STEP
    n_edges = np.where(smooth, count + 1, count + 13)
    seg, pos = _ragged(n_edges)
    geo = _GEOMETRIC[np.minimum(np.maximum(pos - 1, 0), 12)]
    unit = np.where(pos == 0, 0.0, np.where(pos <= 13, geo, (pos - 12).astype(float)))
    unit = np.where(smooth[seg], pos.astype(float), unit)
    edges = step[seg] * unit
    last = np.cumsum(n_edges) - 1
    keep = np.ones(edges.size, dtype=bool)
    keep[last] = False  # interval starts: every edge but each segment's last
    a, b = edges[keep], edges[1:][keep[:-1]]
    iseg = seg[keep]
    nodes = (a[:, None] + (b - a)[:, None] * (GL_NODES[None, :] + 1) / 2).ravel()
    (e_nodes,) = signals_at(F, [ce], np.repeat(iseg, GL_NODES.size), nodes)
    per = (e_nodes.reshape(-1, GL_NODES.size) ** 2 @ GL_WEIGHTS) * (b - a)
    energy = float(np.sum(np.bincount(iseg, weights=per, minlength=m) / 2))
    # peaks: the uniform grid j span / count (j = 0..count) and probes right after the reset
    gseg, gpos = _ragged(count + 1)
    s_grid = spans[gseg] * gpos / count[gseg]
    nseg = np.repeat(np.arange(m), _NEAR.size)
    s_near = (step[:, None] * _NEAR[None, :]).ravel()
    grid_e, grid_u = signals_at(F, [ce, cu], gseg, s_grid)
    near_e, near_u = signals_at(F, [ce, cu], nseg, s_near)
    gfirst = np.concatenate([[0], np.cumsum(count + 1)[:-1]])
    tops, rows = [], []
    for coef, grid, near in ((ce, grid_e, near_e), (cu, grid_u, near_u)):
        if not (np.all(np.isfinite(grid)) and np.all(np.isfinite(near))):
            return energy, np.nan, np.nan  # never reported (``_consistent``)
        vals = np.abs(grid)
        j = _segment_argmax(vals, gfirst, count + 1)
        vmax = vals[gfirst + j]
        first = np.abs(near).reshape(m, _NEAR.size)
        k = np.argmax(first, axis=1)
        fmax = first[np.arange(m), k]
        lo = np.maximum(j - 1, 0) * step
        hi = np.minimum(j + 1, count) * step
        spike = fmax > vmax
        k_lo = np.where(k > 0, _NEAR[np.maximum(k - 1, 0)] * step, 0.0)
        k_hi = np.where(k + 1 < _NEAR.size, _NEAR[np.minimum(k + 1, _NEAR.size - 1)] * step,
                        step)
        lo, hi = np.where(spike, k_lo, lo), np.where(spike, k_hi, hi)
        value = np.maximum(vmax, fmax)
        top = float(np.max(value))
        # 16 grid points per period of the fastest mode: a grid maximum may lie up to 1.9 %
        # below the true one; the refinement never lowers the largest value
        cand = np.flatnonzero(value >= peak_refine * top)
        tops.append(top)
        rows.append((coef[cand], lo[cand], hi[cand]))
    # one search for the candidates of both signals
    refined = _golden_max(F, *(np.concatenate(parts) for parts in zip(*rows, strict=True)),
                          1e-13 * T)
    split = rows[0][1].size
    return energy, max(tops[0], float(np.max(refined[:split], initial=-np.inf))), \
        max(tops[1], float(np.max(refined[split:], initial=-np.inf)))


def _segment_argmax(vals: np.ndarray, first: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """Position of the first maximum of each ragged row (rows start at ``first``)."""
    top = np.maximum.reduceat(vals, first)
    seg = np.repeat(np.arange(first.size), lengths)
    pos = np.arange(vals.size) - first[seg]
    hit = np.where(vals == top[seg], pos, np.iinfo(np.int64).max)
    return np.minimum.reduceat(hit, first)
