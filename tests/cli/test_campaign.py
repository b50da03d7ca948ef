"""`cloc campaign` end to end: a campaign killed (SIGKILL) mid-run resumes to byte-identical
outputs, and 1 or 2 workers give identical outputs."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from ..conftest import CONFIGS, ROOT

SPEC = f"""name: tiny
experiment: {CONFIGS / 'experiments' / 'spyder.yaml'}
controllers:
  - {CONFIGS / 'controllers' / 'pid.yaml'}
  - {CONFIGS / 'controllers' / 'cglp_pid.yaml'}
samples: 4
seed: 3
chunk_size: 1
perturbations:
  mass: {{distribution: uniform, low: 0.9, high: 1.1}}
  delay_samples: {{distribution: uniform, low: 0, high: 1}}
  extra_resonance:
    probability: 1
    frequency_hz: {{distribution: loguniform, low: 500, high: 2000}}
    damping: {{distribution: fixed, value: 0.02}}
    relative_gain: {{distribution: uniform, low: -0.1, high: 0.1}}
"""


def _files(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.is_file()}


def test_campaign_resumes_after_kill_and_workers_agree(tmp_path, runner, cli_app):
    spec = tmp_path / "tiny.yaml"
    spec.write_text(SPEC)
    # reference: one worker, uninterrupted
    res = runner.invoke(cli_app, ["campaign", str(spec), "--workers", "1", "--out",
                                  str(tmp_path / "w1")])
    assert res.exit_code == 0, res.output
    w1 = _files(tmp_path / "w1" / "campaign" / "tiny")
    assert set(w1) >= {"samples.csv", "metrics.csv", "table2.csv", "ranks.csv",
                       "kendall_tau.csv", "variants.csv", "distributions.png", "ranks.png"}
    assert not (tmp_path / "w1" / "campaign" / "tiny" / "checkpoint").exists()
    rows = w1["metrics.csv"].decode().splitlines()
    assert len(rows) == 1 + 2 * 4 * 4  # controllers x samples x references
    # two workers: identical bytes, figures included
    res = runner.invoke(cli_app, ["campaign", str(spec), "--workers", "2", "--out",
                                  str(tmp_path / "w2")])
    assert res.exit_code == 0, res.output
    assert _files(tmp_path / "w2" / "campaign" / "tiny") == w1
    # killed with SIGKILL once some chunks are checkpointed, then resumed
    out = tmp_path / "killed"
    ckpt = out / "campaign" / "tiny" / "checkpoint"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.Popen([sys.executable, "-m", "cloc_cli", "campaign", str(spec),
                             "--workers", "1", "--out", str(out)], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 120
    try:
        while time.monotonic() < deadline and proc.poll() is None:
            if ckpt.is_dir() and len(list(ckpt.glob("chunk_*.npz"))) >= 2:
                break
            time.sleep(0.02)
        assert proc.poll() is None, "the campaign finished before it could be killed"
        proc.send_signal(signal.SIGKILL)
    finally:
        proc.wait(timeout=30)
    n_done = len(list(ckpt.glob("chunk_*.npz")))
    assert 2 <= n_done < 8
    assert not (out / "campaign" / "tiny" / "table2.csv").exists()
    res = runner.invoke(cli_app, ["campaign", str(spec), "--workers", "1", "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert f"resumed {n_done} of 8 chunks" in res.output
    assert _files(out / "campaign" / "tiny") == w1


def test_campaign_spec_errors(tmp_path, runner, cli_app):
    spec = tmp_path / "bad.yaml"
    spec.write_text(SPEC.replace("samples: 4", "samplez: 4"))
    res = runner.invoke(cli_app, ["campaign", str(spec), "--out", str(tmp_path)])
    assert res.exit_code == 2 and "samplez" in res.output
    spec.write_text(SPEC.replace("low: 0.9, high: 1.1", "low: 1.1, high: 0.9"))
    res = runner.invoke(cli_app, ["campaign", str(spec), "--out", str(tmp_path)])
    assert res.exit_code == 2 and "perturbations.mass" in res.output
    assert not (tmp_path / "campaign").exists()


def test_campaign_options_are_checked_first_with_their_names(tmp_path, runner, cli_app):
    """Every run option is a library argument checked by `cloc_cli.arguments` (ParameterError
    mapped to the option), before the spec is read; nothing is written."""
    spec = tmp_path / "tiny.yaml"
    spec.write_text(SPEC)
    for option, value in (("--workers", "0"), ("--samples", "0"), ("--samples", "100001"),
                          ("--seed", "-1"), ("--scheduler-timeout", "0"),
                          ("--scheduler-timeout", "1e9")):
        res = runner.invoke(cli_app, ["campaign", str(spec), option, value, "--out",
                                      str(tmp_path / "out")])
        assert res.exit_code == 2, (option, value, res.output)
        lines = [ln for ln in res.output.splitlines() if ln.strip()]
        assert len(lines) == 1 and lines[0].startswith(f"error: {option}: expected"), lines
    assert not (tmp_path / "out").exists()


def test_campaign_delay_key_is_the_campaigns(tmp_path, runner, cli_app):
    """`delay_samples: fixed -3` named the experiment's `computation_delay_samples`."""
    spec = tmp_path / "tiny.yaml"
    spec.write_text(SPEC.replace("delay_samples: {distribution: uniform, low: 0, high: 1}",
                                 "delay_samples: {distribution: fixed, value: -3}"))
    res = runner.invoke(cli_app, ["campaign", str(spec), "--out", str(tmp_path / "out")])
    assert res.exit_code == 2
    lines = [ln for ln in res.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and "perturbations.delay_samples" in lines[0], lines
    assert "computation_delay_samples" not in res.output
