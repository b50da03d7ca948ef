"""One BLAS thread while a campaign evaluates its (tiny) matrices.

numpy and scipy bundle OpenBLAS builds that start one thread per core. On the 5-20 state
matrices of a loop those threads cost more than they give, and in a process pool they multiply
(2 workers x 2 BLAS threads on 2 cores): measured on the 2-core machine, 40 Table II
evaluations took 3.8 s in one process and 13.4 s on two workers with the default threads,
0.6 s and 1.1 s with one. :func:`single_blas_thread` sets every loaded OpenBLAS to one thread
for the duration of a block and restores the previous counts (a no-op where none is found).
"""

from __future__ import annotations

import ctypes
from collections.abc import Iterator
from contextlib import contextmanager

_NAMES = (("scipy_openblas_get_num_threads64_", "scipy_openblas_set_num_threads64_"),
          ("scipy_openblas_get_num_threads", "scipy_openblas_set_num_threads"),
          ("openblas_get_num_threads64_", "openblas_set_num_threads64_"),
          ("openblas_get_num_threads", "openblas_set_num_threads"))


_CACHE: dict = {}


def _library_paths() -> list[str]:
    """The OpenBLAS builds numpy and scipy bundle (``numpy.libs``, ``scipy.libs``,
    ``.dylibs``), found by name; loading one that is already loaded returns the same library."""
    import importlib.util
    from pathlib import Path

    paths = []
    for pkg in ("numpy", "scipy"):
        spec = importlib.util.find_spec(pkg)
        if spec is None or spec.origin is None:
            continue
        root = Path(spec.origin).parent
        for folder in (root.parent / f"{pkg}.libs", root / ".dylibs"):
            if folder.is_dir():
                paths += sorted(str(p) for p in folder.glob("*openblas*"))
    return paths


def _openblas_controls() -> list[tuple]:
    """(get, set) thread-count functions of every bundled OpenBLAS (cached: a forked worker
    inherits the loaded libraries at the same addresses, so it keeps the parent's functions
    instead of loading them again, 13 ms of its first chunk)."""
    if "controls" in _CACHE:
        return _CACHE["controls"]
    controls = []
    for path in _library_paths():
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for get_name, set_name in _NAMES:
            get, set_ = getattr(lib, get_name, None), getattr(lib, set_name, None)
            if get is not None and set_ is not None:
                get.restype = ctypes.c_int
                set_.argtypes = [ctypes.c_int]
                controls.append((get, set_))
                break
    _CACHE["controls"] = controls
    return controls


@contextmanager
def single_blas_thread() -> Iterator[None]:
    """Run the block with one OpenBLAS thread in every loaded OpenBLAS."""
    controls = _openblas_controls()
    before = [get() for get, _ in controls]
    for _, set_ in controls:
        set_(1)
    try:
        yield
    finally:
        for (_, set_), n in zip(controls, before, strict=True):
            set_(n)
