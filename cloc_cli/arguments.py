"""The one validator of the arguments several commands share (``workers``, ``seed``, sample
rates, time limits). Each raises :class:`ParameterError` named by the library argument, which
the CLI maps to its option (``workers`` -> ``--workers``)."""

from __future__ import annotations

import math
from collections.abc import Iterable

from .errors import ParameterError

#: Upper bound of ``workers`` (processes of the local pool).
MAX_WORKERS = 512
#: Largest sample rate any command simulates or exports (Hz): above it a loop of the paper's
#: length needs more samples than a run may hold (see the per-command sample bounds).
MAX_SAMPLE_RATE_HZ = 1e7


def _is_int(value) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def check_workers(workers, name: str = "workers") -> int:
    """``workers`` as an int in [1, MAX_WORKERS]."""
    if not _is_int(workers) or not 1 <= workers <= MAX_WORKERS:
        raise ParameterError(name, f"expected an integer from 1 to {MAX_WORKERS}; found "
                             f"{workers!r}")
    return int(workers)


def check_seed(seed, name: str = "seed") -> int:
    """``seed`` as a non-negative int below 2**63 (numpy's SeedSequence takes it)."""
    if not _is_int(seed) or not 0 <= seed < 2**63:
        raise ParameterError(name, f"expected an integer from 0 to 2**63 - 1; found {seed!r}")
    return int(seed)


def check_sample_rate(rate_hz, name: str = "sample_rate_hz", *,
                      maximum: float = MAX_SAMPLE_RATE_HZ) -> float:
    """A finite sample rate in (0, ``maximum``] Hz."""
    try:
        value = float(rate_hz)
    except (TypeError, ValueError):
        raise ParameterError(name, f"expected a sample rate in Hz; found {rate_hz!r}") from None
    if not math.isfinite(value) or value <= 0 or value > maximum:
        raise ParameterError(name, f"expected a sample rate above 0 and at most {maximum:g} Hz; "
                             f"found {rate_hz!r}")
    return value


def check_sample_rates(rates_hz: Iterable, name: str = "sample_rates") -> tuple[float, ...]:
    """Distinct sample rates, each as :func:`check_sample_rate`."""
    out = tuple(check_sample_rate(r, name) for r in rates_hz)
    if not out or len(set(out)) != len(out):
        raise ParameterError(name, f"expected distinct sample rates; found {list(rates_hz)!r}")
    return out


def check_time_limit(seconds, name: str = "time_limit_s") -> float | None:
    """``None`` (no limit) or a positive finite number of seconds."""
    if seconds is None:
        return None
    try:
        value = float(seconds)
    except (TypeError, ValueError):
        raise ParameterError(name, f"expected seconds; found {seconds!r}") from None
    if not math.isfinite(value) or value <= 0:
        raise ParameterError(name, f"expected a positive number of seconds; found {seconds!r}")
    return value
