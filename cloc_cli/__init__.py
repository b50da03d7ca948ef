"""cloc: design and evaluation of reset-based and complex-order (CLOC) controllers.

The library is the product; the ``cloc`` CLI is one client of it. Main entry points:

* :func:`load_controller`, :func:`load_plant` -- YAML specs to objects (Hz at the boundary).
* :class:`Controller` -- a chain of blocks compiling to one :class:`ResetSystem`.
* :func:`describing_function` -- DF/HOSIDF, vectorised over frequency.
* :func:`open_loop`, :func:`loop_summary` -- DF-based loop analysis.
* :func:`close_loop` -- closed-loop assembly shared by stability and simulation.
"""

from .analysis import (
    LoopSummary,
    crossover_frequency,
    gain_margin,
    kp_for_crossover,
    local_slopes,
    loop_summary,
    lower_gain_margin,
    open_loop,
    phase_crossings,
)
from .closedloop import ClosedLoop, close_loop
from .controller import Controller
from .crone import complex_order_response, crone_poles_zeros, target_slopes
from .df import HarmonicResponse, describing_function
from .errors import AnalysisError, ClocError, SpecError
from .plant import Plant, plant_from_linear, plant_from_tf, read_frf_csv
from .spec import load_controller, load_plant
from .system import ResetSystem, from_linear, series

__version__ = "0.1.0"

__all__ = [
    "AnalysisError", "ClocError", "ClosedLoop", "Controller", "HarmonicResponse", "LoopSummary",
    "Plant", "ResetSystem", "SpecError", "close_loop", "complex_order_response",
    "crone_poles_zeros", "crossover_frequency", "describing_function", "from_linear",
    "gain_margin", "kp_for_crossover", "lower_gain_margin", "phase_crossings", "load_controller",
    "load_plant", "local_slopes",
    "loop_summary", "open_loop", "plant_from_linear", "plant_from_tf", "read_frf_csv", "series",
    "target_slopes",
]
