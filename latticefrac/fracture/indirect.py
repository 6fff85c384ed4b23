"""Runs whose steps control something other than the imposed displacement (``fracture.control``):
``run_cmod``, a gauge's reading (indirect displacement control, as laboratory tests run under a
CMOD gauge), and ``run_dissipation``, the energy the softening law dissipates (dissipation-based
arc length, Gutierrez 2004). In both the load factor lambda (the imposed displacement, mm) is
an unknown of every step, so the load-point displacement may fall from one step to the next:
the run follows the equilibrium path through snap-back. Each yields a ``StepResult`` per step,
``control_value`` the controlled quantity, like ``driver.run``.
"""

from __future__ import annotations

import dataclasses
import itertools
import warnings
from collections.abc import Callable, Iterable, Iterator

import numpy as np

from latticefrac.errors import InputError
from latticefrac.fracture import control
from latticefrac.fracture.driver import StepOutcome, take_step
from latticefrac.fracture.problem import ElementSizeWarning, FractureProblem, StepResult
from latticefrac.fracture.secant import SecantState
from latticefrac.gauges import AttachedGauges, attach

STEPS_PER_TARGET = 10
"""A dissipation-controlled run takes at most this many steps per target of the problem, by default."""
GAUGE_RESPONSE = 1e-9
"""mm of gauge reading per mm of imposed displacement below which a gauge cannot control a run."""
ONSET_MARGIN = 1e-9
"""The elastic phase ends this fraction short of the first crack's load factor."""


def _positive_int(name: str, value: object) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise InputError(f"{name} must be an integer >= 1, got {value!r}")
    return int(value)


def _finite(name: str, value: object, unit: str, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise InputError(f"{name} must be a number of {unit}, got {value!r}")
    number = float(value)
    if not np.isfinite(number) or (positive and number <= 0) or number == 0:
        raise InputError(
            f"{name} must be a {'positive' if positive else 'nonzero'} finite number of {unit}, got {value!r}"
        )
    return number


def _state(problem: FractureProblem, solver: str, solver_options: dict[str, object]) -> SecantState:
    if not isinstance(problem, FractureProblem):
        raise InputError(f"problem must be a FractureProblem, got {type(problem).__name__}")
    state = SecantState(problem, solver, solver_options)
    if state.size_warning:
        warnings.warn(state.size_warning, ElementSizeWarning, stacklevel=3)
    return state


def _path(
    state: SecantState,
    gauges: AttachedGauges,
    controlled: control.Controlled,
    targets: Iterable[float],
    first_step: int = 0,
    limit: float = np.inf,
    after: Callable[[StepOutcome], None] | None = None,
) -> Iterator[StepResult]:
    """Take the steps to ``targets`` (values of ``controlled``), yielding each StepResult, until
    a step fails, the controlled quantity is exhausted, the load factor passes ``limit`` or the
    load has fallen below ``stop_fraction`` of the peak; ``after`` sees every converged outcome."""
    stop = state.problem.options.stop_fraction
    peak = abs(state.load)
    for step, target in enumerate(targets, start=first_step):
        outcome, result = take_step(state, step, target, gauges, controlled)
        if outcome.converged and step > 0 and ((outcome.finished and outcome.substeps == 0) or abs(state.lam) > limit):
            return  # nothing moved, or beyond the run's end (a separated specimen's floor): the last result stands
        peak = max(peak, abs(result.load))
        yield result
        if not outcome.converged or outcome.finished:
            return
        if stop > 0 and peak > 0 and abs(result.load) < stop * peak and step > 0:
            return
        if after is not None:
            after(outcome)


def run_cmod(
    problem: FractureProblem,
    solver: str = "auto",
    gauge: str | None = None,
    final: float | None = None,
    steps: int | None = None,
    **solver_options: object,
) -> Iterator[StepResult]:
    """Indirect displacement control: gauge ``gauge`` of ``problem.gauges`` (None: the only one,
    or the one named "cmod") reads final k / steps (mm) at step k = 1 ... ``steps`` (None: as
    many as ``problem.targets``), plus one step to where the first Gauss point would crack (if
    that comes before the end); lambda, the imposed displacement, follows. The run ends after
    the last step, once the load has fallen below ``options.stop_fraction`` of the peak, or at a
    step that fails (a last StepResult with converged False). InputError: no gauge, an unknown
    one, ``final`` missing, or a gauge that does not move with the load or moves the other way."""
    gauges = attach(problem.gauges, problem.lattice.nodes)
    index = control.gauge_index(gauges, gauge)
    if final is None:
        raise InputError("control 'cmod' needs the gauge's final reading: cmod_final (mm)")
    final = _finite("cmod_final", final, "mm")
    count = len(problem.targets) if steps is None else _positive_int("control_steps", steps)
    state = _state(problem, solver, solver_options)
    name = gauges.names[index]
    unit = state.unit_solution()
    per_unit = control.read_gauge(gauges, index, unit)
    onset = per_unit * state.onset_load_factor(unit) * (1.0 - ONSET_MARGIN)
    if not abs(per_unit) > GAUGE_RESPONSE:
        raise InputError(
            f"gauge {name!r} does not move under the load (reading {per_unit:.3g} mm per mm of imposed "
            "displacement): it cannot control the run; use control 'displacement' or another gauge"
        )
    if np.sign(per_unit) != np.sign(final):
        raise InputError(
            f"gauge {name!r} reads {per_unit:.3g} mm per mm of imposed displacement, but cmod_final is {final:g} mm: "
            "give a final reading of the sign the gauge moves with"
        )
    targets = final * np.arange(1, count + 1) / count
    if 0 < onset / final < 1:  # a step to the first crack: the curve keeps the elastic peak
        targets = np.insert(targets, np.searchsorted(targets / final, onset / final), onset)
    return _path(state, gauges, control.gauge_reading(gauges, index), targets.tolist())


def run_dissipation(
    problem: FractureProblem,
    solver: str = "auto",
    increment: float | None = None,
    max_steps: int | None = None,
    max_displacement: float | None = None,
    **solver_options: object,
) -> Iterator[StepResult]:
    """Dissipation-controlled arc length (Gutierrez 2004; ``control.DissipationConstraint``).

    Elastic phase: the imposed displacements of ``problem.targets`` below the first crack's
    load factor, then one step to just short of it (``onset_load_factor``). Then every step
    prescribes the law's dissipated energy to grow by an increment (N mm; None:
    ``control.default_increment``), which adapts (``control.adapted_increment``): it starts at
    ``control.FIRST_FRACTION`` of it; a step that needs more than ``control.TARGET_ITERATIONS``
    secant iterations per substep, or is cut, makes the next one smaller, and easy steps let it
    grow (at most twofold a step) up to ``increment``. ``StepResult.control_value`` is the
    imposed displacement in the elastic phase and the law's dissipated energy after it.

    The run ends after ``max_steps`` steps (None: ``STEPS_PER_TARGET`` x the targets), once
    lambda exceeds ``max_displacement`` (mm; None: the largest target), the load has fallen
    below ``options.stop_fraction`` of the peak, no Gauss point is left to dissipate the
    increment (the specimen has come apart), or at a step that fails (a last StepResult with
    converged False). The targets must be positive (the loaded dofs move along
    ``load_pattern``)."""
    targets = np.asarray(problem.targets, float)
    if not (targets > 0).all():
        raise InputError("control 'dissipation' needs positive imposed displacements (targets), got some <= 0")
    limit = (
        float(targets.max()) if max_displacement is None else _finite("max_displacement", max_displacement, "mm", True)
    )
    step_budget = STEPS_PER_TARGET * len(targets) if max_steps is None else _positive_int("max_steps", max_steps)
    first = (
        control.default_increment(problem)
        if increment is None
        else _finite("dissipation_increment", increment, "N mm", True)
    )
    state = _state(problem, solver, solver_options)
    return _dissipation_path(state, first, step_budget, limit)


def _dissipation_path(state: SecantState, first: float, step_budget: int, limit: float) -> Iterator[StepResult]:
    """The steps of ``run_dissipation`` (increment ``first``, N mm) from the state's start."""
    targets = state.problem.targets
    gauges = attach(state.problem.gauges, state.problem.lattice.nodes)
    onset = state.onset_load_factor() * (1.0 - ONSET_MARGIN)
    elastic = [float(t) for t in itertools.takewhile(lambda t: t < onset, targets)]
    if len(elastic) < len(targets):
        elastic.append(onset)
    step = 0
    for result in _path(state, gauges, control.IMPOSED_DISPLACEMENT, elastic):
        yield dataclasses.replace(result, control_value=state.law_dissipation)  # the curve's control: energy
        step += 1
        if not result.converged:
            return
    if len(elastic) == len(targets) and elastic[-1] != onset:
        return  # the run stays elastic
    state.previous = None  # the predictor extrapolates in the new control quantity
    state.control_value = state.law_dissipation
    size = [first * control.FIRST_FRACTION]  # cracking starts gently: the curve turns sharply there

    def adapt(outcome: StepOutcome) -> None:
        size[0] = control.adapted_increment(size[0], outcome.iterations, outcome.substeps, first)

    def dissipation_targets() -> Iterator[float]:
        for _ in range(step_budget - step):
            yield state.control_value + size[0]

    yield from _path(state, gauges, control.DISSIPATED_ENERGY, dissipation_targets(), step, limit, adapt)
