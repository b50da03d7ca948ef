"""Helpers of the reliability tests (tests/test_reliability_*.py): run the CLI in a bounded
subprocess, check the one-line error contract, and small specs that run in well under a second."""

from __future__ import annotations

import contextlib
import os
import resource
import subprocess
import sys
import textwrap
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "configs"
PLANT = CONFIGS / "plant" / "spyder.yaml"

#: A one-pair CLOC tuning problem: ``step 0.5`` gives 5 combinations (one chunk, < 1 s).
TUNE_SMALL = """\
kind: cloc
name: {name}
alpha: -0.5
beta: 0.9475
n: 1
band_hz: [11.2415, 1124.29]
step: 0.5
points: 5
top: 2
"""

#: A FORE CgLp from its corners (no search, one figure): the cheapest tune run.
TUNE_CGLP = """\
kind: cglp
name: {name}
order: 1
f_r_hz: 50
f_ralpha_hz: 35
f_f_hz: 1500
"""

#: Three pairs: ``--step 0.01`` is 201^3 = 8.1 M combinations in 248 chunks (several seconds).
TUNE_BIG = """\
kind: cloc
name: {name}
alpha: -0.5
beta: 0.9475
n: 3
band_hz: [11.2415, 1124.29]
"""

CONTROLLER = """\
name: {name}
controller:
  blocks:
    - type: clegg
"""


def write(folder: Path, filename: str, text: str) -> Path:
    path = Path(folder) / filename
    path.write_text(textwrap.dedent(text))
    return path


@dataclass
class Run:
    code: int | None  # None: killed at the time limit
    stdout: str
    stderr: str
    seconds: float

    @property
    def output(self) -> str:
        return self.stdout + self.stderr


def _limits(memory_bytes: int | None):
    def apply():
        os.setsid()  # own process group: a timeout kills the pool workers too
        if memory_bytes is not None:
            resource.setrlimit(resource.RLIMIT_AS, (memory_bytes, memory_bytes))
    return apply


def cloc_env(**extra: str) -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    env.update(extra)
    return env


CLOC_MAIN = "from cloc_cli.cli import main; main()"


def cloc_argv(*args: str) -> list[str]:
    return [sys.executable, "-c", CLOC_MAIN, *map(str, args)]


def run_cloc(*args, timeout: float = 120, memory_gb: float | None = None, cwd=None) -> Run:
    """``cloc ARGS`` in a subprocess of its own group, killed (code None) at ``timeout`` s,
    with an optional address-space limit (so a runaway allocation fails fast, not the box)."""
    mem = None if memory_gb is None else int(memory_gb * 2**30)
    t0 = time.perf_counter()
    proc = subprocess.Popen(cloc_argv(*args), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=cloc_env(), cwd=cwd, preexec_fn=_limits(mem))
    try:
        out, err = proc.communicate(timeout=timeout)
        code = proc.returncode
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, 9)
        out, err = proc.communicate()
        code = None
    return Run(code, out, err, time.perf_counter() - t0)


@contextlib.contextmanager
def address_space_limit(extra_gb: float):
    """This process may map at most ``extra_gb`` GiB more while the block runs (the soft
    ``RLIMIT_AS`` above the current size, restored after): the in-process twin of
    :func:`run_cloc`'s ``memory_gb``, so that a runaway allocation fails fast with a
    MemoryError instead of filling the machine."""
    size_kb = next(int(line.split()[1]) for line in
                   Path("/proc/self/status").read_text().splitlines()
                   if line.startswith("VmSize:"))
    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    limit = size_kb * 1024 + int(extra_gb * 2**30)
    if hard != resource.RLIM_INFINITY:
        limit = min(limit, hard)
    resource.setrlimit(resource.RLIMIT_AS, (limit, hard))
    try:
        yield
    finally:
        resource.setrlimit(resource.RLIMIT_AS, (soft, hard))


def invoke_cloc(*args, memory_gb: float | None = None, timeout: float = 120.0) -> Run:
    """``cloc ARGS`` in this process (typer's CliRunner: no interpreter start-up and imports to
    pay), with an optional limit on what it may map more; stdout and stderr apart, as
    :func:`run_cloc` gives them. An exception the command let out is raised here.

    ``timeout`` (s) is :func:`run_cloc`'s in-process twin: a command that hangs past it makes
    faulthandler dump every thread's stack and end this process (the test run fails, with
    where it hung), instead of hanging the suite."""
    import faulthandler

    from typer.testing import CliRunner

    from cloc_cli.cli import app

    limit = (contextlib.nullcontext() if memory_gb is None
             else address_space_limit(memory_gb))
    t0 = time.perf_counter()
    faulthandler.dump_traceback_later(timeout, exit=True)
    try:
        with limit:
            res = CliRunner().invoke(app, [str(a) for a in args])
    finally:
        faulthandler.cancel_dump_traceback_later()
    if res.exception is not None and not isinstance(res.exception, SystemExit):
        raise res.exception
    return Run(res.exit_code, res.stdout, res.stderr, time.perf_counter() - t0)


def assert_one_error_line(output: str, *fragments: str, only: bool = False) -> str:
    """Exit-2 contract: one ``error: ...`` line, no traceback, containing every fragment (and,
    with ``only``, no other non-empty line at all); returns the line."""
    lines = [ln for ln in output.strip().splitlines() if ln.strip()]
    assert "Traceback" not in output and "Exception ignored" not in output, output[-3000:]
    errors = [ln for ln in lines if ln.startswith("error: ")]
    assert len(errors) == 1, output[-3000:]
    if only:
        assert len(lines) == 1, output[-3000:]
    for fragment in fragments:
        assert fragment in errors[0], errors[0]
    return errors[0]


def children_of(pid: int) -> list[int]:
    """Live (non-zombie) processes whose parent is ``pid`` (Linux /proc)."""
    out = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
        except OSError:
            continue
        fields = stat[stat.rindex(")") + 2:].split()
        if int(fields[1]) == pid and fields[0] != "Z":
            out.append(int(entry.name))
    return out


def alive(pid: int) -> bool:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat[stat.rindex(")") + 2:].split()[0] != "Z"
