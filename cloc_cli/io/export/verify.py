"""Compile generated C, load it with ctypes and check it sample by sample against the simulation.

:func:`compile_c` builds the generated source with the system C compiler (``$CC``, else ``cc``,
``gcc`` or ``clang``) under ``-std=c99 -Wall -Wextra -pedantic`` (any diagnostic is recorded),
links it with a small driver that runs ``<prefix>_step_ff`` over arrays, and loads the shared
library. :func:`verify` drives it with the error sequences of recorded closed-loop runs
(:func:`~cloc_cli.simulation.realisation.record_runs`) and compares the command bit for bit: with
the simulation kernel's (double precision, simulation coordinates) or with the library's replay
of the same realisation in the same precision (single precision, cascade coordinates), whose
difference from the double-precision kernel is reported as well.
"""

from __future__ import annotations

import ctypes
import os
import shutil
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...errors import AnalysisError
from .c import CCode

WARNING_FLAGS = ("-std=c99", "-Wall", "-Wextra", "-pedantic")
#: Build folders: ``cloc-export-<host>-<pid>-<random>`` in the temporary folder; one whose
#: process is gone (killed while compiling) is removed by the next build after
#: :data:`STALE_BUILD_S` (another host's or an unnamed one after a day).
BUILD_PREFIX = "cloc-export-"
STALE_BUILD_S = 60.0
STALE_BUILD_UNKNOWN_S = 86400.0
#: Names of the verification driver: mixed case and a hyphen, which no generated identifier
#: (lower-case prefix) or macro (upper case) and no generated file (``<prefix>.c``) can equal.
DRIVER_FILE = "cloc-verify-driver.c"
DRIVE, STATE_AT, STATE_SIZE = "Cloc_verify_drive", "Cloc_verify_state_at", "Cloc_verify_state_size"
#: what the generated header asks for: no contraction into fused multiply-adds
FP_FLAGS = ("-ffp-contract=off",)
COMPILE_TIMEOUT_S = 120.0


def find_compiler() -> str | None:
    """Path of the system C compiler (``$CC``, ``cc``, ``gcc``, ``clang``), or None."""
    candidates = [os.environ.get("CC", "").strip(), "cc", "gcc", "clang"]
    for name in candidates:
        if name:
            path = shutil.which(name)
            if path:
                return path
    return None


@dataclass
class CompiledController:
    """A generated controller compiled into a shared library and loaded.

    Attributes
    ----------
    code : CCode
    compiler : str
    flags : tuple of str
        Flags of the controller's compilation.
    diagnostics : str
        The compiler's warnings for the controller source (empty: none).
    text_bytes, rodata_bytes : int or None
        Size of the controller object's code and constant data (``size -A``; None when the
        tool is missing).
    library : ctypes.CDLL
    """

    code: CCode
    compiler: str
    flags: tuple[str, ...]
    diagnostics: str
    text_bytes: int | None
    rodata_bytes: int | None
    library: ctypes.CDLL

    @property
    def dtype(self):
        return np.float32 if self.code.precision == "single" else np.float64

    def run(self, e, u_ff=None) -> tuple[np.ndarray, np.ndarray]:
        """Drive ``<prefix>_step_ff`` (or ``<prefix>_step`` without ``u_ff``) from rest.

        Returns
        -------
        u : ndarray, shape (K,), the C type's dtype
        reset : ndarray of bool, shape (K,)
        """
        e = np.ascontiguousarray(np.asarray(e, dtype=float).reshape(-1), dtype=self.dtype)
        use_ff = u_ff is not None
        ff = (np.ascontiguousarray(np.asarray(u_ff, dtype=float).reshape(-1), self.dtype)
              if use_ff else np.zeros(e.size, self.dtype))
        if ff.size != e.size:
            raise AnalysisError(f"expected error and feedforward of equal length; found "
                                f"{e.size}, {ff.size}")
        u = np.empty(e.size, self.dtype)
        reset = np.zeros(e.size, np.uint8)
        getattr(self.library, DRIVE)(e.ctypes.data, ff.ctypes.data, u.ctypes.data,
                                     reset.ctypes.data, e.size, int(use_ff))
        return u, reset.astype(bool)

    def state_at(self, e, u_ff, k: int) -> tuple[np.ndarray, int]:
        """The compiled state ``x`` at the start of sample ``k`` (after ``k`` steps from rest),
        shape (n,), and the faults counted up to there."""
        e = np.ascontiguousarray(np.asarray(e, dtype=float).reshape(-1), dtype=self.dtype)
        ff = (np.zeros(e.size, self.dtype) if u_ff is None else
              np.ascontiguousarray(np.asarray(u_ff, dtype=float).reshape(-1), self.dtype))
        x = np.zeros(max(self.code.n_states, 1), self.dtype)
        faults = getattr(self.library, STATE_AT)(e.ctypes.data, ff.ctypes.data, int(k),
                                                 int(u_ff is not None), x.ctypes.data)
        return x[:self.code.n_states], int(faults)


def _driver(code: CCode) -> str:
    p, real = code.prefix, code.real
    n = code.n_states
    copy = (f"    for (i = 0; i < {n}; ++i) {{\n        x[i] = s.x[i];\n    }}\n" if n
            else "    (void)x;\n")
    return (f"#include \"{code.header_name}\"\n\n"
            f"long {DRIVE}(const {real} *e, const {real} *u_ff, {real} *u,\n"
            f"                       unsigned char *reset, long n, int use_ff);\n"
            f"long {STATE_AT}(const {real} *e, const {real} *u_ff, long k, int use_ff,\n"
            f"                          {real} *x);\n"
            f"long {STATE_SIZE}(void);\n\n"
            f"long {DRIVE}(const {real} *e, const {real} *u_ff, {real} *u,\n"
            f"                       unsigned char *reset, long n, int use_ff)\n{{\n"
            f"    {p}_state s;\n    long k;\n    {p}_init(&s);\n"
            f"    for (k = 0; k < n; ++k) {{\n"
            f"        u[k] = use_ff ? {p}_step_ff(&s, e[k], u_ff[k]) : {p}_step(&s, e[k]);\n"
            f"        reset[k] = (unsigned char)s.reset;\n    }}\n    return n;\n}}\n\n"
            f"long {STATE_AT}(const {real} *e, const {real} *u_ff, long k, int use_ff,\n"
            f"                          {real} *x)\n{{\n"
            f"    {p}_state s;\n    long j;\n" + ("    int i;\n" if n else "")
            + f"    {p}_init(&s);\n"
            f"    for (j = 0; j < k; ++j) {{\n"
            f"        (void)(use_ff ? {p}_step_ff(&s, e[j], u_ff[j]) : {p}_step(&s, e[j]));\n"
            f"    }}\n" + copy + "    return (long)s.faults;\n}\n\n"
            f"long {STATE_SIZE}(void)\n{{\n    return (long)sizeof({p}_state);\n}}\n")


def remove_stale_builds(folder: str | Path | None = None, now: float | None = None
                        ) -> list[Path]:
    """Remove build folders of killed ``--verify`` runs from ``folder`` (default: the
    temporary folder); returns what was removed. A folder is removed only when its process is
    gone: named for this host with a dead pid and older than :data:`STALE_BUILD_S`, or (another
    host, or the unnamed form of older versions) older than :data:`STALE_BUILD_UNKNOWN_S`. A
    concurrent run's folder is never touched."""
    import re
    import time

    from ..artifacts import _HOST, _pid_alive

    root = Path(folder or tempfile.gettempdir())
    named = re.compile(rf"{re.escape(BUILD_PREFIX)}([0-9a-f]{{6}})-([0-9]+)-[a-z0-9_]+")
    now = time.time() if now is None else now
    removed = []
    try:
        candidates = list(root.glob(BUILD_PREFIX + "*"))
    except OSError:
        return removed
    for path in candidates:
        try:
            st = path.lstat()
        except OSError:
            continue
        if not path.is_dir() or path.is_symlink() or st.st_uid != os.getuid():
            continue
        m = named.fullmatch(path.name)
        age = now - st.st_mtime
        if m is not None and m.group(1) == _HOST:
            stale = age > STALE_BUILD_S and not _pid_alive(int(m.group(2)))
        else:
            stale = age > STALE_BUILD_UNKNOWN_S
        if stale:
            shutil.rmtree(path, ignore_errors=True)
            removed.append(path)
    return removed


def _run(cmd: list[str], cwd: Path) -> subprocess.CompletedProcess:
    try:
        return subprocess.run(cmd, cwd=cwd, capture_output=True, text=True,
                              timeout=COMPILE_TIMEOUT_S, check=False)
    except subprocess.TimeoutExpired:
        raise AnalysisError(f"the C compiler did not finish within {COMPILE_TIMEOUT_S:g} s: "
                            f"{' '.join(cmd)}") from None


def _sizes(obj: Path, cwd: Path) -> tuple[int | None, int | None]:
    tool = shutil.which("size")
    if tool is None:
        return None, None
    out = _run([tool, "-A", str(obj)], cwd)
    if out.returncode != 0:
        return None, None
    sizes: dict[str, int] = {}
    for line in out.stdout.splitlines():
        parts = line.split()
        if len(parts) >= 2 and parts[0].startswith(".") and parts[1].isdigit():
            sizes[parts[0]] = sizes.get(parts[0], 0) + int(parts[1])
    text = sum(v for k, v in sizes.items() if k == ".text" or k.startswith(".text."))
    rodata = sum(v for k, v in sizes.items() if k.startswith(".rodata"))
    return text, rodata


def compile_c(code: CCode, compiler: str | None = None, optimise: str = "-O2",
              extra_flags: tuple[str, ...] = ()) -> CompiledController:
    """Compile and load generated C (the controller plus a verification driver).

    Parameters
    ----------
    code : CCode
    compiler : str, optional
        Compiler command (default :func:`find_compiler`).
    optimise : str
        Optimisation flag, e.g. ``"-O2"``, ``"-O0"``.
    extra_flags : tuple of str
        Appended to the controller's flags (e.g. ``("-march=native",)``).

    Raises
    ------
    AnalysisError
        No compiler, a compilation error, or a timeout.
    """
    cc = compiler or find_compiler()
    if cc is None:
        raise AnalysisError("expected a C compiler for --verify ($CC, cc, gcc or clang); found "
                            "none on PATH")
    flags = WARNING_FLAGS + (optimise,) + FP_FLAGS + ("-fPIC",) + tuple(extra_flags)
    from ..artifacts import _HOST

    remove_stale_builds()
    with tempfile.TemporaryDirectory(prefix=f"{BUILD_PREFIX}{_HOST}-{os.getpid()}-") as tmp:
        work = Path(tmp)
        (work / code.header_name).write_text(code.header)
        (work / code.source_name).write_text(code.source)
        (work / DRIVER_FILE).write_text(_driver(code))
        obj = work / f"{code.prefix}.o"
        out = _run([cc, *flags, "-c", code.source_name, "-o", obj.name], work)
        if out.returncode != 0:
            raise AnalysisError(f"the generated C did not compile ({cc}): "
                                f"{out.stderr.strip().splitlines()[-1:] or out.returncode}")
        diagnostics = out.stderr.strip()
        text, rodata = _sizes(obj, work)
        drv = _run([cc, "-std=c99", optimise, *FP_FLAGS, "-fPIC", "-c", DRIVER_FILE,
                    "-o", "cloc-verify-driver.o"], work)
        lib = work / "cloc-verify.so"
        link = _run([cc, "-shared", "-o", lib.name, obj.name, "cloc-verify-driver.o"], work) \
            if drv.returncode == 0 else drv
        if link.returncode != 0:
            raise AnalysisError(f"could not build the verification library ({cc}): "
                                f"{link.stderr.strip()[-300:]}")
        library = ctypes.CDLL(str(lib))  # mapped: stays valid after the folder is removed
    ptr = ctypes.c_void_p
    getattr(library, DRIVE).argtypes = [ptr, ptr, ptr, ptr, ctypes.c_long, ctypes.c_int]
    getattr(library, DRIVE).restype = ctypes.c_long
    getattr(library, STATE_AT).argtypes = [ptr, ptr, ctypes.c_long, ctypes.c_int, ptr]
    getattr(library, STATE_AT).restype = ctypes.c_long
    getattr(library, STATE_SIZE).argtypes = []
    getattr(library, STATE_SIZE).restype = ctypes.c_long
    return CompiledController(code, cc, flags, diagnostics, text, rodata, library)


# --------------------------------------------------------------------------------------------
# verification against recorded runs


def _bits(a: np.ndarray) -> np.ndarray:
    return a.view(np.int32 if a.dtype == np.float32 else np.int64)


@dataclass(frozen=True)
class RunCheck:
    """The compiled step against one recorded run.

    Attributes
    ----------
    reference : str; samples, resets : int
        Reference key, samples compared, kernel resets among them.
    against : {"kernel", "replay"}
        What must match bit for bit: the simulation kernel's command, or the library's replay
        of the same realisation in the same precision.
    mismatches : int
        Samples whose command differs in any bit from ``against``.
    reset_mismatches : int
        Samples where the C code's reset decision differs from ``against``'s.
    max_abs_vs_kernel : float
        ``max |u_C - u_kernel|`` (command units; 0 for a bit-exact double export).
    first : Mismatch or None
        The first sample whose command or reset decision differs.
    """

    reference: str
    samples: int
    resets: int
    against: str
    mismatches: int
    reset_mismatches: int
    max_abs_vs_kernel: float
    first: Mismatch | None = None

    def row(self) -> dict:
        return {"reference": self.reference, "samples": self.samples, "resets": self.resets,
                "against": self.against, "mismatches": self.mismatches,
                "reset_mismatches": self.reset_mismatches,
                "max_abs_vs_kernel": self.max_abs_vs_kernel}


@dataclass(frozen=True)
class Mismatch:
    """The first differing sample of a run: what the C and its target did there.

    Attributes
    ----------
    sample : int
    e : float
        The error fed to both (m).
    u_c, u_target : float
        Commands of the compiled C and of the target (kernel or replay).
    reset_c, reset_target : bool
    state_c, state_target : tuple of float
        Controller states at the start of the sample (the C's, read through the driver; the
        library replay's).
    """

    sample: int
    e: float
    u_c: float
    u_target: float
    reset_c: bool
    reset_target: bool
    state_c: tuple
    state_target: tuple

    def sentence(self) -> str:
        return (f"first at sample {self.sample} (e = {self.e!r} m): C u = {self.u_c!r}, "
                f"expected {self.u_target!r}; reset C {int(self.reset_c)}, expected "
                f"{int(self.reset_target)}; state at the start of the sample: C "
                f"{list(self.state_c)}, expected {list(self.state_target)}")


RUN_CHECK_COLUMNS = ("reference", "samples", "resets", "against", "mismatches",
                     "reset_mismatches", "max_abs_vs_kernel")


@dataclass(frozen=True)
class Verification:
    """Result of :func:`verify`.

    Attributes
    ----------
    prefix, precision, coordinates : str
    compiler : str; flags : tuple of str; diagnostics : str
    text_bytes, rodata_bytes : int or None
    checks : tuple of RunCheck
    """

    prefix: str
    precision: str
    coordinates: str
    compiler: str
    flags: tuple[str, ...]
    diagnostics: str
    text_bytes: int | None
    rodata_bytes: int | None
    checks: tuple[RunCheck, ...]

    @property
    def passed(self) -> bool:
        """No diagnostics, and every sample and reset decision equal."""
        return not self.diagnostics and all(c.mismatches == 0 and c.reset_mismatches == 0
                                            for c in self.checks)

    @property
    def samples(self) -> int:
        return sum(c.samples for c in self.checks)

    @property
    def resets(self) -> int:
        return sum(c.resets for c in self.checks)

    @property
    def max_abs_vs_kernel(self) -> float:
        return max((c.max_abs_vs_kernel for c in self.checks), default=0.0)

    def failure(self) -> str | None:
        """One sentence on why the check failed (None when it passed)."""
        if self.passed:
            return None
        if self.diagnostics:
            return (f"the generated C compiled with diagnostics under {' '.join(self.flags)}: "
                    f"{self.diagnostics[:300]}")
        bad = [c for c in self.checks if c.first is not None]
        what = ("the simulation kernel" if bad[0].against == "kernel"
                else f"the library's {self.precision}-precision replay")
        return (f"the compiled C differs from {what} on runs {[c.reference for c in bad]} "
                f"({bad[0].mismatches} commands, {bad[0].reset_mismatches} reset decisions on "
                f"run {bad[0].reference}); {bad[0].first.sentence()}; nothing written")


def verify(ctrl, code: CCode, runs, compiled: CompiledController | None = None,
           compiler: str | None = None) -> Verification:
    """Drive the compiled ``code`` of ``ctrl`` with recorded runs and compare sample by sample.

    Parameters
    ----------
    ctrl : DiscreteController
        The realisation ``code`` was generated from.
    code : CCode
    runs : list of RecordedRun
    compiled : CompiledController, optional
        Already compiled ``code`` (else compiled here).
    compiler : str, optional
    """
    from ...simulation.realisation import replay, state_at

    lib = compiled or compile_c(code, compiler)
    exact_kernel = code.precision == "double" and ctrl.coordinates == "simulation"
    checks = []
    for run in runs:
        u, reset = lib.run(run.e, run.u_ff)
        if exact_kernel:
            target, target_reset = run.u, run.reset
        else:
            rep = replay(ctrl, run.e, run.u_ff, code.precision)
            target, target_reset = rep.u, rep.reset
        target = np.asarray(target, u.dtype)
        differs = _bits(u) != _bits(target)
        reset_differs = reset != target_reset
        first = None
        bad = np.flatnonzero(differs | reset_differs)
        if bad.size:
            k = int(bad[0])
            x_c, _ = lib.state_at(run.e, run.u_ff, k)
            x_t = state_at(ctrl, run.e, run.u_ff, k, code.precision)
            first = Mismatch(k, float(run.e[k]), float(u[k]), float(target[k]),
                             bool(reset[k]), bool(target_reset[k]),
                             tuple(float(v) for v in x_c), tuple(float(v) for v in x_t))
        diff = np.abs(u.astype(float) - run.u)
        checks.append(RunCheck(run.reference, run.samples, int(run.reset.sum()),
                               "kernel" if exact_kernel else "replay", int(np.sum(differs)),
                               int(np.sum(reset_differs)),
                               float(np.nanmax(diff)) if diff.size else 0.0, first))
    return Verification(code.prefix, code.precision, ctrl.coordinates, lib.compiler, lib.flags,
                        lib.diagnostics, lib.text_bytes, lib.rodata_bytes, tuple(checks))
