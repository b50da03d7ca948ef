"""The closed-loop steady state of reset loops for periodic inputs (``cloc predict``).

Modules, by concern:

* :mod:`.hosisf`: the HOSISF and pseudo-sensitivity (the literature's two-resets
  approximation, vectorised over frequency, any plant).
* The exact periodic orbit: :mod:`.flow` (the loop's exact flow with the input generator in the
  state), :mod:`.events` (every zero of the error resets the loop), :mod:`.newton` (multiple
  shooting, exact Jacobian, multipliers), :mod:`.forward` (run forward from rest to a first
  guess), :mod:`.orbit` (:func:`periodic_orbit`, the orchestration).
* :mod:`.prediction`: :func:`predict_steady_state` on a grid (exact where it converges, HOSISF
  elsewhere).
* :mod:`.validation`: both paths against the independent exact simulation
  (:mod:`cloc_cli.simulation.exact`) and the sampled loop of ``cloc simulate``.
* :mod:`.references`: error estimates on the experiment's scans repeated (periodic references).
"""

from .flow import INPUTS, FourierInput
from .hosisf import Hosisf, hosisf
from .orbit import PeriodicOrbit, periodic_orbit
from .prediction import METHODS, SteadyStatePrediction, predict_steady_state
from .validation import Validation, validate_steady_state

__all__ = ["INPUTS", "METHODS", "FourierInput", "Hosisf", "hosisf", "PeriodicOrbit",
           "periodic_orbit", "SteadyStatePrediction", "predict_steady_state", "Validation",
           "validate_steady_state"]
