"""Benchmark targets: a missed target is reported in the benchmark's own lines and makes
``python -m bench`` exit 1, without losing the figures measured so far."""

from __future__ import annotations

missed: list[str] = []


def target(lines: list[str], ok: bool, what: str) -> None:
    """Record target ``what``; on a miss, append ``TARGET MISSED: what`` to ``lines``."""
    if not ok:
        missed.append(what)
        lines.append(f"TARGET MISSED: {what}")
