"""cloc: design and evaluation of reset-based and complex-order (CLOC) controllers.

The library is the product; the ``cloc`` CLI is one client of it. Main entry points:

* :func:`load_controller`, :func:`load_plant` -- YAML specs to objects (Hz at the boundary).
* :class:`Controller` -- a chain of blocks compiling to one :class:`ResetSystem`.
* :func:`describing_function` -- DF/HOSIDF, vectorised over frequency.
* :func:`open_loop`, :func:`loop_summary` -- DF-based loop analysis.
* :func:`stability_margins`, :func:`phase_margin` -- DF margins, python-control's ``margin``
  style; :func:`base_linear_nyquist` -- base linear stability from a (measured) frequency response.
* :func:`bode_data` -- what ``cloc bode`` computes for one controller.
* :func:`close_loop` -- closed-loop assembly shared by stability and simulation.
* :mod:`blocks` -- the controller blocks (``blocks.CgLp(order=1, f_r_hz=50, gamma=0.1)``).

Units (docs/api.md): functions take and return rad/s (python-control's ``omega``) and SI values;
specs, block fields (``*_hz``) and reports (:class:`LoopSummary`, CSVs) speak Hz and the spec's
units. Plants and controllers may be python-control ``TransferFunction``/``StateSpace`` objects
(a ``FrequencyResponseData`` is a measured FRF).
"""

import importlib

#: Public name -> module defining it, imported on first use (PEP 562): importing the package
#: (and ``cloc --help``) does not pull in python-control, scipy or numba. ``blocks`` is the
#: module itself.
_EXPORTS = {
    "BodeData": "analysis.bode",
    "bode_data": "analysis.bode",
    "LoopSummary": "analysis.loop",
    "NyquistCheck": "analysis.loop",
    "StabilityMargins": "analysis.loop",
    "base_linear_nyquist": "analysis.loop",
    "crossover_frequency": "analysis.loop",
    "gain_margin": "analysis.loop",
    "local_slopes": "analysis.loop",
    "loop_summary": "analysis.loop",
    "lower_gain_margin": "analysis.loop",
    "open_loop": "analysis.loop",
    "phase_crossings": "analysis.loop",
    "phase_margin": "analysis.loop",
    "stability_margins": "analysis.loop",
    "AnalysisError": "errors",
    "ClocError": "errors",
    "ParameterError": "errors",
    "SpecError": "errors",
    "read_frf_csv": "io.frf",
    "load_controller": "io.specs",
    "load_plant": "io.specs",
    "blocks": "model.blocks",
    "ClosedLoop": "model.closedloop",
    "close_loop": "model.closedloop",
    "Controller": "model.controller",
    "kp_for_crossover": "model.controller",
    "complex_order_response": "model.crone",
    "crone_poles_zeros": "model.crone",
    "target_slopes": "model.crone",
    "HarmonicResponse": "model.df",
    "describing_function": "model.df",
    "linear_phase_deg": "model.phase",
    "Plant": "model.plant",
    "plant_from_linear": "model.plant",
    "plant_from_tf": "model.plant",
    "ResetSystem": "model.system",
    "from_linear": "model.system",
    "series": "model.system",
    "ClocWarning": "errors",
    "single_blas_thread": "simulation._blas",
    # one library function per command (cloc_cli/api/), each returning one Result
    "Result": "api._result",
    "Table": "api._result",
    "bode": "api.bode",
    "tune": "api.tune",
    "simulate": "api.simulate",
    "table2": "api.table2",
    "campaign": "api.campaign",
    "check_stability": "api.stability",
    "predict": "api.predict",
    "export": "api.export",
    "BodeResult": "api.bode",
    "describing_function_response": "api.bode",
    "DescribingFunctionResponse": "api.bode",
    "KpChoice": "model.controller",
    "TuneReport": "api.tune",
    "DesignReport": "api.tune",
    "CglpReport": "api.tune",
    "SimulateResult": "api.simulate",
    "Table2Result": "api.table2",
    "CampaignResult": "api.campaign",
    "StabilityResult": "api.stability",
    "PredictResult": "api.predict",
    "ExportResult": "api.export",
}
_MODULES = {"blocks"}


def __getattr__(name: str):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'cloc_cli' has no attribute {name!r}")
    target = importlib.import_module(f".{module}", __name__)
    value = target if name in _MODULES else getattr(target, name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))

__version__ = "0.1.0"

__all__ = sorted(_EXPORTS)
