"""Fracture under displacement control: the secant iteration of eq. (23), as a generator.

``run(problem)`` builds the model once and yields a ``StepResult`` per load step. It writes no
files and imports no plotting or recording library: observers (recorders, progress bars, the
summary) consume what it yields.

State per Gauss point: kappa, the largest normal opening reached (mm). The committed kappa
changes only when a step converges; the iterations of a step work on a trial copy. The secant
ratio r(kappa) = sigma(kappa) / (E_n kappa / L) for kappa beyond the onset opening
w0 = f_n L / E_n (1 before), floored at ``SecantOptions.residual_ratio``, multiplies E_n and E_s
alike (Section 4.1); unloading follows the secant to the origin.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field
from typing import Iterator

import numpy as np

from latticefrac import elements, static
from latticefrac.checks import _show
from latticefrac.constraints import Supports, check_rigid_body_suppressed, underconstrained_groups, validate_supports
from latticefrac.dofs import rigid_body_modes
from latticefrac.errors import InputError, LatticeFracError, SolverError
from latticefrac.lattice import Lattice
from latticefrac.problem import ElasticMaterial, Problem
from latticefrac.softening import SofteningLaw
from latticefrac.solvers import make_solver


@dataclass(frozen=True)
class SecantOptions:
    """Tolerances and limits of the secant iteration.

    residual_tolerance: the iteration stops when the out-of-balance force at the free dofs,
    evaluated with the moduli updated from the latest openings, falls below this fraction of
    the force at the prescribed dofs (2-norms), or when no modulus changes. On a 50 mm
    direct-tension panel 1e-3 changed the peak load by 1e-4 and the dissipated energy by 0.2 %
    against 1e-4, in half the iterations.
    max_iterations: per (sub)step and attempt. max_cuts: how many times a step that does not
    converge is halved.
    max_new_cracks: a (sub)step whose first iterate would start more Gauss points cracking than
    this is halved, up to max_onset_cuts times per step, so that the onset order is resolved
    (0, the default, disables it: on the 50 mm panel it tripled the iterations and changed the
    peak by 1e-4).
    residual_ratio: floor of the secant ratio of fully opened facets; it keeps the system
    solvable, and the force it carries is reported (``StepResult.floor_force``).
    stop_fraction: the run ends once the load has fallen below this fraction of the peak
    (0 disables).
    monotone: within a step the trial opening never decreases between iterations (damage grows
    monotonically, which converges where snap-back makes the plain iteration oscillate, at the
    price of some excess damage). False (default): plain iterations, halving a step that does
    not converge, and monotone ones only to rescue a step at the finest cut. Halving first
    matters: where many Gauss points reach onset in the same step (a uniform bar), the first
    iterate cracks them all, and a cracked state is an equilibrium too; plain iterations let
    them close again.
    reuse_factor: iterations go on with the last factorisation of the secant matrix while that
    reduces the residual about as fast per unit of work as refactorising would, with
    ``refactor_cost`` the cost of a factorisation in iterations (see ``_Stepper._needs_factor``).
    The converged states satisfy the same test; the path between them differs, so results
    differ within the tolerance (at the step where a homogeneous specimen localises, by a few
    per cent of the peak either way: benchmarks/path_sensitivity.py). Measured side by side (benchmarks/bench_fracture.py, idle
    machine, against refactorising every iteration): direct tension, 1659 particles, 21.9 ->
    7.1 s (2326 factorisations -> 499); the first 60 steps of the 1670-particle notched panel
    8.4 -> 2.6 s. Only direct solvers keep a factor; AMG sets up a hierarchy per iteration
    (unless reuse_hierarchy).
    stagnation_window: a (sub)step whose residual has not halved within this many iterations
    gives up at once and is halved, instead of running to max_iterations (0 disables; never
    applied to the monotone rescue). Measured: the slowest of 50 random panels 245 -> 56 s,
    direct tension 11.4 -> 7.4 s, the double-edge-notched scene unchanged, one random panel
    0.8 -> 1.2 s.
    predictor: the first iterate of a step extrapolates the openings of the cracks already open
    from the last two committed steps (the first secant stiffness is then close to the
    converged one). Measured side by side: 1127 -> 482 iterations on the tension bar, 3348 ->
    1468 on a 750-particle double-edge-notched panel, 660 -> 500 on a 50 mm direct-tension
    panel, with peak loads equal to 5e-4.
    """

    residual_tolerance: float = 1e-3
    max_iterations: int = 300
    max_new_cracks: int = 0
    max_onset_cuts: int = 12
    max_cuts: int = 5
    residual_ratio: float = 1e-9
    stop_fraction: float = 0.0
    monotone: bool = False
    predictor: bool = True
    reuse_factor: bool = True
    refactor_cost: float = 8.0
    stagnation_window: int = 50

    def __post_init__(self):
        for name in ("residual_tolerance", "residual_ratio"):
            v = getattr(self, name)
            if not (0 < v < 1):
                raise InputError(f"{name} must lie in (0, 1), got {v!r}")
        if self.max_iterations < 1:
            raise InputError(f"max_iterations must be >= 1, got {self.max_iterations!r}")
        for name in ("max_cuts", "max_new_cracks", "max_onset_cuts", "stagnation_window"):
            if getattr(self, name) < 0:
                raise InputError(f"{name} must be >= 0, got {getattr(self, name)!r}")
        if not (self.refactor_cost >= 0 and np.isfinite(self.refactor_cost)):
            raise InputError(f"refactor_cost must be a finite number >= 0, got {self.refactor_cost!r}")
        if not (0 <= self.stop_fraction < 1):
            raise InputError(f"stop_fraction must lie in [0, 1), got {self.stop_fraction!r}")


def uniform_targets(final: float, steps: int) -> np.ndarray:
    """Imposed displacements final / steps, 2 final / steps, ..., final (mm)."""
    if steps < 1:
        raise InputError(f"steps must be >= 1, got {steps!r}")
    if not np.isfinite(final) or final == 0:
        raise InputError(f"final imposed displacement must be a nonzero number of mm, got {final!r}")
    return final * np.arange(1, steps + 1) / steps


@dataclass(frozen=True, eq=False)
class FractureProblem:
    """A displacement-controlled fracture run.

    fixed: supports held at zero for the whole run; loaded_dofs (k,) moved together by the
    imposed displacement lambda times ``load_pattern`` (ones by default); targets: the imposed
    displacements of the steps (mm), any sequence (unloading allowed); strength_factor (m,)
    scales f_n per element (a weakened layer, heterogeneity), None for uniform strength.
    The load is the work-conjugate of lambda: sum of reactions on loaded_dofs x load_pattern (N).
    """

    lattice: Lattice
    material: ElasticMaterial
    law: SofteningLaw
    fixed: Supports
    loaded_dofs: np.ndarray
    targets: np.ndarray
    gauss_points: int = 2
    load_pattern: np.ndarray | None = None
    strength_factor: np.ndarray | None = None
    options: SecantOptions = field(default_factory=SecantOptions)

    def __post_init__(self):
        lat = self.lattice
        validate_supports(self.fixed, lat.n_dofs)
        if np.any(self.fixed.values != 0):
            raise InputError("fixed supports must hold zero displacement in a fracture run "
                             "(the imposed displacement acts on loaded_dofs)")
        loaded = np.asarray(self.loaded_dofs)
        if loaded.ndim != 1 or len(loaded) == 0:
            raise InputError("loaded_dofs must be a non-empty 1-D array of dof ids")
        if np.isin(loaded, self.fixed.dofs).any():
            raise InputError(f"loaded_dofs overlap the fixed supports: {_show(loaded[np.isin(loaded, self.fixed.dofs)])}")
        targets = np.asarray(self.targets, dtype=float)
        if targets.ndim != 1 or len(targets) == 0 or not np.isfinite(targets).all():
            raise InputError("targets must be a non-empty list of finite imposed displacements (mm)")
        if self.load_pattern is not None and np.shape(self.load_pattern) != loaded.shape:
            raise InputError("load_pattern must have one value per loaded dof")
        if self.strength_factor is not None:
            sf = np.asarray(self.strength_factor)
            if sf.shape != (lat.n_elements,) or not (sf > 0).all():
                raise InputError(f"strength_factor must be ({lat.n_elements},) positive values")
        if self.gauss_points not in (1, 2, 3):
            raise InputError(f"gauss_points must be 1, 2 or 3, got {self.gauss_points!r}")

    @property
    def pattern(self) -> np.ndarray:
        return np.ones(len(self.loaded_dofs)) if self.load_pattern is None else np.asarray(self.load_pattern, float)


@dataclass(frozen=True, eq=False)
class StepResult:
    """One converged load step (or the failed last one, converged False).

    imposed_displacement lambda (mm), load (N); iterations and factorisations of the step
    (over all its substeps); substeps (1 unless the step was cut); displacement (3n,) mm/rad;
    jump, stress (m, g, 2) normal/tangential (mm, MPa); damage (m, g) = 1 - secant ratio;
    kappa (m, g) largest opening (mm); cracked_gauss_points: kappa beyond onset;
    detached_particles: particles held only by floor-stiffness springs; floor_force (N): the
    largest force that floor springs carry across the cracked facets; energies in N mm;
    message: why the step failed, or on a converged step a note (substeps rescued by
    monotone iterations).
    """

    step: int
    imposed_displacement: float
    load: float
    converged: bool
    iterations: int
    factorisations: int
    substeps: int
    displacement: np.ndarray
    jump: np.ndarray
    stress: np.ndarray
    damage: np.ndarray
    kappa: np.ndarray
    cracked_gauss_points: int
    detached_particles: int
    floor_force: float
    external_work: float
    stored_energy: float
    dissipated_energy: float
    seconds: float
    solver: dict = field(default_factory=dict)
    message: str = ""

    @property
    def energy_balance_error(self) -> float:
        """(external work - stored - dissipated) / external work."""
        if self.external_work == 0:
            return 0.0
        return (self.external_work - self.stored_energy - self.dissipated_energy) / self.external_work


def local_strength(problem: FractureProblem, shape) -> np.ndarray:
    """f_n per element and Gauss point (m, g), MPa."""
    factor = 1.0 if problem.strength_factor is None else np.asarray(problem.strength_factor, float)[:, None]
    return np.broadcast_to(problem.law.tensile_strength * factor, shape).copy()


def onset_openings(problem: FractureProblem, geometry: elements.ElementGeometry) -> np.ndarray:
    """w0 = f_n L / E_n per element and Gauss point (m, g), mm."""
    strength = local_strength(problem, geometry.r1.shape)
    return strength * geometry.length[:, None] / problem.material.normal_modulus


def admissible_element_length(law: SofteningLaw, material: ElasticMaterial, strength: float | None = None) -> float:
    """Largest member length L for which the elastic energy a facet stores at onset,
    f_n^2 L / (2 E_n) per area, does not exceed what its softening branch dissipates."""
    f = law.tensile_strength if strength is None else strength
    lo, hi = 0.0, 1.0
    def excess(length):
        w0 = f * length / material.normal_modulus
        return 0.5 * f * w0 - float(law.work_to(np.inf, w0))
    while excess(hi) < 0:
        hi *= 2.0
        if hi > 1e12:
            return np.inf
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if excess(mid) < 0 else (lo, mid)
    return lo


class ElementSizeWarning(UserWarning):
    """Elements too long for their softening law (snap-back within the element)."""


def check_element_size(problem: FractureProblem, geometry: elements.ElementGeometry | None = None) -> str | None:
    """A warning naming the elements longer than the admissible length, or None."""
    if geometry is None:
        geometry = elements.build_element_geometry(problem.lattice, problem.gauss_points)
    limit = admissible_element_length(problem.law, problem.material)
    factor = 1.0 if problem.strength_factor is None else np.asarray(problem.strength_factor)
    # a weaker element stores less at onset: compare L f^2 against limit f_n^2
    too_long = np.flatnonzero(geometry.length * factor ** 2 > limit)
    if len(too_long) == 0:
        return None
    return (f"{len(too_long)} elements are longer than the admissible length {limit:.4g} mm "
            f"(elastic energy at onset exceeds the softening energy: snap-back within the element): "
            f"elements {_show(too_long)}")


SHEAR_PATH_INTERVALS = 16


class _Stepper:
    """The mutable state of one run, kept out of the public data."""

    def __init__(self, problem: FractureProblem, solver, solver_options, partial_assembly=True):
        self.problem = problem
        lat = problem.lattice
        loaded = np.asarray(problem.loaded_dofs, dtype=np.int64)
        supports = problem.fixed.merged(Supports(loaded, problem.pattern.copy()))
        check_rigid_body_suppressed(lat.nodes, lat.elements, supports.dofs)
        self.elastic = Problem(lat, problem.material, problem.gauss_points, supports, loaded=loaded)
        self.model = static.build_model(self.elastic)
        self.geometry = self.model.geometry
        static.check_shear_free_rotation(self.elastic, self.geometry)
        self.size_warning = check_element_size(problem, self.geometry)
        self.w0 = onset_openings(problem, self.geometry)
        self.strength = local_strength(problem, self.w0.shape)
        self.gauss_length = np.broadcast_to(self.geometry.length[:, None], self.w0.shape).ravel().copy()
        self.area = self.geometry.weight_factor * self.geometry.length[:, None]  # t h w_i / 2, mm^2
        shape = self.w0.shape
        self.kappa = np.zeros(shape)
        self.ratio = np.ones(shape)
        self.assembled_ratio = np.full(shape, np.nan)
        self.u = np.zeros(lat.n_dofs)
        self.lam = 0.0
        self.load = 0.0
        self.external_work = 0.0
        self.shear_dissipation = 0.0
        self.jump = np.zeros(shape + (2,))  # of the committed state
        self.free = self.model.split.free
        self.prescribed = supports.dofs
        self.pattern_values = np.zeros(lat.n_dofs)
        self.pattern_values[loaded] = problem.pattern
        self.loaded = loaded
        self.linear = make_solver(solver, len(self.free), rigid_body_modes(lat.nodes)[self.free], **solver_options)
        self.floor = problem.options.residual_ratio
        self.partial_assembly = partial_assembly
        self.previous = None
        self.changed_since_factor = 0  # elements refilled since the last factorisation
        self.factor_rate = None  # residual reduction of the last iteration that refactorised
        self.stale_iterations = 0  # iterations since the last factorisation

    def secant_ratio(self, kappa):
        """r(kappa) (m, g): sigma(kappa) / (E_n kappa / L) where kappa > w0, else 1; floored."""
        ratio = np.ones(kappa.shape)
        cracked = np.flatnonzero(kappa > self.w0)  # few of all Gauss points: work on those only
        if len(cracked):
            ratio.ravel()[cracked] = self._cracked_ratio(kappa.ravel()[cracked], cracked)
        return ratio

    def _cracked_ratio(self, kappa, points):
        """r at openings kappa (any shape, beyond onset) of the flat Gauss points ``points``
        (kappa.shape[0],)."""
        pick = (slice(None),) + (None,) * (kappa.ndim - 1)
        envelope = self.problem.law.envelope(kappa, self.w0.ravel()[points][pick], self.strength.ravel()[points][pick])
        return np.maximum(envelope * self.gauss_length[points][pick] / (self.problem.material.normal_modulus * kappa),
                          self.floor)

    def _assemble(self, ratio):
        """Refill the matrices for ``ratio``: only the elements whose ratio changed since the
        last assembly, and only the rows of their nodes."""
        changed = np.flatnonzero(np.any(ratio != self.assembled_ratio, axis=1))
        if len(changed) == self.problem.lattice.n_elements or (len(changed) and not self.partial_assembly):
            self.full, self.kff = self.model.assemble(ratio)
        elif len(changed):
            nodes = np.unique(self.problem.lattice.elements[changed])
            self.full, self.kff = self.model.assemble(ratio, element_ids=changed, node_ids=nodes)
        self.assembled_ratio[changed] = ratio[changed]
        return len(changed)

    def _needs_factor(self, last_rate) -> bool:
        """Whether the next iteration should refactorise the secant matrix or go on with the
        last factor. An iteration with the last factor costs about 1 / (1 + refactor_cost) of
        one that refactorises, so the old factor is kept while its residual reduction per
        iteration, raised to the power 1 + refactor_cost, beats the reduction measured on the
        last iteration of the step that refactorised, and for at most refactor_cost
        iterations in a row (a fresh factor's reduction changes as cracks open, so it is
        measured again). Decisions use residual reductions only, never timings, so that runs
        are repeatable."""
        opts = self.problem.options
        if not (opts.reuse_factor and self.linear.direct and self.linear.stats.factorisations):
            return True
        if not self.changed_since_factor or last_rate is None:
            return False
        if last_rate >= 1.0 or self.factor_rate is None or self.stale_iterations >= opts.refactor_cost:
            return True
        fresh = min(max(self.factor_rate, 1e-3), 1.0 - 1e-9)
        return np.log(last_rate) * (1.0 + opts.refactor_cost) > np.log(fresh)

    def iterate(self, lam, monotone, crack_limit=0):
        """Secant iterations at imposed displacement lam (eq. 23).

        The iteration is a fixed point kappa = G(kappa): moduli from the openings kappa, solve,
        new openings G. Each iteration corrects the displacements by P^-1 r, with r the
        out-of-balance force at the free dofs under the current moduli and P the secant matrix
        of the current moduli (the paper's iteration) or, while that converges fast enough
        (``_needs_factor``), the last factorised one. It converges slowly where the rest of the
        specimen is much more compliant than the opening crack (a fine mesh, a long bar).
        Anderson mixing of the openings was tried and rejected: its extrapolations jumped to
        equilibria with more cracked layers (a bar with several cracked layers is an
        equilibrium too). The step has converged when the out-of-balance force at the free
        dofs, with the moduli updated from the latest openings, is below
        ``residual_tolerance`` x the force at the prescribed ones. With ``crack_limit`` > 0 the
        attempt stops after the first solve if more than that many Gauss points would start to
        crack (converged None), so that the caller can resolve the onset sequence with a
        smaller increment. Returns (converged, u, kappa, jump, iterations); on convergence the
        assembled matrices hold the moduli that go with kappa.
        """
        opts = self.problem.options
        mat = self.problem.material
        free = self.free
        x = self._predict(lam) if opts.predictor else self.kappa
        self.changed_since_factor += self._assemble(self.secant_ratio(x))
        u = self.u.copy()
        u[self.prescribed] = lam * self.pattern_values[self.prescribed]
        internal = self.full @ u
        before = np.linalg.norm(internal[free])
        scale = np.linalg.norm(internal[self.prescribed])
        rate = None
        history = [before]
        self.factor_rate = None  # the reduction a fresh factor gives changes from step to step
        for k in range(1, opts.max_iterations + 1):
            refactor = self._needs_factor(rate)
            if refactor:
                self.linear.update(self.kff)
                self.changed_since_factor = 0
                self.stale_iterations = 0
            else:
                self.stale_iterations += 1
            u[free] += self.linear.solve(-internal[free], scale)
            if not np.isfinite(u).all():
                raise SolverError(f"solver {self.linear.name} returned non-finite displacements")
            jump, _ = elements.facet_jumps_and_stresses(self.geometry, self.problem.lattice, u,
                                                        mat.normal_modulus, mat.shear_modulus)
            g = np.maximum(x if monotone else self.kappa, jump[:, :, 0])
            if k == 1 and crack_limit > 0:
                onsets = int(np.count_nonzero((g > self.w0) & (self.kappa <= self.w0)))
                if onsets > crack_limit:
                    return None, u, g, jump, k
            self.changed_since_factor += self._assemble(self.secant_ratio(g))
            internal = self.full @ u
            scale = np.linalg.norm(internal[self.prescribed])
            after = np.linalg.norm(internal[free])
            if after <= opts.residual_tolerance * scale or scale == 0.0:
                return True, u, g, jump, k
            rate = after / before if before > 0 else 1.0
            if refactor:
                self.factor_rate = rate
            before = after
            x = g
            history.append(after)
            window = 0 if monotone else opts.stagnation_window
            if window and k > window and min(history[-window:]) > 0.5 * min(history[:-window]):
                return False, u, g, jump, k  # no progress: a smaller increment does better
        return False, u, g, jump, opts.max_iterations

    def _predict(self, lam):
        """Openings of the cracks already open, extrapolated linearly from the last two
        committed states to the imposed displacement lam: a better first secant stiffness."""
        if self.previous is None:
            return self.kappa
        lam_prev, kappa_prev = self.previous
        if self.lam == lam_prev:
            return self.kappa
        growth = (self.kappa - kappa_prev) * ((lam - self.lam) / (self.lam - lam_prev))
        open_cracks = (kappa_prev > self.w0) & (growth > 0)
        return np.where(open_cracks, self.kappa + growth, self.kappa)

    def _shear_dissipation(self, kappa, jump, intervals=SHEAR_PATH_INTERVALS):
        """Energy (N mm) the shear springs release in a step: as the ratio r drops, a spring at
        slip s gives up 1/2 E_s s^2 (-dr) / L per area. Only the step's end points are known;
        along the step the normal opening and the slip are taken to move linearly from the
        committed state to the new one, kappa following the opening once it exceeds the
        committed kappa, and the Stieltjes integral of s^2 dr is summed over ``intervals``
        pieces. (A trapezoid over the step's end points charged a facet that breaks and then
        slides far in one step with energy it never stored.)"""
        grown = np.flatnonzero(kappa > self.kappa)
        if len(grown) == 0:
            return 0.0
        k_old, k_new = self.kappa.ravel()[grown], kappa.ravel()[grown]
        w_old = self.jump[:, :, 0].ravel()[grown]
        s_old, s_new = self.jump[:, :, 1].ravel()[grown], jump[:, :, 1].ravel()[grown]
        edges = np.linspace(0.0, 1.0, intervals + 1)
        path = np.maximum(k_old[:, None], w_old[:, None] + edges * (k_new - w_old)[:, None])
        ratio = np.ones(path.shape)
        beyond = path > self.w0.ravel()[grown][:, None]
        rows = np.nonzero(beyond)[0]
        ratio[beyond] = self._cracked_ratio(path[beyond], grown[rows])
        middle = 0.5 * (edges[1:] + edges[:-1])
        slip_sq = (s_old[:, None] + middle * (s_new - s_old)[:, None]) ** 2
        release = np.sum(slip_sq * (ratio[:, :-1] - ratio[:, 1:]), axis=1)
        wf = self.geometry.weight_factor.ravel()[grown]
        return float(0.5 * self.problem.material.shear_modulus * np.sum(wf * release))

    def commit(self, lam, u, kappa, jump):
        ratio = self.secant_ratio(kappa)
        reactions = self.full @ u
        load = float(reactions[self.loaded] @ self.problem.pattern)
        self.external_work += 0.5 * (load + self.load) * (lam - self.lam)
        self.shear_dissipation += self._shear_dissipation(kappa, jump)
        self.jump = jump
        self.previous = (self.lam, self.kappa)
        self.u, self.kappa, self.ratio, self.lam, self.load = u, kappa, ratio, lam, load
        return reactions


def run(problem: FractureProblem, solver="auto", partial_assembly: bool = True,
        **solver_options) -> Iterator[StepResult]:
    """Yield a StepResult per target of ``problem.targets``; a step that does not converge is
    halved up to ``options.max_cuts`` times; if it still fails, a last StepResult with
    converged False and the reason is yielded and the run ends. The run also ends when the load
    has fallen below ``options.stop_fraction`` of the peak. ``partial_assembly=False``
    recomputes every element at every change (to measure what the partial refill saves);
    ``solver_options`` go to the solver (``reuse_analysis`` for CHOLMOD; ``reuse_hierarchy``,
    ``warm_start``, ``tolerance`` for AMG)."""
    state = _Stepper(problem, solver, solver_options, partial_assembly)
    if state.size_warning:
        warnings.warn(state.size_warning, ElementSizeWarning, stacklevel=2)
    opts = problem.options
    peak = 0.0
    for step, target in enumerate(np.asarray(problem.targets, dtype=float)):
        t0 = time.perf_counter()
        factor_before = state.linear.stats.factorisations
        start = state.lam
        level, substeps, iterations, onset_cuts, rescued = 0, 0, 0, 0, 0
        message = ""
        converged = True
        while state.lam != target:
            increment = (target - start) / 2 ** level
            nxt = state.lam + increment
            if (increment > 0 and nxt > target) or (increment < 0 and nxt < target) or abs(target - nxt) < 1e-12 * abs(increment):
                nxt = target
            try:
                limit = opts.max_new_cracks if onset_cuts < opts.max_onset_cuts else 0
                ok, u, kappa, jump, its = state.iterate(nxt, opts.monotone, limit)
                iterations += its
                if ok is None:
                    # too many Gauss points reach onset at once: resolve which crack first
                    onset_cuts += 1
                    level += 1
                    continue
                if not ok and not opts.monotone and level == opts.max_cuts:
                    # the last resort: damage growing monotonically within the step converges
                    # where the plain iteration oscillates (it may crack a little too much)
                    ok, u, kappa, jump, its = state.iterate(nxt, True)
                    iterations += its
                    rescued += bool(ok)
            except LatticeFracError as exc:
                ok, its, message = False, 0, f"{type(exc).__name__}: {exc}"
                converged = False
                break
            if ok:
                state.commit(nxt, u, kappa, jump)
                substeps += 1
                level = max(level - 1, 0)
            elif level < opts.max_cuts + onset_cuts:
                level += 1
            else:
                converged = False
                message = (f"step {step} (imposed displacement {target:.6g} mm) did not converge in "
                           f"{opts.max_iterations} secant iterations"
                           + (f" (or stalled for {opts.stagnation_window})" if opts.stagnation_window else "")
                           + f" even after {opts.max_cuts} halvings "
                           f"(last increment {increment:.3g} mm, reached {state.lam:.6g} mm)")
                break
        if converged and rescued:
            message = (f"{rescued} substep(s) converged only with monotone damage growth: damage there may "
                       "exceed the equilibrium's, which the energy balance error shows")
        result = _step_result(state, step, iterations, state.linear.stats.factorisations - factor_before,
                              substeps, converged, message, time.perf_counter() - t0)
        peak = max(peak, result.load)
        yield result
        if not converged:
            return
        if opts.stop_fraction > 0 and peak > 0 and result.load < opts.stop_fraction * peak and step > 0:
            return


def _step_result(state: _Stepper, step, iterations, factorisations, substeps, converged, message, seconds):
    problem = state.problem
    mat, law = problem.material, problem.law
    jump, stress = elements.facet_jumps_and_stresses(state.geometry, problem.lattice, state.u, mat.normal_modulus,
                                                     mat.shear_modulus, state.ratio)
    wf = state.geometry.weight_factor
    stored = 0.5 * float(np.sum(wf * state.ratio * (mat.normal_modulus * jump[:, :, 0] ** 2
                                                     + mat.shear_modulus * jump[:, :, 1] ** 2)))
    dissipated = float(np.sum(state.area * law.dissipated(state.kappa, state.w0, state.strength))) + state.shear_dissipation
    on_floor = state.ratio <= state.floor * (1 + 1e-12)
    floor_force = float(np.abs(stress[:, :, 0] * state.area * on_floor).sum())
    active = ~on_floor.all(axis=1)
    detached = 0
    if not active.all():
        lat = problem.lattice
        detached = sum(len(members) for members, *_ in
                       underconstrained_groups(lat.nodes, lat.elements[active], state.prescribed))
    return StepResult(step, float(state.lam), float(state.load), converged, iterations, factorisations, substeps,
                      state.u.copy(), jump, stress, 1.0 - state.ratio, state.kappa.copy(),
                      int((state.kappa > state.w0).sum()), detached, floor_force, float(state.external_work),
                      stored, dissipated, seconds, state.linear.stats.as_dict(), message)
