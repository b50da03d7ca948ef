"""Issue #10 items 2-4: every wait on a scheduler is bounded, pool workers die with their
parent, and losing every dask worker stops with one line (exit 2) keeping the checkpoints."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from http.server import SimpleHTTPRequestHandler, ThreadingHTTPServer

import pytest

from ._reliability import (
    TUNE_BIG,
    TUNE_SMALL,
    alive,
    assert_one_error_line,
    children_of,
    cloc_argv,
    cloc_env,
    invoke_cloc,
    run_cloc,
    write,
)

pytestmark = pytest.mark.skipif(sys.platform != "linux", reason="uses /proc and signals")


class _Quiet(SimpleHTTPRequestHandler):
    def log_message(self, *args):  # keep the test output clean
        pass


@pytest.fixture
def http_server():
    """A TCP service that is not a dask scheduler (it answers only HTTP)."""
    server = ThreadingHTTPServer(("127.0.0.1", 0), _Quiet)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    yield f"tcp://127.0.0.1:{server.server_address[1]}"
    server.shutdown()
    server.server_close()


def test_scheduler_that_is_not_dask_is_bounded(http_server, tmp_path):
    """An HTTP server at the address used to hang ``cloc tune`` for ever (400 s and more).
    In this process (the wait is under test, not the interpreter: the exit noise of a bad
    address is checked in a subprocess below)."""
    spec = write(tmp_path, "t.yaml", TUNE_SMALL.format(name="t"))
    res = invoke_cloc("tune", spec, "--scheduler", http_server, "--scheduler-timeout", "3",
                      "--out", tmp_path / "out", timeout=90)  # a hang ends the run, as before
    assert res.code == 2, (res.code, res.seconds, res.stderr[-2000:])
    assert res.seconds < 30, res.seconds  # bound 3 s, plus start-up on a loaded machine
    assert_one_error_line(res.stderr, "--scheduler", http_server, only=True)
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").rglob("*.npz"))


@pytest.mark.parametrize("address", ["foo", "tcp://127.0.0.1:1"])
def test_bad_scheduler_address_leaves_no_client_noise(address, tmp_path):
    """Malformed addresses gave the right line, then a ``Client.__del__`` traceback at exit and
    23 s of waiting (a subprocess, to see what the interpreter prints at exit)."""
    spec = write(tmp_path, "t.yaml", TUNE_SMALL.format(name="t"))
    res = run_cloc("tune", spec, "--scheduler", address, "--scheduler-timeout", "2", "--out",
                   tmp_path / "out", timeout=60)
    assert res.code == 2, (res.code, res.stderr[-2000:])
    assert res.seconds < 25, res.seconds
    assert_one_error_line(res.stderr, "--scheduler", only=True)


@pytest.mark.parametrize("address", ["foo", "", "http://127.0.0.1:8787", "tcp://[::1",
                                     "tcp://127.0.0.1:99999", "tcp://127.0.0.1:1",
                                     "tcp://host with space:1"])
def test_malformed_or_closed_scheduler_address(address, tmp_path, runner, cli_app):
    spec = write(tmp_path, "t.yaml", TUNE_SMALL.format(name="t"))
    t0 = time.perf_counter()
    res = runner.invoke(cli_app, ["tune", str(spec), "--scheduler", address,
                                  "--scheduler-timeout", "2", "--out", str(tmp_path / "out")])
    assert res.exit_code == 2, res.output[-2000:]
    assert time.perf_counter() - t0 < 10
    assert_one_error_line(res.output, "--scheduler", only=True)


def _wait_for(predicate, timeout: float, step: float = 0.05) -> bool:
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        if predicate():
            return True
        time.sleep(step)
    return predicate()


def _chunks(folder):
    return list(folder.rglob("chunk_*.npz"))


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM])
def test_pool_workers_die_with_their_parent(sig, tmp_path):
    """Killed mid-sweep, ``cloc tune`` used to leave its pool workers (~150 MB each) alive for
    minutes, stuck on a pipe write."""
    spec = write(tmp_path, "t.yaml", TUNE_BIG.format(name="big"))
    out = tmp_path / "out"
    proc = subprocess.Popen(cloc_argv("tune", spec, "--step", "0.01", "--workers", "2",
                                      "--out", out), env=cloc_env(),
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    workers: list[int] = []
    try:
        assert _wait_for(lambda: len(_chunks(out)) >= 1, 120), "no chunk was checkpointed"
        workers = children_of(proc.pid)
        assert workers, "expected pool worker processes"
        os.kill(proc.pid, sig)
        proc.wait(timeout=30)
        gone = _wait_for(lambda: not any(alive(p) for p in workers), 10)
        assert gone, f"orphaned workers still alive 10 s after the parent died: {workers}"
    finally:
        for pid in [proc.pid, *workers]:
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        proc.wait(timeout=30)


def test_a_pool_worker_killed_from_outside_is_one_line(tmp_path):
    """A worker killed mid-sweep (e.g. by the out-of-memory killer) gave a BrokenProcessPool
    traceback; it is one line naming --workers, and the finished chunks are kept."""
    spec = write(tmp_path, "t.yaml", TUNE_BIG.format(name="big"))
    out = tmp_path / "out"
    proc = subprocess.Popen(cloc_argv("tune", spec, "--step", "0.01", "--workers", "2",
                                      "--out", out), env=cloc_env(), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        assert _wait_for(lambda: len(_chunks(out)) >= 1, 120), "no chunk was checkpointed"
        os.kill(children_of(proc.pid)[0], signal.SIGKILL)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == 2, err[-3000:]
    assert_one_error_line(err, "--workers", "kept in")
    assert _chunks(out)


@pytest.fixture
def dask_cluster(tmp_path):
    """A scheduler and one worker (no nanny: killing it loses it for good), as processes."""
    sched_file = tmp_path / "scheduler.json"
    env = cloc_env()
    procs = [subprocess.Popen([sys.executable, "-m", "dask", "scheduler", "--host",
                               "127.0.0.1", "--port", "0", "--dashboard-address", ":0",
                               "--scheduler-file", str(sched_file)], env=env,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                              start_new_session=True)]
    try:
        assert _wait_for(sched_file.exists, 60, 0.2), "scheduler did not start"
        time.sleep(0.5)
        address = json.loads(sched_file.read_text())["address"]
        worker = subprocess.Popen([sys.executable, "-m", "dask", "worker", address,
                                   "--nworkers", "1", "--nthreads", "1", "--no-nanny",
                                   "--no-dashboard", "--local-directory", str(tmp_path / "w")],
                                  env=env, stdout=subprocess.DEVNULL,
                                  stderr=subprocess.PIPE, text=True, start_new_session=True)
        procs.append(worker)
        yield address, worker
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
            p.wait(timeout=30)


def test_losing_every_dask_worker_stops_with_one_line(dask_cluster, tmp_path):
    """Losing the only worker mid-run gave a 58-line ``FutureCancelledError`` traceback; the run
    must stop with one line, exit 2, keep its checkpoints, and a rerun must resume them."""
    address, worker = dask_cluster
    spec = write(tmp_path, "t.yaml", TUNE_BIG.format(name="big"))
    out = tmp_path / "out"
    # step 0.02: 101^3 combinations in 32 chunks, a few seconds on one dask worker thread;
    # scheduler timeout 10 s: with 3 s a scheduler busy on a loaded machine (or beside another
    # pytest-xdist worker) once did not answer before the first chunk (waited < 40 s still holds)
    proc = subprocess.Popen(cloc_argv("tune", spec, "--step", "0.02", "--scheduler", address,
                                      "--scheduler-timeout", "10", "--out", out),
                            env=cloc_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)
    try:
        started = _wait_for(lambda: len(_chunks(out)) >= 1 or proc.poll() is not None, 120)
        assert started and proc.poll() is None, proc.stderr.read()[-3000:] if started else ""
        worker.kill()
        t_kill = time.monotonic()
        _, err = proc.communicate(timeout=90)
        waited = time.monotonic() - t_kill
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == 2, err[-3000:]
    assert waited < 40, waited
    assert_one_error_line(err, "worker")
    kept = _chunks(out)
    assert kept, "checkpoints were not kept"
    # the rerun in this process with one worker (resuming is under test, not the pool: the
    # pool tests above start one); before, a second interpreter and two pool workers
    res = invoke_cloc("tune", spec, "--step", "0.02", "--workers", "1", "--out", out)
    assert res.code == 0, res.stderr[-3000:]
    assert "resumed" in res.stderr


# ------------------------------------------------------------------ the one chunk runner


def _square(offset: int, chunk: int) -> int:
    return chunk * chunk + offset


class _MemoryStore:
    """A ChunkStore-like store in memory (what the runner needs of one)."""

    def __init__(self, stored=None):
        self.stored = dict(stored or {})
        self.saved: dict = {}

    def open(self, key, n_chunks, ranges=None):
        self.key = key
        return dict(self.stored)

    def save(self, chunk, arrays):
        self.saved[chunk] = arrays


def test_runner_gathers_in_chunk_order_and_resumes():
    import numpy as np

    from cloc_cli.parallel import run_chunks

    def encode(r):
        return {"v": np.array([r])}

    def decode(chunk, arrays):
        if arrays["v"].shape != (1,):
            raise ValueError("arrays do not fit")
        return int(arrays["v"][0])

    plain = run_chunks(_square, (1,), 6, workers=1)
    assert plain.results == tuple(c * c + 1 for c in range(6)) and plain.resumed == 0
    assert run_chunks(_square, (1,), 6, workers=2).results == plain.results
    store = _MemoryStore({2: {"v": np.array([5])}, 4: {"v": np.zeros((2, 2))}})
    run = run_chunks(_square, (1,), 6, store=store, key="k", encode=encode, decode=decode,
                     warn=False)
    assert run.resumed == 1 and run.results[2] == 5  # taken from the store as it is
    assert sorted(store.saved) == [0, 1, 3, 4, 5]  # chunk 4 did not fit: recomputed
    assert len(run.warnings) == 1 and "chunk 4" in run.warnings[0] \
        and "recomputing" in run.warnings[0]


def test_runner_checks_its_arguments_first():
    from cloc_cli.errors import ParameterError
    from cloc_cli.parallel import run_chunks

    for kwargs, name in (({"workers": 0}, "workers"), ({"workers": True}, "workers"),
                         ({"scheduler_timeout_s": 0}, "scheduler_timeout_s"),
                         ({"scheduler_timeout_s": float("nan")}, "scheduler_timeout_s"),
                         ({"store": _MemoryStore()}, "store")):
        with pytest.raises(ParameterError) as info:
            run_chunks(_square, (0,), 2, **kwargs)
        assert info.value.parameter == name


def test_campaign_honours_scheduler_timeout(http_server):
    """`cloc campaign` ignored `scheduler_timeout_s` (a service that is not dask held it for
    the 10 s default); the library argument bounds the wait now."""
    from cloc_cli.api.campaign import campaign, load
    from cloc_cli.parallel import SchedulerError

    from ._reliability import CONFIGS

    camp = load(None, controllers=[CONFIGS / "controllers" / "pid.yaml"],
                experiment=CONFIGS / "experiments" / "spyder.yaml", samples=1)
    t0 = time.perf_counter()
    with pytest.raises(SchedulerError):
        campaign(camp, scheduler=http_server, scheduler_timeout_s=1.0)
    assert time.perf_counter() - t0 < 8.0
