"""Atomic artifact writing under ``<out>/<command>/...``.

Artifacts of one command are staged as temporary files next to their destinations and renamed
into place only when :meth:`ArtifactSet.commit` is called, so a failed run leaves no partial
artifact behind (and an earlier complete set stays intact). CSV numbers are written with
``repr(float)``: the shortest string that round-trips exactly (full precision, deterministic).
"""

from __future__ import annotations

import csv
import glob
import hashlib
import io
import math
import os
import re
import socket
import stat
import sys
import tempfile
import time
import unicodedata
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path

from ..errors import ParameterError


def shown_path(path) -> str:
    """``path`` as a CSV shows it: relative to the working folder when it lies inside it (so a
    run's CSVs do not depend on where the checkout is), else as given."""
    try:
        return Path(path).resolve().relative_to(Path.cwd().resolve()).as_posix()
    except (OSError, ValueError):  # outside the working folder (or no such folder)
        return str(path)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


# mkstemp creates 0600 files; artifacts get the usual 0666 & ~umask like any other file
_FILE_MODE = 0o666 & ~_umask()

#: Longest file-name stem :func:`safe_name` returns (bytes, ASCII): with a command's prefixes
#: and suffixes (``complex_order_<name>_1.png``) and the staging name around it, the result
#: stays far below the 255-byte limit of common file systems.
MAX_NAME_LENGTH = 80
_HASH_LENGTH = 8
_HOST = hashlib.sha256(socket.gethostname().encode()).hexdigest()[:6]
#: Staging files: ``.<file>.<host>-<pid>-<8 random>.tmp`` (host hash and pid tell whether the
#: run that wrote it is still alive); ``.<file>.<8 random>.tmp`` is the form before that.
_RANDOM = "[a-z0-9_]{8}"
#: A staging file whose writer is gone is removed once older than this (s): renames happen
#: within seconds of staging, so this only ever meets files of a killed run.
STALE_STAGING_S = 60.0
#: Staging files of the old form (no pid) or of another host are removed after this (s).
STALE_STAGING_UNKNOWN_S = 3600.0


def _write_temp(dest: Path, data: bytes) -> str:
    """Write ``data`` to a new temporary file beside ``dest`` (same file system, so a rename
    into place is atomic); returns its path."""
    fd, tmp = tempfile.mkstemp(prefix=f".{dest.name}.{_HOST}-{os.getpid()}-", suffix=".tmp",
                               dir=dest.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.chmod(tmp, _FILE_MODE)
    except BaseException:
        os.unlink(tmp)
        raise
    return tmp


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # EPERM: it exists, owned by someone else
        return True
    return True


def remove_stale_staging(dest: str | Path, now: float | None = None) -> list[Path]:
    """Remove staging files of ``dest`` left behind by a killed run; returns what was removed.

    Only files named exactly as :func:`_write_temp` names them for ``dest``
    (``.<name>.<host>-<pid>-<random>.tmp``, or the older ``.<name>.<random>.tmp``) are touched,
    and only when their writer is gone: a dead pid on this host and older than
    :data:`STALE_STAGING_S`, or, when that cannot be told (older form, another host), older
    than :data:`STALE_STAGING_UNKNOWN_S`. A concurrent run's staging file is never removed.
    """
    dest = Path(dest)
    name = re.escape(dest.name)
    ours = re.compile(rf"\.{name}\.([0-9a-f]{{6}})-([0-9]+)-{_RANDOM}\.tmp")
    old = re.compile(rf"\.{name}\.{_RANDOM}\.tmp")
    now = time.time() if now is None else now
    removed = []
    try:
        candidates = list(dest.parent.glob(f".{glob.escape(dest.name)}.*.tmp"))
    except OSError:
        return removed
    for path in candidates:
        m = ours.fullmatch(path.name)
        if m is None and old.fullmatch(path.name) is None:
            continue
        try:
            st = path.lstat()
        except OSError:
            continue
        if not stat.S_ISREG(st.st_mode):
            continue
        age = now - st.st_mtime
        if m is not None and m.group(1) == _HOST:
            stale = age > STALE_STAGING_S and not _pid_alive(int(m.group(2)))
        else:
            stale = age > STALE_STAGING_UNKNOWN_S
        if stale:
            try:
                path.unlink()
                removed.append(path)
            except OSError:
                pass
    return removed


def safe_name(name: str, default: str = "spec") -> str:
    """The one file-name form of a user's name, for every artifact and checkpoint path.

    ``"CgLp-PID (GFORE)"`` -> ``"CgLp-PID_GFORE"``: letters are folded to ASCII (``é`` ->
    ``e``), runs of anything but ``A-Z a-z 0-9 . _ -`` become ``_``, and leading/trailing
    ``. _ -`` are dropped, so the result is never empty, ``.``, ``..``, hidden, an option-like
    ``-x``, or a path. When that loses more than punctuation (non-ASCII characters, leading
    dots, an empty result, or a name longer than :data:`MAX_NAME_LENGTH`, which is cut), a
    short hash of the whole name is appended (``"Привет"`` -> ``"spec-1b1f4e84"``), so such
    names never merge. Names that differ only in punctuation or spaces (``"a b"``, ``"a_b"``)
    get the same file name; commands check their inputs' names are distinct.

    Parameters
    ----------
    name : str
        Any display name.
    default : str
        Stem used when nothing file-safe is left (itself file-safe).
    """
    text = str(name).strip()
    folded = unicodedata.normalize("NFKD", text).encode("ascii", "ignore").decode()
    slug = re.sub(r"[^A-Za-z0-9._-]+", "_", folded).strip("._-")
    lossy = not text.isascii() or text.startswith(".") or not slug
    if len(slug) > MAX_NAME_LENGTH - _HASH_LENGTH - 1:
        slug = slug[:MAX_NAME_LENGTH - _HASH_LENGTH - 1].rstrip("._-")
        lossy = True
    if not lossy:
        return slug
    digest = hashlib.sha256(text.encode("utf-8", "surrogatepass")).hexdigest()[:_HASH_LENGTH]
    return f"{slug or default}-{digest}"


def format_value(value) -> str:
    """CSV cell text: full-precision floats, empty for None/NaN, ints and strings as they are."""
    if value is None:
        return ""
    # numpy scalars without importing numpy here (none exist unless it is imported): this
    # module is imported by the CLI at start-up
    np = sys.modules.get("numpy")
    if isinstance(value, bool) or (np is not None and isinstance(value, np.bool_)):
        return "1" if value else "0"
    if isinstance(value, int) or (np is not None and isinstance(value, np.integer)):
        return str(int(value))
    if isinstance(value, float) or (np is not None and isinstance(value, np.floating)):
        v = float(value)
        if math.isnan(v):
            return ""
        if math.isinf(v):
            return ""  # never write inf: undefined cells are empty, like NaN
        return repr(v)
    return str(value)


#: Rows formatted per batch by :func:`csv_text` (bounds the memory of a long generator).
#: Measured (2026-12-18, 60,000 rows x 10 floats, 11.8 MB of text): 256 to 8192 rows per
#: batch take the same time within noise (0.44-0.49 s CPU) at a peak of 23.7 MB; 32768 rows
#: 40 MB, the whole table in one batch 73 MB.
_CSV_BATCH = 8192


def _float_cells(values) -> list[str]:
    """:func:`format_value` of a column of python floats (and None): ``repr`` where finite,
    else empty; the same text cell by cell, without the per-cell type dispatch."""
    return ["" if v is None or v - v != 0 else repr(v) for v in values]


def _format_column(values: tuple) -> list[str]:
    """:func:`format_value` of every cell of a column, each type formatted in one pass (a
    column of one exact type is the usual case: python floats, ints, strings)."""
    kinds = set(map(type, values))
    if kinds <= {float, type(None)}:
        return _float_cells(values)
    if kinds == {str}:
        return list(values)
    if kinds == {int}:
        return list(map(int.__repr__, values))
    if kinds == {bool}:
        return ["1" if v else "0" for v in values]
    return list(map(format_value, values))


def csv_text(columns: Sequence[str], rows: Iterable[Mapping | Sequence]) -> str:
    """Render rows (mappings keyed by column, or sequences in column order) as CSV text; every
    cell is :func:`format_value` of its value (formatted column by column, per batch of rows)."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(columns)
    batch: list = []
    for row in rows:
        if type(row) is not tuple and type(row) is not list:  # noqa: E721 (exact types: fast)
            row = [row.get(c) for c in columns] if isinstance(row, Mapping) else list(row)
        batch.append(row)
        if len(batch) == _CSV_BATCH:
            _write_batch(writer, buf, batch)
            batch = []
    if batch:
        _write_batch(writer, buf, batch)
    return buf.getvalue()


def _write_batch(writer, buf, batch: list) -> None:
    width = len(batch[0])
    if width < 2 or any(len(row) != width for row in batch):  # ragged or one column: csv's
        writer.writerows([format_value(v) for v in row] for row in batch)  # rules, per cell
        return
    cols = [_format_column(col) for col in zip(*batch, strict=True)]
    if any(_needs_quotes(col) for col in cols):
        writer.writerows(zip(*cols, strict=True))
        return
    # no cell csv would quote: the same text joined directly
    buf.write("\n".join(map(",".join, zip(*cols, strict=True))))
    buf.write("\n")


def _needs_quotes(cells: list[str]) -> bool:
    """Whether csv.writer (minimal quoting, ``,`` and ``"``) would quote any of ``cells``."""
    text = "".join(cells)
    return "," in text or '"' in text or "\n" in text or "\r" in text


class ArtifactSet:
    """Staged, atomic writes of one command's artifacts.

    Parameters
    ----------
    out_dir : path
        Root output folder (``results/`` by default in the CLI).
    command : str
        Sub-folder, e.g. ``"bode"``.

    Use as a context manager: on normal exit the staged files are renamed into place; on an
    exception they are deleted.
    """

    def __init__(self, out_dir: str | Path, command: str):
        self.root = Path(out_dir) / command
        self._staged: list[tuple[Path, Path]] = []
        self._created: list[Path] = []
        self.written: list[Path] = []

    def path(self, relpath: str | Path) -> Path:
        """Destination of ``relpath`` under :attr:`root`; a path that could leave it (absolute,
        ``..``, empty or hidden parts) is a programming error: build parts with
        :func:`safe_name`."""
        parts = Path(relpath).parts
        if (not parts or Path(relpath).is_absolute()
                or any(p in ("", ".", "..") or p.startswith(".") for p in parts)):
            raise ValueError(f"artifact path {str(relpath)!r} is not a plain relative path")
        return self.root / relpath

    def _mkdirs(self, folder: Path) -> None:
        missing = []
        probe = folder
        while not probe.exists() and probe != probe.parent:
            missing.append(probe)
            probe = probe.parent
        folder.mkdir(parents=True, exist_ok=True)
        self._created.extend(reversed(missing))

    def _stage(self, relpath: str | Path, data: bytes) -> Path:
        dest = self.path(relpath)
        folded = str(dest).casefold()
        if any(str(d).casefold() == folded for _, d in self._staged):
            self.discard()
            raise ParameterError("name", f"expected distinct output files; found {relpath!s} "
                                 "twice (a spec name equals another output's name): rename "
                                 "the spec")
        try:
            self._mkdirs(dest.parent)
            tmp = _write_temp(dest, data)
        except OSError as err:
            self.discard()
            raise ParameterError("out", "expected a writable output folder; found "
                                 f"{err.strerror or err} "
                                 f"at {dest.parent}") from None
        self._staged.append((Path(tmp), dest))
        return dest

    def write_text(self, relpath: str | Path, text: str) -> Path:
        return self._stage(relpath, text.encode())

    def write_bytes(self, relpath: str | Path, data: bytes) -> Path:
        return self._stage(relpath, data)

    def write_csv(self, relpath: str | Path, columns: Sequence[str],
                  rows: Iterable[Mapping | Sequence]) -> Path:
        return self.write_text(relpath, csv_text(columns, rows))

    def write_png(self, relpath: str | Path, fig, dpi: int = 120) -> Path:
        """Render a matplotlib figure to PNG (deterministic metadata) and close it."""
        import matplotlib.pyplot as plt

        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=dpi, metadata={"Software": None})
        plt.close(fig)
        return self._stage(relpath, buf.getvalue())

    def commit(self) -> list[Path]:
        """Rename every staged file into place (all destinations are checked first)."""
        for _, dest in self._staged:
            if dest.is_dir():
                self.discard()
                raise ParameterError("out",
                                     f"expected to write the file {dest}; found a folder there")
        try:
            for tmp, dest in self._staged:
                os.replace(tmp, dest)
                self.written.append(dest)
        except OSError as err:
            self.discard()
            raise ParameterError("out", f"expected a writable output folder; found {err}") from None
        self._staged.clear()
        self._created.clear()
        for dest in self.written:
            remove_stale_staging(dest)
        return self.written

    def discard(self) -> None:
        """Delete the staged files and the folders this set created for them."""
        for tmp, _ in self._staged:
            tmp.unlink(missing_ok=True)
        self._staged.clear()
        for folder in reversed(self._created):
            try:
                folder.rmdir()  # only if empty
            except OSError:
                pass
        self._created.clear()

    def __enter__(self) -> ArtifactSet:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.commit()
        else:
            self.discard()


def check_output_dir(out_dir: str | Path, command: str | None = None) -> Path:
    """Check before any work that ``out_dir[/command]`` is, or can be made, a writable folder.

    Raises
    ------
    ParameterError
        Naming ``out``, when a path component is a file or the nearest existing folder is not
        writable.
    """
    root = Path(out_dir) if command is None else Path(out_dir) / command
    probe = root
    while not probe.exists():
        if probe == probe.parent:
            break
        probe = probe.parent
    if probe.exists() and not probe.is_dir():
        raise ParameterError("out", f"expected a folder; found a file {probe}")
    if probe.exists() and not _writable(probe):
        raise ParameterError("out", f"expected a writable folder; found {probe} not writable")
    return root


def _writable(folder: Path) -> bool:
    """Whether a file can be created in ``folder`` (tried, not inferred from the mode bits,
    which do not bind root, and say nothing of read-only mounts or immutable folders)."""
    if not os.access(folder, os.W_OK | os.X_OK):
        return False
    try:
        fd, probe = tempfile.mkstemp(prefix=f".cloc-probe.{_HOST}-{os.getpid()}-",
                                     suffix=".tmp", dir=folder)
    except OSError:
        return False
    os.close(fd)
    os.unlink(probe)
    return True


def write_atomic(path: str | Path, data: bytes) -> Path:
    """Write one file atomically (temp file in the same folder, then rename); used for files
    that must survive an interrupted run intact, such as tuning checkpoints."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = _write_temp(path, data)
    try:
        os.replace(tmp, path)
    except BaseException:
        os.unlink(tmp)
        raise
    remove_stale_staging(path)
    return path
