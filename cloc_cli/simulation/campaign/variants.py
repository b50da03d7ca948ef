"""Controller variant grids: every combination of the axes of a :class:`VariantGridSpec`.

The grid is counted before anything is built (:func:`variant_count`: ``reset_order: all`` over
``n`` reset lags is ``n!`` orders), so a grid larger than the campaign's ``limit_variants`` is
refused at once (8 lags used to build 40,320 variants for 103 s before refusing; 10 lags grew
past 2 GB).
"""

from __future__ import annotations

import itertools
import math

from ...errors import SpecError
from ...model.controller import Controller
from .schemas import VariantGridSpec


def _rebuilt(block, **updates):
    return type(block).model_validate({**block.model_dump(), **updates})


def _reset_lags(blocks) -> int:
    return max(len(b.a_rho) for b in blocks if getattr(b, "type", None) == "cloc")


def variant_count(controller: Controller, grid: VariantGridSpec) -> int:
    """Variants :func:`controller_variants` would build (a Python int, nothing built): the
    product of the axis lengths, ``n!`` for ``reset_order: all`` over ``n`` reset lags."""
    blocks = controller.blocks
    kinds = {getattr(b, "type", None) for b in blocks}
    count = 1
    for axis in ("nonreset_poles_factor", "lowpass_hz", "cglp_rolloff_hz"):
        values = getattr(grid, axis)
        if values is not None:
            count *= len(values)
    if grid.reset_order is not None:
        if grid.reset_order == "all":
            count *= math.factorial(_reset_lags(blocks)) if "cloc" in kinds else 1
        else:
            count *= len(grid.reset_order)
    return count


def controller_variants(controller: Controller, grid: VariantGridSpec
                        ) -> list[tuple[str, Controller, dict]]:
    """Every variant of ``controller`` on ``grid``: ``(label, controller, axis values)``.

    Raises :class:`SpecError` when an axis has nothing to act on (no ``cloc`` block for
    ``nonreset_poles_factor``/``reset_order``, no low-pass, no ``cglp`` block) or a reset order
    is not a permutation of the reset lags.
    """
    blocks = controller.blocks
    kinds = [getattr(b, "type", None) for b in blocks]
    axes: dict[str, list] = {}
    if grid.nonreset_poles_factor is not None:
        if "cloc" not in kinds:
            raise SpecError("expected a cloc block for nonreset_poles_factor; found none",
                            key_path="nonreset_poles_factor")
        axes["nonreset_poles_factor"] = list(grid.nonreset_poles_factor)
    if grid.reset_order is not None:
        if "cloc" not in kinds:
            raise SpecError("expected a cloc block for reset_order; found none",
                            key_path="reset_order")
        n = _reset_lags(blocks)
        orders = (list(itertools.permutations(range(n))) if grid.reset_order == "all"
                  else [tuple(o) for o in grid.reset_order])
        for o in orders:
            if sorted(o) != list(range(n)):
                raise SpecError(f"expected a permutation of 0..{n - 1}; found {list(o)}",
                                key_path="reset_order")
        axes["reset_order"] = orders
    if grid.lowpass_hz is not None:
        if not {"lowpass1", "lowpass2"} & set(kinds):
            raise SpecError("expected a lowpass1/lowpass2 block for lowpass_hz; found none",
                            key_path="lowpass_hz")
        axes["lowpass_hz"] = list(grid.lowpass_hz)
    if grid.cglp_rolloff_hz is not None:
        if "cglp" not in kinds:
            raise SpecError("expected a cglp block for cglp_rolloff_hz; found none",
                            key_path="cglp_rolloff_hz")
        axes["cglp_rolloff_hz"] = list(grid.cglp_rolloff_hz)
    if not axes:
        raise SpecError("expected at least one variant axis (nonreset_poles_factor, reset_order, "
                        "lowpass_hz, cglp_rolloff_hz); found none")
    names = list(axes)
    out = []
    for values in itertools.product(*(axes[k] for k in names)):
        setting = dict(zip(names, values, strict=True))
        new_blocks = []
        for b in blocks:
            kind = getattr(b, "type", None)
            if kind == "cloc":
                poles, zeros = b.poles_zeros_hz()
                upd = {}
                order = setting.get("reset_order")
                if order is not None:
                    upd.update(poles_hz=[float(poles[i]) for i in order],
                               zeros_hz=[float(z) for z in zeros],
                               a_rho=[float(b.a_rho[i]) for i in order],
                               alpha=b.alpha, n=None)
                    if b.nonreset_poles_hz is None and "nonreset_poles_factor" not in setting:
                        upd["nonreset_poles_hz"] = [float(v) for v in b.nonreset_poles()]
                fac = setting.get("nonreset_poles_factor")
                if fac is not None:
                    band = b.band()
                    if band is None:
                        raise SpecError("expected a band on the cloc block (band_hz or "
                                        "centre_hz + decades) for nonreset_poles_factor; found "
                                        "none", key_path="nonreset_poles_factor")
                    upd["nonreset_poles_hz"] = [float(fac * band[1])] * len(poles)
                new_blocks.append(_rebuilt(b, **upd) if upd else b)
            elif kind in ("lowpass1", "lowpass2") and "lowpass_hz" in setting:
                new_blocks.append(_rebuilt(b, f_hz=float(setting["lowpass_hz"])))
            elif kind == "cglp" and "cglp_rolloff_hz" in setting:
                new_blocks.append(_rebuilt(b, f_f_hz=float(setting["cglp_rolloff_hz"])))
            else:
                new_blocks.append(b)
        label = f"{controller.name} [{variant_text(setting)}]"
        variant = Controller(label, new_blocks, kp=controller.kp,
                             crossover_hz=controller.crossover_hz, plant=controller.plant,
                             description=controller.description, source=controller.source,
                             design_plant=controller.design_plant,
                             resolve_kp=controller.resolve_kp)
        out.append((label, variant, setting))
    return out


def variant_text(setting: dict) -> str:
    """Short text of a variant's axis values (``"wp 1.5 fh, order 1-0-2, lp 500 Hz"``)."""
    parts = []
    for k, v in setting.items():
        if k == "nonreset_poles_factor":
            parts.append(f"wp {v:g} fh")
        elif k == "reset_order":
            parts.append("order " + "-".join(str(i) for i in v))
        elif k == "lowpass_hz":
            parts.append(f"lp {v:g} Hz")
        elif k == "cglp_rolloff_hz":
            parts.append(f"ff {v:g} Hz")
    return ", ".join(parts)

