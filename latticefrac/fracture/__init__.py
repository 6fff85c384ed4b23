"""Fracture (Section 4 of the paper) under displacement, gauge (cmod) or dissipation control, or event by event.

- ``options``: ``SecantOptions``, the tolerances and limits of the secant iteration;
- ``problem``: ``FractureProblem``, ``StepResult``, targets and element-size checks;
- ``secant``: ``SecantState``, the trial and committed state and its secant iteration (eq. 23);
- ``response``: what the facets respond with (the paper's springs, or the homogeneous model);
- ``driver``: ``run`` (a generator of ``StepResult``), ``run_controlled`` (the same under any
  control), ``execute`` (run to the end for observers) and ``summarize`` (the JSON summary);
- ``control`` and ``indirect``: the cmod and dissipation controls (``run_cmod``,
  ``run_dissipation``); ``events``: event-by-event analysis (``run_events``).

Names are imported on first use, so that ``latticefrac.fracture.options`` stays light.
"""

from importlib import import_module
from typing import Any

_LAZY = {
    "SecantOptions": "options",
    "ElementSizeWarning": "problem",
    "FractureProblem": "problem",
    "StepResult": "problem",
    "StepScalars": "problem",
    "RunRecord": "driver",
    "admissible_element_length": "problem",
    "check_element_size": "problem",
    "local_strength": "problem",
    "onset_openings": "problem",
    "uniform_targets": "problem",
    "SHEAR_PATH_INTERVALS": "secant",
    "SecantState": "secant",
    "EventState": "events",
    "run_events": "events",
    "SawTooth": "sawtooth",
    "sawtooth": "sawtooth",
    "execute": "driver",
    "run": "driver",
    "run_controlled": "driver",
    "run_cmod": "indirect",
    "run_dissipation": "indirect",
    "summarize": "driver",
}

__all__ = sorted(_LAZY)


def __getattr__(name: str) -> Any:
    if name not in _LAZY:
        raise AttributeError(f"module 'latticefrac.fracture' has no attribute {name!r}")
    return getattr(import_module(f"latticefrac.fracture.{_LAZY[name]}"), name)
