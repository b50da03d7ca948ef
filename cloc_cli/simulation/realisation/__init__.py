"""The discrete controller exactly as ``cloc simulate`` runs it: what ``cloc export`` writes.

Used only by ``cloc export`` (:mod:`cloc_cli.api.export`, :mod:`cloc_cli.io.export`). It is
computation, so it stays in the computation layers, and in ``simulation`` because it is the
simulation kernel's controller step: the arrays of
:func:`~cloc_cli.simulation.discrete.discretise_loop`, the anti-windup of
:func:`~cloc_cli.simulation.loop.anti_windup_gains`, runs recorded with
:func:`~cloc_cli.simulation.runs.run_controller`, and a numba twin of the kernel's controller part
(:mod:`.kernel`, named as such: the one copy the bit-for-bit export needs).

Modules: :mod:`.controller` (the realisation, its coordinates and the order of one step),
:mod:`.replay` (the step alone on an error sequence), :mod:`.runs` (recorded closed-loop runs and
the single-precision error), :mod:`.kernel` (numba).
"""

from .controller import (
    COORDINATES,
    PRECISIONS,
    DiscreteController,
    OperationCount,
    discrete_controller,
)
from .replay import Replay, replay, replay_reference, state_at
from .runs import (
    CANCELLATION_WARNING,
    IMPROVEMENT_FACTOR,
    TABLE2_REFERENCES,
    ConditioningReport,
    PrecisionError,
    RecordedRun,
    RunError,
    conditioning,
    precision_error,
    record_runs,
)

__all__ = ["CANCELLATION_WARNING", "COORDINATES", "IMPROVEMENT_FACTOR", "PRECISIONS",
           "TABLE2_REFERENCES", "ConditioningReport", "DiscreteController", "OperationCount",
           "PrecisionError", "RecordedRun", "Replay", "RunError", "conditioning",
           "discrete_controller", "precision_error", "record_runs", "replay",
           "replay_reference", "state_at"]
