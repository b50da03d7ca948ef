"""The exact simulator's march (:func:`cloc_cli.simulation.exact._advance`) in the modal
coordinates of the flow: the forward run's first guess of an orbit at a quarter of the cost.

:class:`cloc_cli.simulation.exact.ExactFlow` flies a step, half-step, ... with a full
``N x N`` ladder matrix ``expm(M h 2^-q)``. With ``M = V diag(lam) V^-1`` (real modes and
conjugate pairs, :func:`.segments._pairs`) the same flight is a diagonal product of the modal
coordinates ``w = V^-1 z`` (a real factor per real mode, a complex one per pair, the partner
being the conjugate), and ``e = h z`` a short real sum: about a fifth of the operations. The
march visits the same dyadic points with the same decisions (sign changes, dips through zero by
golden-section search, the merge offset, the side ``e`` leaves zero to, the quick return after
a reset's jump, any number of resets per step); only the arithmetic of each value differs
(rounding). The state is taken to physical coordinates at each reset (``z+ = a_r * z`` and the
noise level of the leaving side are those of the physical state, as in the simulator) and at
the end. :func:`modal_march` is tested against :meth:`ExactFlow.march` (``tests/steady``).

A twin of the simulator's march by design (as export's twin kernel is of the simulation's): a
change to the simulator's decisions must be made here too, and the twin test fails until it is.
Only the forward run's first guess uses it; the validation runs ``simulation/exact`` itself.
"""

from __future__ import annotations

import numba
import numpy as np

from ..simulation.exact import _dot as _row  # Re sum c_l w_l in the packed modal layout
from ..simulation.exact import _mv, _sgn  # _mv: z = V w with the real map of the modal layout
from .flow import Flow
from .segments import _pairs


@numba.njit(cache=True)
def _mul(L, q, nr, nc, w, out):  # pragma: no cover - compiled
    """``out = e^{lam h 2^-q} w`` (level ``q`` of the modal ladder ``L``)."""
    for i in range(nr):
        out[i] = L[q, i] * w[i]
    for k in range(nc):
        a, b = nr + k, nr + nc + k
        re = L[q, a] * w[a] - L[q, b] * w[b]
        im = L[q, a] * w[b] + L[q, b] * w[a]
        out[a], out[b] = re, im


@numba.njit(cache=True)
def _mflow(L, nr, nc, w, frac, out, tmp):  # pragma: no cover - compiled
    """``out`` = ``w`` flown over ``frac h`` by the binary digits of ``frac`` (the simulator's
    ``_flow``, the same levels)."""
    if frac >= 1.0:
        _mul(L, 0, nr, nc, w, out)
        return
    out[:] = w
    for q in range(1, L.shape[0]):
        frac *= 2.0
        if frac >= 1.0:
            _mul(L, q, nr, nc, out, tmp)
            out[:] = tmp
            frac -= 1.0
        if frac == 0.0:
            break


@numba.njit(cache=True)
def _modal_advance(L, nr, nc, ce, cde, Vr, Wr, h, a_r, w, sign, n_steps, q_first, max_resets,
                   step_index, step_frac, states):  # pragma: no cover - compiled
    """:func:`cloc_cli.simulation.exact._advance` (``reset_any``, states stored) on the packed
    modal state ``w`` (in place): the same steps, bisections, probes and decisions. ``ce``,
    ``cde``: the rows of ``e`` and ``e'``; ``Vr``/``Wr``: modal to physical and back; ``h``,
    ``a_r``: the error row and the reset diagonal (physical). Returns ``(sign, resets,
    steps done, status)``."""
    N = w.size
    last = L.shape[0] - 1
    w_end = np.empty(N)
    ws = np.empty(N)
    wz = np.empty(N)
    tmp = np.empty(N)
    lo_w = np.empty(N)
    zp = np.empty(N)
    zr = np.empty(N)
    g = (np.sqrt(5.0) - 1) / 2
    count = 0
    for j in range(n_steps):
        _mul(L, 0, nr, nc, w, w_end)
        e_end = _row(ce, w_end)
        cross = e_end == 0 or _sgn(e_end) != sign
        limit = 1.0
        if not cross and sign * _row(cde, w) < 0 < sign * _row(cde, w_end):
            # |e| falls, then rises within the step: the golden-section minimum
            a, b = 0.0, 1.0
            c, d = b - g * (b - a), a + g * (b - a)
            _mflow(L, nr, nc, w, c, wz, tmp)
            fc = sign * _row(ce, wz)
            _mflow(L, nr, nc, w, d, wz, tmp)
            fd = sign * _row(ce, wz)
            for _ in range(60):
                if fc <= 0 or fd <= 0:
                    break
                if fc < fd:
                    b, d, fd = d, c, fc
                    c = b - g * (b - a)
                    _mflow(L, nr, nc, w, c, wz, tmp)
                    fc = sign * _row(ce, wz)
                else:
                    a, c, fc = c, d, fd
                    d = a + g * (b - a)
                    _mflow(L, nr, nc, w, d, wz, tmp)
                    fd = sign * _row(ce, wz)
            if fc < fd:
                s_min, e_min = c, sign * fc
            else:
                s_min, e_min = d, sign * fd
            if e_min == 0 or _sgn(e_min) != sign:
                cross = True
                limit = s_min
        if cross:
            s = 0.0
            ws[:] = w
            while True:
                # first zero in [0, limit - s] by dyadic bisection (the simulator's)
                lim = limit - s
                lo = 0.0
                lo_w[:] = ws
                width = 1.0
                for q in range(1, L.shape[0]):
                    width *= 0.5
                    mid = lo + width
                    if mid > lim:
                        continue
                    _mul(L, q, nr, nc, lo_w, tmp)
                    e_mid = _row(ce, tmp)
                    if e_mid != 0 and _sgn(e_mid) == sign:
                        lo = mid
                        lo_w[:] = tmp
                _mul(L, last, nr, nc, lo_w, wz)
                frac = min(lo + width, lim)
                # the reset, on the physical state
                _mv(Vr, wz, zp)
                for i in range(N):
                    zr[i] = a_r[i] * zp[i]
                _mv(Wr, zr, ws)
                s += frac
                if count >= max_resets:
                    w[:] = ws
                    return sign, count, j, 1
                step_index[count] = j
                step_frac[count] = s
                for i in range(N):
                    states[count, i] = zr[i]
                count += 1
                # the side e leaves zero to: probes past the merge offset until e stands
                # clear of the rounding of the physical state's e and of its value there
                scale = 0.0
                e0 = 0.0
                for i in range(N):
                    scale += abs(h[i]) * abs(zr[i])
                    e0 += h[i] * zr[i]
                noise = max(64 * 2.220446049250313e-16 * scale, 10 * abs(e0))
                new_sign, p = -sign, -1.0
                q = max(q_first, 1)
                while q > 0:
                    fr = 2.0 ** -q
                    if fr > 1.0 - s:
                        break
                    _mflow(L, nr, nc, ws, fr, wz, tmp)
                    probe = _row(ce, wz)
                    if abs(probe) > noise:
                        new_sign, p = _sgn(probe), fr
                        break
                    q -= 3
                sign = new_sign
                if p < 0:
                    _mflow(L, nr, nc, ws, 1.0 - s, w_end, tmp)
                    e_end = _row(ce, w_end)
                    break
                ws[:] = wz
                s += p
                # the quick return after the command's jump
                back = -1.0
                for q in range(10, 0, -1):
                    fr = 2.0 ** -q
                    if fr > 1.0 - s:
                        break
                    _mul(L, q, nr, nc, ws, tmp)
                    v = _row(ce, tmp)
                    if v == 0 or _sgn(v) != sign:
                        back = fr
                        break
                if back >= 0:
                    limit = s + back
                    continue
                limit = 1.0
                _mflow(L, nr, nc, ws, 1.0 - s, w_end, tmp)
                e_end = _row(ce, w_end)
                if not (e_end == 0 or _sgn(e_end) != sign):
                    break
        finite = True
        for i in range(N):
            w[i] = w_end[i]
            if not np.isfinite(w_end[i]):
                finite = False
        if not finite:
            return sign, count, j + 1, 2
        if e_end != 0:
            sign = _sgn(e_end)
    return sign, count, n_steps, 0


class ModalMarch:
    """:meth:`ExactFlow.march` of the forward run on the modal coordinates of ``F``
    (:func:`_modal_advance`), for a ladder of ``levels`` levels ``h 2^-q``, ``q < levels``.

    Requires the closed-form flow with a spectrum of real modes and conjugate pairs
    (:func:`available`)."""

    def __init__(self, F: Flow, h: float, levels: int, q_first: int):
        real, upper, partner = _pairs(F)
        lam, V, Vinv = F.lam, F.V, F.Vinv
        self.nr, self.nc = real.size, upper.size
        N = lam.size
        ex = np.multiply.outer(h * 2.0 ** -np.arange(levels), lam)
        ex = np.exp(np.maximum(ex.real, -700.0) + 1j * ex.imag)
        self.L = np.ascontiguousarray(np.concatenate(
            [ex[:, real].real, ex[:, upper].real, ex[:, upper].imag], axis=1))
        Vu, Vp = V[:, upper], V[:, partner]
        self.Vr = np.ascontiguousarray(np.concatenate(
            [V[:, real].real, Vu.real + Vp.real, Vp.imag - Vu.imag], axis=1))
        self.Wr = np.ascontiguousarray(np.concatenate(
            [Vinv[real].real, Vinv[upper].real, Vinv[upper].imag], axis=0))
        rows = []
        for key in ("e", "de"):
            r = F.rowsV[key]
            d = r[upper] + np.conj(r[partner])
            rows.append(np.ascontiguousarray(np.concatenate([r[real].real, d.real, -d.imag])))
        self.ce, self.cde = rows
        self.h_row = np.ascontiguousarray(F.h, dtype=float)
        self.a_r = np.ascontiguousarray(F.r, dtype=float)
        self.q_first = int(q_first)
        self._buffers = None  # the outputs of the march, reused (capacity decreases)
        assert self.Vr.shape == (N, N) and self.Wr.shape == (N, N)

    def march(self, z, sign: float, n_steps: int, max_resets: int):
        """Advance the physical state ``z`` (in place) over ``n_steps`` steps, as
        :meth:`ExactFlow.march` with ``store_states``: ``(sign, offsets, states, status,
        steps)``."""
        N = z.size
        cap = int(max_resets)
        if self._buffers is None or self._buffers[0].size < cap:  # one set per run
            self._buffers = (np.empty(cap, dtype=np.int64), np.empty(cap), np.empty((cap, N)))
        idx, frac, states = self._buffers
        w = self.Wr @ z
        sign, count, steps, status = _modal_advance(
            self.L, self.nr, self.nc, self.ce, self.cde, self.Vr, self.Wr, self.h_row,
            self.a_r, w, float(sign), int(n_steps), self.q_first, cap, idx, frac, states)
        z[:] = self.Vr @ w
        offsets = idx[:count] + frac[:count]
        return float(sign), offsets, states[:count].copy(), int(status), int(steps)


def available(F: Flow) -> bool:
    """The modal march applies: closed-form flow, real modes and conjugate pairs."""
    return bool(F.eig) and _pairs(F) is not None


__all__ = ["ModalMarch", "available"]
