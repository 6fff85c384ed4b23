"""The load-stepping driver: ``run`` yields a ``StepResult`` per load step; ``execute`` runs
to the end for observers (recorders, progress) and ``summarize`` makes the JSON summary.

The driver writes no files and imports no plotting or recording library: observers consume
what it yields.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from latticefrac.errors import InputError, LatticeFracError
from latticefrac.fracture import control
from latticefrac.fracture.bridge import bridge
from latticefrac.fracture.problem import (
    ElementSizeWarning,
    FractureProblem,
    StepResult,
    StepScalars,
    check_element_size,
    floor_state,
)
from latticefrac.fracture.secant import SecantState
from latticefrac.gauges import AttachedGauges, attach


def run(
    problem: FractureProblem, solver: str = "auto", partial_assembly: bool = True, **solver_options: object
) -> Iterator[StepResult]:
    """Yield a StepResult per target of ``problem.targets``; a step that does not converge is
    halved up to ``options.max_cuts`` times; if it still fails, a last StepResult with
    converged False and the reason is yielded and the run ends. The run also ends when the load
    has fallen below ``options.stop_fraction`` of the peak. ``partial_assembly=False``
    recomputes every element at every change (to measure what the partial refill saves);
    ``solver_options`` go to the solver (``reuse_analysis`` for CHOLMOD; ``reuse_hierarchy``,
    ``warm_start``, ``tolerance`` for AMG)."""
    state = SecantState(problem, solver, solver_options, partial_assembly)
    if state.size_warning:
        warnings.warn(state.size_warning, ElementSizeWarning, stacklevel=2)
    opts = problem.options
    gauges = attach(problem.gauges, problem.lattice.nodes)
    peak = 0.0
    for step, target in enumerate(np.asarray(problem.targets, dtype=float)):
        outcome, result = take_step(state, step, float(target), gauges)
        peak = max(peak, result.load)
        yield result
        if not outcome.converged:
            return
        if opts.stop_fraction > 0 and peak > 0 and result.load < opts.stop_fraction * peak and step > 0:
            return


@dataclass(frozen=True)
class StepOutcome:
    """How one load step went: converged, secant iterations and committed substeps over all its
    attempts, and why it failed (or a note on a converged step); ``finished``: the controlled
    quantity cannot go on (``control.ControlExhaustedError``), the run ends after this step."""

    converged: bool
    iterations: int
    substeps: int
    message: str
    finished: bool = False


def _next_target(current: float, increment: float, target: float) -> float:
    nxt = current + increment
    overshoot = (increment > 0 and nxt > target) or (increment < 0 and nxt < target)
    return target if overshoot or abs(target - nxt) < 1e-12 * abs(increment) else nxt


def advance(
    state: SecantState, step: int, target: float, controlled: control.Controlled = control.IMPOSED_DISPLACEMENT
) -> StepOutcome:
    """Move ``state`` to ``target``, the value of what the run controls (``controlled``: the
    imposed displacement, mm, by default; a gauge reading or the dissipated energy), by
    substeps: an attempt that does not converge is halved (up to ``max_cuts`` times, plus the
    onset cuts of ``max_new_cracks``), the finest cut is rescued by monotone iterations; a
    success lets the next substep grow again."""
    opts = state.problem.options
    start = state.control_value
    level, substeps, iterations, onset_cuts, rescued = 0, 0, 0, 0, 0
    failed: float | None = None  # the target of the last attempt that failed from the committed state
    while state.control_value != target:
        increment = (target - start) / 2**level
        nxt = _next_target(state.control_value, increment, target)
        if failed is not None and (nxt - failed) * increment >= 0 and level < opts.max_cuts + onset_cuts:
            level += 1  # that attempt failed already from here (increments count from the step's start)
            continue
        constraint = controlled.constraint(nxt)
        try:
            limit = opts.max_new_cracks if onset_cuts < opts.max_onset_cuts else 0
            ok, u, kappa, jump, its, lam = state.iterate(constraint, opts.monotone, limit)
            iterations += its
            if ok is None:
                # too many Gauss points reach onset at once: resolve which crack first
                onset_cuts += 1
                level += 1
                continue
            if not ok and not opts.monotone and level == opts.max_cuts:
                if opts.bridge and controlled is control.IMPOSED_DISPLACEMENT and nxt > state.lam:
                    bridged = bridge(state, nxt)  # the path may drop or turn back before nxt
                    iterations += bridged.iterations
                    substeps += bridged.substeps
                    if bridged.reached:
                        failed = None
                        continue
                # the last resort: damage growing monotonically within the step converges
                # where the plain iteration oscillates (it may crack a little too much)
                ok, u, kappa, jump, its, lam = state.iterate(constraint, True)
                iterations += its
                rescued += bool(ok)
        except control.ControlExhaustedError as exc:
            return StepOutcome(True, iterations, substeps, str(exc), finished=True)
        except LatticeFracError as exc:
            return StepOutcome(False, iterations, substeps, f"{type(exc).__name__}: {exc}")
        if ok:
            state.commit(lam, u, kappa, jump, nxt)
            substeps += 1
            level, failed = max(level - 1, 0), None
        elif level < opts.max_cuts + onset_cuts:
            level, failed = level + 1, nxt
        else:
            stalled = f" (or stalled for {opts.stagnation_window})" if opts.stagnation_window else ""
            unit = controlled.unit
            return StepOutcome(
                False,
                iterations,
                substeps,
                f"step {step} ({controlled.name} {target:.6g} {unit}) did not converge in {opts.max_iterations} "
                f"secant iterations{stalled} even after {opts.max_cuts} halvings "
                f"(last increment {increment:.3g} {unit}, reached {state.control_value:.6g} {unit})",
            )
    note = ""
    if rescued:
        note = (
            f"{rescued} substep(s) converged only with monotone damage growth: damage there may "
            "exceed the equilibrium's, which the energy balance error shows"
        )
    return StepOutcome(True, iterations, substeps, note)


def take_step(
    state: SecantState,
    step: int,
    target: float,
    gauges: AttachedGauges,
    controlled: control.Controlled = control.IMPOSED_DISPLACEMENT,
) -> tuple[StepOutcome, StepResult]:
    """``advance`` to ``target`` and the StepResult of where it got, with its time and counts."""
    t0 = time.perf_counter()
    factor_before = state.linear.stats.factorisations
    outcome = advance(state, step, target, controlled)
    result = _step_result(
        state,
        step,
        outcome.iterations,
        state.linear.stats.factorisations - factor_before,
        outcome.substeps,
        outcome.converged,
        outcome.message,
        time.perf_counter() - t0,
        gauges,
    )
    return outcome, result


def _step_result(
    state: SecantState,
    step: int,
    iterations: int,
    factorisations: int,
    substeps: int,
    converged: bool,
    message: str,
    seconds: float,
    gauges: AttachedGauges | None = None,
) -> StepResult:
    """The StepResult of the committed state. Stored energy: 1/2 r (E_n w_n^2 + E_s w_s^2) / L
    per area with the springs, 1/2 t . w with "homogeneous" (``response.facet_state``);
    dissipated: the law's ``dissipated(kappa)`` per area (kappa normal or effective, after
    ``problem.shear_coupling``) plus what the law does not count (the shear springs' release
    with "paper", closed normal springs' with "coupled", the auxiliary stresses' with
    "homogeneous", ``SecantState``). Jumps and tractions are the facets' own (total tractions
    with "homogeneous")."""
    problem = state.problem
    jump, stress, stored = state.response.facet_state(state.u, state.ratio)
    dissipated = (
        state.law_dissipation + state.shear_dissipation + state.compression_dissipation + state.auxiliary_dissipation
    )
    on_floor, detached = floor_state(problem.lattice, state.ratio, state.floor, state.prescribed, state.floor_cache)
    floor_force = float(np.abs(stress[:, :, 0] * state.area * on_floor).sum())
    return StepResult(
        step,
        float(state.lam),
        float(state.load),
        converged,
        iterations,
        factorisations,
        substeps,
        state.u.copy(),
        jump,
        stress,
        1.0 - state.ratio,
        state.kappa.copy(),
        int((state.kappa > state.w0).sum()),
        detached,
        floor_force,
        float(state.external_work),
        stored,
        dissipated,
        seconds,
        state.linear.stats.as_dict(),
        message,
        gauges.read(state.u) if gauges is not None else {},
        float(state.control_value),
    )


def gauge_curves(steps: Sequence[Any]) -> dict[str, list[float]]:
    """The readings (mm) of every gauge over the steps, by gauge name (``curve.<name>``)."""
    names = list(steps[0].gauges) if len(steps) else []
    return {name: [float(s.gauges[name]) for s in steps] for name in names}


def summarize(
    problem: FractureProblem, steps: Sequence[Any], wall: float, solver: dict, extra: dict | None = None
) -> dict:
    """The JSON summary of a fracture run (units: N, mm, N mm)."""
    loads = np.array([s.load for s in steps])
    disp = np.array([s.imposed_displacement for s in steps])
    peak = int(np.argmax(loads)) if len(steps) else 0
    last = steps[-1] if steps else None
    summary = {
        "peak_load": float(loads[peak]) if len(steps) else 0.0,
        "displacement_at_peak": float(disp[peak]) if len(steps) else 0.0,
        "dissipated_energy": last.dissipated_energy if last else 0.0,
        "external_work": last.external_work if last else 0.0,
        "stored_energy": last.stored_energy if last else 0.0,
        "max_energy_balance_error": float(max((abs(s.energy_balance_error) for s in steps), default=0.0)),
        "cracked_gauss_points": last.cracked_gauss_points if last else 0,
        "detached_particles": last.detached_particles if last else 0,
        "max_floor_force": float(max((s.floor_force for s in steps), default=0.0)),
        "steps": len(steps),
        "all_converged": all(s.converged for s in steps),
        "failure": next((s.message for s in steps if not s.converged), ""),
        "iterations_per_step": [s.iterations for s in steps],
        "converged_per_step": [s.converged for s in steps],
        "substeps_per_step": [s.substeps for s in steps],
        "total_iterations": int(sum(s.iterations for s in steps)),
        "total_factorisations": int(sum(s.factorisations for s in steps)),
        "curve": {
            "imposed_displacement": disp.tolist(),
            "displacement": disp.tolist(),
            "load": loads.tolist(),
            "load_factor": disp.tolist(),
            "control": [float(s.control_value) for s in steps],
            "dissipated_energy": [float(s.dissipated_energy) for s in steps],
            **gauge_curves(steps),
        },
        "control": control_description(getattr(steps, "control", "displacement")),
        "solver": solver,
        "particles": problem.lattice.n_nodes,
        "elements": problem.lattice.n_elements,
        "dofs": problem.lattice.n_dofs,
        "run_seconds": wall,
        "lattice_notes": list(problem.lattice.notes),
        "element_size_warning": check_element_size(problem) or "",
        "residual_ratio": problem.options.residual_ratio,
        "units": {"load": "N", "displacement": "mm", "energy": "N mm", "stress": "MPa"},
    }
    failed = next((s for s in steps if not s.converged), None)
    if failed is not None:
        summary["failed_step"] = {
            "step": failed.step,
            "reached_displacement": failed.imposed_displacement,
            "why": failed.message,
        }
    summary.update(extra or {})
    extra_warnings: list[str] = list((extra or {}).get("warnings", ()))
    summary["warnings"] = run_warnings(problem, steps) + extra_warnings
    return summary


def control_description(mode: str) -> dict[str, str]:
    """The ``control`` block of the summary: the mode, what ``curve.control`` holds and its unit.
    ``curve.displacement`` is the load-point displacement lambda (mm, the loaded dofs move by
    lambda ``load_pattern``; the load is its work-conjugate) and ``curve.load_factor`` the same
    lambda as the factor on ``load_pattern``, whatever the control."""
    quantity, unit = control.CURVE_QUANTITY[mode]
    return {"mode": mode, "quantity": quantity, "unit": unit}


ENERGY_BALANCE_WARNING = 0.05
"""|external work - stored - dissipated| / external work above which a run is flagged."""
DETACHED_WARNING = 0.5
"""Fraction of the particles held only by floor springs above which a run is flagged."""


MIN_PARTICLES_ACROSS = 4


def resolution_warning(nodes: np.ndarray) -> str | None:
    """A warning when the particles (n, 2), mm, are too few to resolve a crack: fewer than
    ``MIN_PARTICLES_ACROSS`` across the specimen's smaller side (its bounding box)."""
    extent = nodes.max(axis=0) - nodes.min(axis=0)
    small, large = float(extent.min()), float(extent.max())
    if large <= 0:
        return None
    across = np.sqrt(len(nodes) * small / large) if small > 0 else 1.0
    if across >= MIN_PARTICLES_ACROSS:
        return None
    return (
        f"only {len(nodes)} particles, about {across:.1f} across the specimen's smaller side "
        f"({extent[0]:.4g} x {extent[1]:.4g} mm between particle centres): too coarse to resolve a crack; "
        "reduce the particle spacing"
    )


def run_warnings(problem: FractureProblem, steps: Sequence[Any]) -> list[str]:
    """What a user should know of a finished run: an element-size (snap-back) warning, most
    particles detached, a large energy balance error, a step saved by monotone iterations."""
    out = []
    size = check_element_size(problem)
    if size:
        out.append(size)
    coarse = resolution_warning(problem.lattice.nodes)
    if coarse:
        out.append(coarse)
    if not steps:
        return out
    last = steps[-1]
    n = problem.lattice.n_nodes
    if last.detached_particles > DETACHED_WARNING * n:
        out.append(
            f"{last.detached_particles} of {n} particles are detached (held only by floor springs) at the last "
            f"step: the specimen has come apart; results past the separation mean little"
        )
    worst = max(steps, key=lambda s: abs(s.energy_balance_error))
    if abs(worst.energy_balance_error) > ENERGY_BALANCE_WARNING:
        out.append(
            f"energy balance error {worst.energy_balance_error:.3g} at step {worst.step} (external work "
            f"{worst.external_work:.4g} N mm, stored {worst.stored_energy:.4g}, dissipated "
            f"{worst.dissipated_energy:.4g}): above {ENERGY_BALANCE_WARNING:g}; smaller steps or a tighter "
            "residual_tolerance"
        )
    rescued = [s for s in steps if s.converged and s.message]
    if rescued:
        listed = ", ".join(str(s.step) for s in rescued[:10]) + (" ..." if len(rescued) > 10 else "")
        out.append(f"steps {listed}: {rescued[0].message}")
    return out


@dataclass(eq=False)
class RunRecord(Sequence[Any]):
    """What the run loop keeps: a StepScalars per step (or the full StepResult with
    ``keep="all"``), indexable like the list of steps, and the ``last`` full StepResult (the
    summary's and the scenes' arrays of the final state). Memory stays flat over the steps."""

    steps: list[Any]
    last: StepResult | None = None
    control: str = "displacement"

    def __len__(self) -> int:
        return len(self.steps)

    def __getitem__(self, k: Any) -> Any:
        return self.steps[k]

    def __iter__(self) -> Iterator[Any]:
        return iter(self.steps)


KEEP = ("scalars", "all")


def _array_bytes(result: StepResult) -> int:
    return sum(a.nbytes for a in (result.displacement, result.jump, result.stress, result.damage, result.kappa))


def _check_keep(keep: str | int) -> int | None:
    """The byte budget of ``keep`` (None for "scalars" and "all"); InputError for anything else."""
    if isinstance(keep, str) and keep in KEEP:
        return None
    if isinstance(keep, bool) or not isinstance(keep, int) or keep < 0:
        raise InputError(f"keep must be one of {', '.join(KEEP)} or a number of bytes >= 0, got {keep!r}")
    return keep


CONTROL_OPTIONS = {
    "displacement": (),
    "cmod": ("gauge", "final", "steps"),
    "dissipation": ("increment", "max_steps", "max_displacement"),
    "events": ("teeth", "max_events", "every", "stop_fraction", "max_displacement", "low_rank", "refactor_every"),
}
"""The options each control takes (``indirect.run_cmod``, ``indirect.run_dissipation``,
``events.run_events``)."""


def run_controlled(
    problem: FractureProblem, solver: str, control: str = "displacement", options: dict[str, Any] | None = None
) -> Iterator[StepResult]:
    """The step generator of ``control`` (``vocabulary.ControlMode``): "displacement" (``run``,
    the secant iteration under the imposed displacements), "cmod" and "dissipation"
    (``indirect``) or "events" (``events.run_events``), with its ``options``
    (``CONTROL_OPTIONS``); InputError for options the control does not take."""
    from latticefrac.vocabulary import ControlMode

    mode = ControlMode.parse(control)
    options = dict(options or {})
    unknown = sorted(set(options) - set(CONTROL_OPTIONS[mode.value]))
    if unknown:
        takes = ", ".join(CONTROL_OPTIONS[mode.value]) or "none"
        raise InputError(f"control {mode.value!r} does not take the options {unknown} (it takes: {takes})")
    if mode is ControlMode.EVENTS:
        from latticefrac.fracture.events import run_events

        return run_events(problem, solver=solver, **options)
    if mode is ControlMode.CMOD:
        from latticefrac.fracture.indirect import run_cmod

        return run_cmod(problem, solver, **options)
    if mode is ControlMode.DISSIPATION:
        from latticefrac.fracture.indirect import run_dissipation

        return run_dissipation(problem, solver, **options)
    return run(problem, solver=solver)


def execute(
    problem: FractureProblem,
    solver: str,
    progress: Callable[[StepResult], None] | None = None,
    observers: Sequence[Any] = (),
    info: dict[str, Any] | None = None,
    keep: str | int = "scalars",
    control: str = "displacement",
    control_options: dict[str, Any] | None = None,
) -> tuple[RunRecord, dict[str, Any], float]:
    """Run to the end, passing each step to ``progress`` (a callable taking a StepResult) and to
    the observers (``latticefrac.record.Observer``), which take the arrays they need. The record
    keeps the scalars of every step and the last full StepResult (``keep="scalars"``: memory
    flat over thousands of steps), every full StepResult (``keep="all"``), or every full
    StepResult while their arrays take at most ``keep`` bytes, and only the scalars once they
    would take more (an int: memory bounded; short runs keep their arrays for figures and
    tests). The observers that started are finished even when the run is interrupted (Ctrl-C)
    or fails, or a later observer fails to start, so what they recorded stays readable.
    Returns the record, solver statistics and seconds."""
    from latticefrac.vocabulary import ControlMode

    budget = _check_keep(keep)
    t0 = time.perf_counter()
    record = RunRecord([], control=ControlMode.parse(control).value)
    info = dict(info or {})
    info.setdefault("control", record.control)
    started: list[Any] = []
    completed = False
    kept = 0
    try:
        steps = run_controlled(problem, solver, control, control_options)  # bad options refused before any file
        for observer in observers:
            observer.start(problem, info)
            started.append(observer)
        for result in steps:
            if budget is not None and kept + _array_bytes(result) > budget:
                record.steps = [StepScalars.of(s) for s in record.steps]  # over budget: scalars from now on
                budget = None
            whole = keep == "all" or budget is not None
            kept += _array_bytes(result) if whole else 0
            record.steps.append(result if whole else StepScalars.of(result))
            record.last = result
            for observer in observers:
                observer.step(result)
            if progress:
                progress(result)
        completed = True
    finally:
        for observer in started:
            observer.finish({"steps": len(record), "interrupted": not completed})
    return record, (record.last.solver if record.last else {}), time.perf_counter() - t0
