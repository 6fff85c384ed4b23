"""Event-by-event (sequentially linear) analysis: ``run_events`` yields a ``StepResult`` per
event (Rots et al. 2008, "Sequentially linear analysis"; Eliáš 2016 for lattices).

Every Gauss point follows the energy-equivalent saw-tooth of its softening law
(``fracture.sawtooth``): linear with a secant ratio r (on E_n and E_s, eq. 23) until its normal
stress reaches its tooth's peak, then one tooth down. An event: solve the secant system for a
unit load factor (the loaded dofs moved by ``load_factors``), find the Gauss point with the
largest ratio of normal stress to its current peak, scale the unit solution by the load factor
lambda = peak / stress at which it breaks, record that state, then lower the point's ratio. No
iterations; the load and the imposed displacement lambda may both fall from one event to the
next (snap-back). Compression never breaks a tooth (normal stress > 0 only); shear enters
through the secant ratio, as in the secant driver's "paper" coupling.

The factor is not recomputed: lowering the ratio of Gauss point i of an element by dr changes
its matrix by dr w_i (E_n b_n b_n^T + E_s b_s b_s^T) (eq. 18, b_n and b_s the rows of B_i), a
rank-2 change C C^T with C = sqrt(-dr w_i) [sqrt(E_n) b_n, sqrt(E_s) b_s] over the element's free
dofs: a CHOLMOD downdate (``solvers.update_low_rank``). The solution is checked by its residual
after every solve; the factor is recomputed when that exceeds ``RESIDUAL_LIMIT`` or every
``refactor_every`` updates.

Energies (N mm). External work: the path integral of load d(lambda) along the path the events
describe (a drop at fixed displacement, then the new secant to the next event), W_i = W_{i-1} +
1/2 P_i (lambda_i^2 - lambda_{i-1}^2) / lambda_i with P_i the load at event i; stored 1/2 u^T K u;
dissipated: per Gauss point the law's dissipated energy of its saw-tooth state (the tooth rule
makes it equal to what the spring's drop releases at its break opening), plus the shear
springs' release 1/2 dr E_s w_s^2 w_i at each drop (which the law does not count). What the
balance error then shows is the saw-tooth's known error: after a drop at fixed displacement the
rest of the specimen re-equilibrates and releases energy beyond the dropped spring's own,
which no law counts; it vanishes for a single facet (round-off) and falls as 1 / N (the notched
panel at min_distance 4: 1.7 % at 20 teeth, 0.35 % at 100, 0.18 % at 200).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Iterator
from typing import Any

import numpy as np
import scipy.sparse as sp

from latticefrac import assembly, elastic, elements
from latticefrac.constraints import Supports
from latticefrac.dofs import rigid_body_modes
from latticefrac.errors import InputError, LatticeFracError, SolverError
from latticefrac.fracture.problem import (
    FractureProblem,
    StepResult,
    floor_state,
    local_strength,
    local_toughness,
    onset_openings,
)
from latticefrac.fracture.sawtooth import check_teeth, sawtooth
from latticefrac.gauges import attach
from latticefrac.problem import Problem
from latticefrac.solvers import CholmodSolver, cholmod_available, make_solver, update_low_rank
from latticefrac.vocabulary import ShearCoupling, SolverKind

RESIDUAL_LIMIT = 1e-9
"""Relative residual |K x - b| / |b| of an event's solve above which the factor is recomputed."""
TIE_TOLERANCE = 1e-9
"""Relative demand within which Gauss points count as tied and break in the same event."""
REFACTOR_EVERY = 2000
"""Low-rank updates between refactorisations: round-off control only. An update never costs
more than a refactorisation (no new fill: the change lies in the element's pattern; 0.18 against
9.4 ms at 1.7k particles), and 8954 updates without one kept every residual at 1.7e-14
(notched panel, 461 particles, 100 teeth), far below ``RESIDUAL_LIMIT``."""


def _positive_int(name: str, value: object, low: int = 1) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
        raise InputError(f"{name} must be an integer >= {low}, got {value!r}")
    return int(value)


def _check_options(problem: FractureProblem, solver: str | SolverKind, low_rank: bool | None) -> SolverKind:
    if not isinstance(problem, FractureProblem):
        raise InputError(f"problem must be a FractureProblem, got {type(problem).__name__}")
    if problem.shear_coupling is not ShearCoupling.PAPER:
        raise InputError(
            f"event-by-event analysis supports shear_coupling 'paper' only (a tooth breaks on the normal "
            f"stress), got {problem.shear_coupling.value!r}"
        )
    kind = SolverKind.parse(solver)
    if kind is SolverKind.AUTO:
        kind = SolverKind.DIRECT  # never AMG: every event is a new solve with a changed matrix
    if kind is SolverKind.AMG:
        raise InputError("event-by-event analysis needs a direct solver (cholmod or superlu), got solver 'amg'")
    if low_rank and kind is SolverKind.SUPERLU:
        raise InputError(
            "low_rank=True needs solver 'cholmod' (SuperLU has no factor update); use solver='cholmod' "
            "or low_rank=False (refactorise at every event)"
        )
    if low_rank and not cholmod_available():
        raise InputError(
            "low_rank=True needs scikit-sparse's CHOLMOD, which is not installed "
            "(pip install 'latticefrac[cholmod]'); use low_rank=False (refactorise at every event)"
        )
    return kind


class EventState:
    """The mutable state of an event-by-event run: the model and its factor, the saw-tooth
    tables and each Gauss point's tooth, the energies so far. ``unit_solution`` solves for
    lambda = 1; ``critical`` finds the Gauss points that break next; ``drop`` lowers them by a
    tooth and updates the factor."""

    def __init__(
        self,
        problem: FractureProblem,
        teeth: int,
        solver: SolverKind,
        low_rank: bool | None,
        refactor_every: int,
        tie_tolerance: float,
    ) -> None:
        self.problem = problem
        lat = problem.lattice
        self.loaded = np.asarray(problem.loaded_dofs, dtype=np.int64)
        supports = problem.fixed.merged(Supports(self.loaded, problem.load_factors.copy()))
        self.model = elastic.build_model(
            Problem(lat, problem.material, problem.gauss_points, supports, loaded=self.loaded)
        )
        self.geometry = geo = self.model.geometry
        self.gauges = attach(problem.gauges, lat.nodes)
        w0 = onset_openings(problem, geo)
        length = np.broadcast_to(geo.length[:, None], w0.shape)
        self.floor = problem.options.residual_ratio
        self.floor_cache: dict[str, Any] = {}  # ``floor_state``'s count of detached particles
        mat = problem.material
        strength, toughness = local_strength(problem, w0.shape), local_toughness(problem, w0.shape)
        self.teeth = sawtooth(problem.law, w0, strength, length, mat.normal_modulus, teeth, self.floor, toughness)
        self.tooth = np.zeros(w0.size, dtype=np.int64)  # flat Gauss point -> its current tooth
        self.ratio = np.ones(w0.shape)
        self.area = (geo.weight_factor * geo.length[:, None]).ravel()  # t h w_i / 2, mm^2
        self.full, self.kff = self.model.assemble(self.ratio)
        self.free = self.model.split.free
        self.unit = np.zeros(lat.n_dofs)  # prescribed part of the unit solution
        self.unit[self.loaded] = problem.load_factors
        self.free_index = np.full(lat.n_dofs, -1, dtype=np.int64)
        self.free_index[self.free] = np.arange(len(self.free))
        self.linear = make_solver(solver, len(self.free), rigid_body_modes(lat.nodes)[self.free])
        self.low_rank = isinstance(self.linear, CholmodSolver) if low_rank is None else low_rank
        self.refactor_every = refactor_every
        self.tie_tolerance = tie_tolerance
        self.linear.update(self.kff)
        self.updates_since_factor = 0
        self.counts = {"events": 0, "low_rank_updates": 0, "refactorisations": 1, "residual_refactorisations": 0}
        self.peak = self.teeth.peak_stress[:, 0].copy()  # of each Gauss point's current tooth, inf when none
        self.loaded_dof = np.zeros(lat.n_dofs, dtype=bool)
        self.loaded_dof[self.loaded] = True
        self.rhs: np.ndarray | None = None
        self.law_dissipation = 0.0
        self.undo: tuple | None = None  # what the last drop changed, until the next event
        self.kappa = np.zeros(w0.shape)
        self.lam = 0.0
        self.u = np.zeros(lat.n_dofs)
        self.reactions = np.zeros(lat.n_dofs)  # of u, N
        self.external_work = 0.0
        self.shear_dissipation = 0.0

    def refactorise(self) -> None:
        """Factorise the current free-free matrix afresh."""
        self.linear.update(self.kff)
        self.updates_since_factor = 0
        self.counts["refactorisations"] += 1

    def unit_solution(self) -> np.ndarray:
        """The displacements (3n,) for lambda = 1 under the current secant matrix; refactorises
        once if the updated factor's residual exceeds ``RESIDUAL_LIMIT``."""
        if self.rhs is None:
            self.rhs = -(self.full @ self.unit)[self.free]
        rhs = self.rhs
        norm = max(float(np.linalg.norm(rhs)), 1e-300)
        x = self.linear.solve(rhs)
        if self.updates_since_factor and np.linalg.norm(self.kff @ x - rhs) > RESIDUAL_LIMIT * norm:
            self.refactorise()
            self.counts["residual_refactorisations"] += 1
            x = self.linear.solve(rhs)
        if not np.isfinite(x).all():
            raise SolverError(f"solver {self.linear.name} returned non-finite displacements")
        u = self.unit.copy()
        u[self.free] = x
        return u

    def critical(self, stress: np.ndarray) -> tuple[np.ndarray, float]:
        """The flat Gauss points (k,) whose normal stress (m, g) of the unit solution is closest
        to their tooth's peak (ties within ``tie_tolerance``), and the load factor lambda at which
        they break (inf if none can)."""
        demand = stress[:, :, 0].ravel() / self.peak
        most = float(demand.max(initial=0.0))
        if most <= 0:
            return np.zeros(0, dtype=np.int64), np.inf
        return np.flatnonzero(demand >= most * (1.0 - self.tie_tolerance)), 1.0 / most

    def drop(self, points: np.ndarray, slips: np.ndarray) -> None:
        """Lower the Gauss points ``points`` (k,) flat by one tooth at their shear jumps ``slips``
        (k,) mm, and bring the matrices and the factor along (a rank-2k downdate, or a
        refactorisation)."""
        g = self.geometry.gauss_points
        element, local = np.divmod(points, g)
        before = self.ratio[element, local]
        t, table = self.tooth[points], self.teeth.dissipated
        self.undo = (points, element, local, before.copy(), self.law_dissipation, self.shear_dissipation)
        self.tooth[points] += 1
        after = self.teeth.ratio[points, self.tooth[points]]
        self.ratio[element, local] = after
        scale = (before - after) * self.geometry.weight_factor[element, local]
        self.shear_dissipation += 0.5 * self.problem.material.shear_modulus * float(np.sum(scale * slips**2))
        self.law_dissipation += float(np.sum(self.area[points] * (table[points, t + 1] - table[points, t])))
        self.peak[points] = np.where(
            t + 1 < self.teeth.teeth, self.teeth.peak_stress[points, np.minimum(t + 1, self.teeth.teeth - 1)], np.inf
        )
        self._refill(np.unique(element))
        self.counts["events"] += 1
        if not self.low_rank or self.updates_since_factor >= self.refactor_every:
            self.refactorise()
            return
        try:
            updated = update_low_rank(self.linear, self._downdate_columns(element, local, scale), True, self.kff)
        except SolverError:
            self.refactorise()  # round-off made the downdate indefinite: the matrix itself decides
            return
        if updated:
            self.counts["low_rank_updates"] += 1
            self.updates_since_factor += 1
        else:
            self.counts["refactorisations"] += 1

    def revert_drop(self) -> None:
        """Put the ratios, teeth and energies of the last ``drop`` back (not the matrices, the
        factor or the peaks: only for the last result of a run, whose state is the last event's)."""
        if self.undo is None:
            return
        points, element, local, before, law, shear = self.undo
        self.ratio[element, local] = before
        self.tooth[points] -= 1
        self.law_dissipation, self.shear_dissipation = law, shear
        self.undo = None

    def _refill(self, changed: np.ndarray) -> None:
        """Recompute the matrices of the elements ``changed`` and the rows of their nodes, in the
        full and in the free-free values (``Model.assemble`` gathers every free-free value, which
        cost more than the rest of an event)."""
        model, mat = self.model, self.problem.material
        nodes = np.unique(self.problem.lattice.elements[changed])
        elements.element_stiffness(
            self.geometry, mat.normal_modulus, mat.shear_modulus, self.ratio, changed, out=model.element_matrices
        )
        assembly.refill(model.sparsity, self.problem.lattice.elements, model.element_matrices, model.data, nodes)
        rows = self.free_index[(3 * nodes[:, None] + np.arange(3)).ravel()]
        rows = rows[rows >= 0]
        ptr = model.split.free_ptr
        entries = np.concatenate([np.arange(ptr[r], ptr[r + 1]) for r in rows]) if len(rows) else rows
        model.free_data[entries] = model.data[model.split.gather_index[entries]]
        if self.loaded_dof[(3 * nodes[:, None] + np.arange(3)).ravel()].any():
            self.rhs = None  # the loaded dofs' coupling changed

    def _downdate_columns(self, element: np.ndarray, local: np.ndarray, scale: np.ndarray) -> sp.csc_matrix:
        """C (nf, 2k) with C C^T = -(the change of the elements ``element`` (k,) at Gauss points
        ``local`` (k,) whose ratio times w_i fell by ``scale`` (k,)) on the free dofs (module
        docstring)."""
        mat = self.problem.material
        k = len(element)
        ends = self.problem.lattice.elements[element]  # (k, 2)
        rows = self.free_index[(3 * ends[:, :, None] + np.arange(3)).reshape(k, 6)]  # (k, 6), -1: prescribed
        order = np.argsort(rows, axis=1)  # CHOLMOD wants each column's rows sorted
        rows = np.take_along_axis(rows, order, axis=1)
        b = np.take_along_axis(self.geometry.b_matrix[element, local], order[:, None, :], axis=2)  # (k, 2, 6)
        moduli = np.sqrt(scale[:, None] * np.array([mat.normal_modulus, mat.shear_modulus])[None, :])  # (k, 2)
        keep = np.broadcast_to((rows >= 0)[:, None, :], b.shape)
        indptr = np.zeros(2 * k + 1, dtype=np.int64)
        indptr[1:] = np.cumsum(keep.sum(axis=2).ravel())
        indices = np.broadcast_to(rows[:, None, :], b.shape)[keep]
        return sp.csc_matrix(((b * moduli[:, :, None])[keep], indices, indptr), shape=(len(self.free), 2 * k))

    def dissipated(self) -> float:
        """The law's dissipated energy of every Gauss point's saw-tooth state plus the shear
        springs' release so far (N mm)."""
        return self.law_dissipation + self.shear_dissipation


def _result(
    state: EventState, lam: float, response: tuple[np.ndarray, np.ndarray], counts: tuple[int, int, int], seconds: float
) -> StepResult:
    """The StepResult of the state at an event (before its drop): lambda, the unit solution's
    jumps and stresses ``response``, (step, events, factorisations) ``counts``."""
    problem = state.problem
    jump, stress = lam * response[0], lam * response[1]
    reactions = state.reactions
    held = state.model.problem.supports.dofs
    on_floor, detached = floor_state(problem.lattice, state.ratio, state.floor, held, state.floor_cache)
    area = state.area.reshape(state.ratio.shape)
    step, events, factorisations = counts
    return StepResult(
        step,
        float(lam),
        float(reactions[state.loaded] @ problem.load_factors),
        True,
        0,
        factorisations,
        events,
        state.u.copy(),
        jump,
        stress,
        1.0 - state.ratio,
        state.kappa.copy(),
        int(np.count_nonzero(state.tooth)),
        detached,
        float(np.abs(stress[:, :, 0] * area * on_floor).sum()),
        float(state.external_work),
        0.5 * float(state.u @ reactions),
        state.dissipated(),
        seconds,
        {**state.linear.stats.as_dict(), **state.counts},
        gauges=state.gauges.read(state.u),
        control_value=float(lam),
    )


def run_events(
    problem: FractureProblem,
    teeth: int = 20,
    max_events: int = 100_000,
    every: int = 1,
    stop_fraction: float | None = None,
    max_displacement: float | None = None,
    solver: str | SolverKind = "direct",
    low_rank: bool | None = None,
    refactor_every: int = REFACTOR_EVERY,
    tie_tolerance: float = TIE_TOLERANCE,
) -> Iterator[StepResult]:
    """Yield a StepResult per event (module docstring), or per ``every`` events and at every new
    peak load; ``substeps`` counts the events since the last one yielded, ``factorisations``
    their refactorisations. ``imposed_displacement`` is the event's load factor lambda (mm,
    the loaded dofs moved by lambda ``load_factors``), ``load`` the reaction (N), ``iterations``
    0, ``converged`` True.

    teeth: N of the saw-tooth (``fracture.sawtooth``; the overshoot of a tooth is below
    ``ripple`` x f_n). The run stops after ``max_events``, once the load has fallen below
    ``stop_fraction`` of the peak (None: ``problem.options.stop_fraction``), before an event
    whose lambda would exceed ``max_displacement`` (None: the largest |target| of the problem),
    or when no Gauss point is left in tension above its floor. ``solver``: 'direct', 'cholmod' or 'superlu' (or 'auto');
    ``low_rank``: update the factor by downdates (None: when the solver is CHOLMOD; True with
    SuperLU is refused), refactorising every ``refactor_every`` updates. Gauss points whose
    demand is within ``tie_tolerance`` (relative) of the critical one break in the same event:
    a symmetric specimen keeps its symmetry (one at a time, the order of equal points would
    decide where a crack localises). A solver failure ends the run with a StepResult,
    converged False, naming it.
    """
    teeth = check_teeth(teeth)
    max_events, every = _positive_int("max_events", max_events), _positive_int("every", every)
    refactor_every = _positive_int("refactor_every", refactor_every)
    stop = problem.options.stop_fraction if stop_fraction is None else stop_fraction
    if isinstance(stop, bool) or not isinstance(stop, (int, float)) or not 0 <= stop < 1:
        raise InputError(f"stop_fraction must lie in [0, 1), got {stop!r}")
    limit = float(np.max(np.abs(problem.targets))) if max_displacement is None else max_displacement
    if isinstance(limit, bool) or not isinstance(limit, (int, float)) or not limit > 0:
        raise InputError(f"max_displacement must be a positive number of mm, got {limit!r}")
    if isinstance(tie_tolerance, bool) or not isinstance(tie_tolerance, (int, float)) or not 0 <= tie_tolerance < 1:
        raise InputError(f"tie_tolerance must lie in [0, 1), got {tie_tolerance!r}")
    kind = _check_options(problem, solver, low_rank)
    state = EventState(problem, teeth, kind, low_rank, refactor_every, tie_tolerance)
    peak, pending, factored, step = 0.0, 0, state.counts["refactorisations"], 0
    t0 = time.perf_counter()
    recorded = (np.zeros(state.ratio.shape + (2,)),) * 2  # the unit response of the last event
    for event in range(max_events):
        try:
            unit = state.unit_solution()
            response = _unit_response(state, unit)
            points, lam = state.critical(response[1])
            if not lam <= limit:
                break  # beyond the largest imposed displacement, or nothing left to break
            load = _advance(state, unit, lam, response[0])
            recorded, pending = response, pending + 1
            last = event + 1 == max_events or load < stop * peak
            if load > peak or pending >= every or last:
                peak = max(peak, load)
                made = state.counts["refactorisations"] - factored
                yield _result(state, lam, recorded, (step, pending, made), time.perf_counter() - t0)
                step, pending, factored, t0 = step + 1, 0, state.counts["refactorisations"], time.perf_counter()
            if last:
                return
            state.drop(points, lam * response[0].reshape(-1, 2)[points, 1])
        except LatticeFracError as exc:
            state.revert_drop()
            failed = _result(state, state.lam, recorded, (step, pending, 0), time.perf_counter() - t0)
            yield dataclasses.replace(failed, converged=False, message=f"{type(exc).__name__}: {exc}")
            return
    if pending:  # the last event, not yet yielded
        state.revert_drop()
        made = state.counts["refactorisations"] - factored
        yield _result(state, state.lam, recorded, (step, pending, made), time.perf_counter() - t0)


def _unit_response(state: EventState, unit: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Jumps and stresses (m, g, 2) of the unit solution ``unit`` (3n,) under the current ratios."""
    mat = state.problem.material
    return elements.facet_jumps_and_stresses(
        state.geometry, state.problem.lattice, unit, mat.normal_modulus, mat.shear_modulus, state.ratio
    )


def _advance(state: EventState, unit: np.ndarray, lam: float, unit_jump: np.ndarray) -> float:
    """Move the state to the event at ``lam``: displacements, largest openings, and the work
    along the current secant from the last event's lambda. Returns the load (N)."""
    state.u = lam * unit
    state.kappa = np.maximum(state.kappa, lam * unit_jump[:, :, 0])
    state.undo = None
    state.reactions = state.full @ state.u
    load = float(state.reactions[state.loaded] @ state.problem.load_factors)
    state.external_work += 0.5 * load * (lam * lam - state.lam * state.lam) / lam
    state.lam = lam
    return load
