"""The secant iteration of one fracture run (eq. 23): the committed and trial state per Gauss
point, and how a trial state is iterated to equilibrium and committed.

State per Gauss point: kappa, the largest opening reached (mm): the normal opening with
``ShearCoupling.PAPER``, the effective opening ``softening.effective_opening`` with
``ShearCoupling.COUPLED`` (``FractureProblem.shear_coupling``). The committed kappa changes only
when a step converges; the iterations of a step work on a trial copy. The secant ratio
r(kappa) = sigma(kappa) / (E_n kappa / L) for kappa beyond the onset opening w0 = f_n L / E_n
(1 before), floored at ``SecantOptions.residual_ratio``, multiplies E_n and E_s alike
(Section 4.1); unloading follows the secant to the origin.

What the facets respond with is the state's ``response``, chosen after ``FractureProblem.model``:
``response.SpringResponse`` (the paper's springs) or ``response.HomogeneousResponse`` (E_n = E_s = E_0 plus the
auxiliary stresses of ``latticefrac.homogeneous``).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from latticefrac import elastic
from latticefrac.constraints import Supports
from latticefrac.dofs import rigid_body_modes
from latticefrac.errors import SolverError
from latticefrac.fracture.control import Constraint
from latticefrac.fracture.problem import (
    FractureProblem,
    check_element_size,
    local_strength,
    local_toughness,
    onset_openings,
)
from latticefrac.fracture.response import check_magnitudes, make_response
from latticefrac.problem import Problem
from latticefrac.softening import effective_opening
from latticefrac.solvers import make_solver
from latticefrac.vocabulary import ShearCoupling, SolverKind

SHEAR_PATH_INTERVALS = 16

TOLERATED_GROWTH = 1.2
"""A residual that grows keeps the factor while it stays below this factor x the smallest residual
since the factorisation: it grows as new cracks soften, which a fresh factor does not undo, and
the bound stops a stale factor's slow divergence. On the 100 mm direct-tension run refactorising
at any growth took 2450 iterations and 287 factorisations, with this bound 2483 and 184. A growth
below 1.2 per iteration tolerated without the bound made a stiff-shear panel (tests/test_stress.py,
E_s = 10 E_n) fail a step."""

OSCILLATION_GROWTH = 1.2
"""An iteration whose residual grows by more than this factor counts towards an oscillation
(``OpeningRelaxation``); smaller growths are a stale factor's, which ``TOLERATED_GROWTH`` handles."""
OSCILLATION_COUNT = 5
OSCILLATION_WINDOW = 10
"""An attempt relaxes its openings once ``OSCILLATION_COUNT`` of its last ``OSCILLATION_WINDOW``
iterations grew the residual beyond ``OSCILLATION_GROWTH``. Counting 2 growths anywhere in the
attempt, the notched regression scene (tests/regression, min_distance 4) took 1010 secant
iterations instead of 605 (its peak 0.07 % higher) and the 100 mm direct-tension run 2508 instead
of 2483; 5 anywhere, 642 and 2483, but the tight references of benchmarks/bench_reference.py
relaxed in their long attempts (1e-6 in 100 steps: 22377 iterations instead of 7515). 5 in 10,
the default, leaves all of these as without relaxation and the peaks of the 50 random panels of
benchmarks/stress/realisations.py unchanged."""
CYCLE_SHARE = 0.3
"""An iteration whose trial openings come back to within this share of their last change of the
openings two iterations before counts like a growth: a two-cycle, whose residual need not grow (in
the last ligament of the random panels it stayed flat at 1-4e-3 for 50 iterations, and every cut
of the step did the same until the monotone rescue). Counting them took the 50 random panels of
benchmarks/stress/realisations.py from 95222 to 70899 secant iterations and from 29 to 9
monotone-rescued steps (a first version at 0.5: 71168 and 9), the regression scenes and the
direct-tension runs unchanged."""
SMALLEST_RELAXATION = 0.25
"""Each further growth halves the relaxation factor down to this share of ``SecantOptions.relaxation``."""


class OpeningRelaxation:
    """Under-relaxation of the trial openings of one attempt: the next moduli come from
    x + omega (G(x) - x) instead of G(x), x the openings the last moduli came from. It starts
    (omega < 1) once the residual has grown by more than ``OSCILLATION_GROWTH``, or the trial
    openings have come back to those of two iterations before (``CYCLE_SHARE``), in
    ``OSCILLATION_COUNT`` of the last ``OSCILLATION_WINDOW`` iterations (facets opening and
    closing in turn, which the plain iteration repeats without end), at ``factor``; each further
    such iteration halves omega, down to ``SMALLEST_RELAXATION`` x factor. Its fixed points are the plain iteration's: a converged
    state is an equilibrium under the moduli of its own openings, no damage is added (the
    convergence test is made on G(x), before relaxing). On the 50 random panels of
    benchmarks/stress/realisations.py (factor 0.5 against none, both before ``fracture.bridge``):
    70899 against 215785 secant iterations, 10699 against 49483 factorisations, 9 against 90
    monotone-rescued steps; seed 9 2959 against 93080 iterations, seed 37 2996 against 45244;
    every peak the same."""

    def __init__(self, factor: float) -> None:
        self.factor = factor
        self.omega = 1.0
        self.iterations = 0  # observed
        self.growths: list[int] = []  # the observed iterations of the window that grew the residual
        self.trials: tuple[np.ndarray | None, np.ndarray | None] = (None, None)  # the last two observed

    def observe(self, rate: float, trial: np.ndarray) -> bool:
        """Count an iteration: its residual reduction ``rate`` (after / before) and its trial
        openings ``trial`` (m, g); whether the next moduli are to come from relaxed openings."""
        self.iterations += 1
        if self.factor >= 1.0:
            return False
        before, last = self.trials
        self.trials = (last, trial)
        cycled = False
        if before is not None and last is not None:
            change = float(np.linalg.norm(trial - last))
            cycled = change > 0 and float(np.linalg.norm(trial - before)) < CYCLE_SHARE * change
        if rate > OSCILLATION_GROWTH or cycled:
            start = self.iterations - OSCILLATION_WINDOW
            self.growths = [k for k in self.growths if k > start] + [self.iterations]
            if self.omega < 1.0:
                self.omega = max(0.5 * self.omega, SMALLEST_RELAXATION * self.factor)
            elif len(self.growths) >= OSCILLATION_COUNT:
                self.omega = self.factor
        return self.omega < 1.0


class SecantState:
    """The mutable state of one fracture run: committed displacements, openings kappa and
    secant ratios, the assembled secant matrices and the linear solver that keeps their factor.
    ``iterate`` finds a trial equilibrium at an imposed displacement; ``commit`` accepts it.

    Energies (N mm) summed over the committed steps: ``external_work``; ``shear_dissipation``,
    what the shear springs release with ``ShearCoupling.PAPER`` (the law does not count it);
    ``compression_dissipation``, what closed normal springs release with
    ``ShearCoupling.COUPLED`` (the law counts everything else). Each is 0 under the other option.
    ``auxiliary_dissipation``: the non-potential part of ``LatticeModel.HOMOGENEOUS``
    (``HomogeneousResponse``), 0 with the springs.
    """

    def __init__(
        self,
        problem: FractureProblem,
        solver: str | SolverKind,
        solver_options: dict[str, Any],
        partial_assembly: bool = True,
    ) -> None:
        self.problem = problem
        lat = problem.lattice
        loaded = np.asarray(problem.loaded_dofs, dtype=np.int64)
        supports = problem.fixed.merged(Supports(loaded, problem.load_factors.copy()))
        self.elastic = Problem(lat, problem.material, problem.gauss_points, supports, loaded=loaded)
        self.model = elastic.build_model(self.elastic, ties=problem.platens)
        self.geometry = self.model.geometry
        self.response = make_response(problem, self.model)
        check_magnitudes(problem, self.geometry)
        self.size_warning = check_element_size(problem, self.geometry)
        self.w0 = onset_openings(problem, self.geometry)
        self.strength = local_strength(problem, self.w0.shape)
        self.toughness = local_toughness(problem, self.w0.shape)  # None: the law's G_f everywhere
        self.gauss_length = np.broadcast_to(self.geometry.length[:, None], self.w0.shape).ravel().copy()
        self.area = self.geometry.weight_factor * self.geometry.length[:, None]  # t h w_i / 2, mm^2
        shape = self.w0.shape
        self.kappa = np.zeros(shape)
        self.ratio = np.ones(shape)
        self.assembled_ratio = np.full(shape, np.nan)
        self._node_mark = np.zeros(lat.n_nodes, dtype=bool)  # all False between calls of ``elastic.element_nodes``
        self.u = np.zeros(lat.n_dofs)
        self.lam = 0.0
        self.load = 0.0
        self.control_value = 0.0  # the committed value of what the steps control (``fracture.control``)
        self.law_dissipation = 0.0  # sum of area x law.dissipated(kappa) over the committed state, N mm
        # (openings, area x law.dissipated of them (m g,)): the dissipation control's cache of its base
        self.base_dissipation: tuple[np.ndarray, np.ndarray] | None = None
        self.external_work = 0.0
        self.shear_dissipation = 0.0
        self.compression_dissipation = 0.0
        self.auxiliary_dissipation = 0.0
        self.coupled = problem.shear_coupling is ShearCoupling.COUPLED
        self.jump = np.zeros(shape + (2,))  # of the committed state
        self.free = self.model.split.free
        self.prescribed = supports.dofs
        self.load_factor_of_dof = np.zeros(lat.n_dofs)
        self.load_factor_of_dof[loaded] = problem.load_factors
        self.loaded = loaded
        self.linear = make_solver(solver, len(self.free), rigid_body_modes(lat.nodes)[self.free], **solver_options)
        self.floor = problem.options.residual_ratio
        self.partial_assembly = partial_assembly
        self.previous: tuple[float, np.ndarray] | None = None
        self.factored_ratio = np.full(shape, np.nan)  # the ratios of the last factorisation
        self.factor_rate: float | None = None  # residual reduction of the last iteration that refactorised
        self.stale_iterations = 0  # iterations since the last factorisation
        self.drift = (1.0, 1.0)  # residual since the last factorisation over the one there: now, smallest
        self.floor_cache: dict[str, Any] = {}  # ``problem.floor_state``'s count of detached particles
        self.bridge_increment: float | None = None  # the last dissipation increment of ``fracture.bridge``, N mm

    def opening(self, jump: np.ndarray) -> np.ndarray:
        """The opening kappa tracks (m, g), mm, of jumps (m, g, 2): the normal jump (paper) or
        the effective opening (coupled)."""
        if self.coupled:
            mat = self.problem.material
            return effective_opening(jump, mat.shear_modulus / mat.normal_modulus)
        return jump[:, :, 0]

    def secant_ratio(
        self, kappa: np.ndarray, base: np.ndarray | None = None, base_ratio: np.ndarray | None = None
    ) -> np.ndarray:
        """r(kappa) (m, g): sigma(kappa) / (E_n kappa / L) where kappa > w0, else 1; floored.
        Given openings ``base`` (m, g) <= kappa and their ratios ``base_ratio`` (m, g), only the
        points where kappa exceeds base are evaluated: within a step most cracks do not grow."""
        if base is None or base_ratio is None:
            ratio = np.ones(kappa.shape)
            cracked = np.flatnonzero(kappa > self.w0)  # few of all Gauss points: work on those only
        else:
            ratio = base_ratio.copy()
            cracked = np.flatnonzero((kappa > base) & (kappa > self.w0))
        if len(cracked):
            ratio.ravel()[cracked] = self._cracked_ratio(kappa.ravel()[cracked], cracked)
        return ratio

    def _cracked_ratio(self, kappa: np.ndarray, points: np.ndarray) -> np.ndarray:
        """r at openings kappa (any shape, beyond onset) of the flat Gauss points ``points``
        (kappa.shape[0],)."""
        pick = (slice(None),) + (None,) * (kappa.ndim - 1)
        toughness = None if self.toughness is None else self.toughness.ravel()[points][pick]
        envelope = self.problem.law.envelope(
            kappa, self.w0.ravel()[points][pick], self.strength.ravel()[points][pick], toughness
        )
        return np.maximum(
            envelope * self.gauss_length[points][pick] / (self.problem.material.normal_modulus * kappa), self.floor
        )

    def _forces(self, u: np.ndarray, ratio: np.ndarray, jump: np.ndarray | None = None) -> np.ndarray:
        """Internal forces (3n,) N at u (3n,) and ``ratio`` (m, g): from the jumps (m, g, 2) mm at
        u (``response.law_jumps``; computed if None) where the response allows it, else from the
        refilled matrices (``_assemble``), which is what a stale-factor iteration then skips."""
        if self.response.matrix_free:
            return self.response.forces_at(self.response.law_jumps(u, ratio) if jump is None else jump, ratio)
        self._assemble(ratio)
        return self.response.internal_forces(self.full, u, ratio)

    def _factorise(self, ratio: np.ndarray) -> None:
        """Refill the matrices for ``ratio`` (m, g) and factorise the free-free one."""
        self._assemble(ratio)
        self.linear.update(self.kff)
        self.factored_ratio = ratio.copy()
        self.stale_iterations = 0
        self.drift = (1.0, 1.0)

    def _assemble(self, ratio: np.ndarray) -> int:
        """Refill the matrices for ``ratio`` (m, g): only the elements whose ratio changed since
        the last assembly, and only the rows of their nodes. Returns how many elements changed."""
        changed = elastic.changed_elements(ratio, self.assembled_ratio)
        if len(changed) == self.problem.lattice.n_elements or (len(changed) and not self.partial_assembly):
            self.full, self.kff = self.model.assemble(ratio)
        elif len(changed):
            nodes = elastic.element_nodes(self.problem.lattice.elements, changed, self._node_mark)
            self.full, self.kff = self.model.assemble(ratio, element_ids=changed, node_ids=nodes)
        self.assembled_ratio[changed] = ratio[changed]
        return len(changed)

    def needs_factor(self, last_rate: float | None, ratio: np.ndarray) -> bool:
        """Whether the next iteration should refactorise the secant matrix or go on with the
        last factor (``ratio`` (m, g): the current moduli). An iteration with the last factor
        costs about 1 / (1 + refactor_cost) of one that refactorises, so the old factor is kept
        while its residual reduction per iteration, raised to the power 1 + refactor_cost,
        beats the reduction measured on the iteration after the last factorisation, and for at
        most refactor_cost iterations in a row. That reduction is kept from attempt to attempt
        until the next factorisation measures it again: measuring it afresh in every attempt
        refactorised at every attempt's second iteration (direct tension: 184 factorisations and
        2483 iterations against 97 and 2717 when kept, 20 % of the run time). Kept before
        ``OpeningRelaxation`` and ``fracture.bridge`` existed, it failed a step of random panel
        23; that step is now bridged (tests/test_bridge.py). A factor serves
        at least two iterations; after that a growing residual refactorises once it exceeds
        ``TOLERATED_GROWTH`` x the smallest since the factorisation (``drift``). Decisions
        use residual reductions only, never timings, so that runs are repeatable."""
        opts = self.problem.options
        if not (opts.reuse_factor and self.linear.direct and self.linear.stats.factorisations):
            return True
        if last_rate is None or np.array_equal(ratio, self.factored_ratio):
            return False
        if self.stale_iterations == 0:
            return False  # the last iteration's rate is the fresh factor's own: new cracks, not its age
        if last_rate >= 1.0:
            return self.drift[0] >= TOLERATED_GROWTH * self.drift[1]
        if self.factor_rate is None or self.stale_iterations >= opts.refactor_cost:
            return True
        fresh = min(max(self.factor_rate, 1e-3), 1.0 - 1e-9)
        return np.log(last_rate) * (1.0 + opts.refactor_cost) > np.log(fresh)

    def iterate(
        self, constraint: Constraint, monotone: bool, crack_limit: int = 0
    ) -> tuple[bool | None, np.ndarray, np.ndarray, np.ndarray, int, float]:
        """Secant iterations under ``constraint`` (eq. 23): an imposed displacement, or a gauge
        reading or a dissipated energy that sets the load factor lambda (``fracture.control``).

        The iteration is a fixed point kappa = G(kappa): moduli from the openings kappa, solve, new
        openings G. Each iteration corrects the displacements by P^-1 r, with r the out-of-balance
        force at the free dofs under the current moduli and P the secant matrix of the current
        moduli (the paper's iteration) or, while that converges fast enough (``needs_factor``), the
        last factorised one. It converges slowly where the rest of the specimen is much more
        compliant than the opening crack (a fine mesh, a long bar). Anderson mixing was rejected: on
        the openings it jumped to equilibria with more cracked layers, on the displacements it moved
        the direct-tension curve. The step has converged when the out-of-balance force at the free
        dofs, with the moduli updated from the latest openings, is below ``residual_tolerance`` x
        the force at the prescribed ones. With ``crack_limit`` > 0 the attempt stops after the first
        solve if more than that many Gauss points would start to crack (converged None), so that the
        caller can resolve the onset sequence with a smaller increment. The openings are
        ``opening(jump)`` (normal or effective, after ``problem.shear_coupling``), and so are the
        onsets counted. An attempt that oscillates relaxes its openings (``OpeningRelaxation``,
        factor ``options.relaxation``; never when ``monotone``). At fixed moduli the state is linear
        in lambda: after each solve the constraint picks lambda (``Constraint.load_factor``) and the
        trial state is scaled to it before the openings are updated. Returns (converged, u, kappa,
        jump, iterations, lambda), jump (m, g, 2) the jumps the law sees (``response.law_jumps``).
        The matrices are refilled only to be factorised (or, for a response that is not
        ``matrix_free``, which reads them in ``correct``, at every force).
        """
        opts = self.problem.options
        free, response = self.free, self.response
        x, ratio, lam, u, internal = self._start(constraint)
        before = np.linalg.norm(internal[free])
        scale = np.linalg.norm(internal[self.prescribed])
        rate: float | None = None
        history = [before]
        relaxation = OpeningRelaxation(1.0 if monotone else opts.relaxation)  # 1: never relaxes
        for k in range(1, opts.max_iterations + 1):
            refactor = self.needs_factor(rate, ratio)
            if refactor:
                self._factorise(ratio)
            else:
                self.stale_iterations += 1
            response.correct(self.linear, self.full, u, internal, ratio, float(scale))
            u = self.model.tie(u)
            if not np.isfinite(u).all():
                raise SolverError(f"solver {self.linear.name} returned non-finite displacements")
            jump = response.law_jumps(u, ratio)
            base = x if monotone else self.kappa
            scaled = constraint.load_factor(self, lam, jump, u, base)
            if scaled != lam:  # linear at fixed moduli: scale the trial state to the constraint's lambda
                u *= scaled / lam
                jump *= scaled / lam
                lam = scaled
            g = np.maximum(base, self.opening(jump))
            base_ratio = ratio if monotone else self.ratio  # the ratios of ``base``
            if k == 1 and crack_limit > 0:
                onsets = int(np.count_nonzero((g > self.w0) & (self.kappa <= self.w0)))
                if onsets > crack_limit:
                    return None, u, g, jump, k, lam
            ratio = self.secant_ratio(g, base, base_ratio)
            internal = self._forces(u, ratio, jump)
            scale = np.linalg.norm(internal[self.prescribed])
            after = np.linalg.norm(internal[free])
            if after <= opts.residual_tolerance * scale or scale == 0.0:
                return True, u, g, jump, k, lam
            rate = float(after / before) if before > 0 else 1.0
            self._record_rate(rate, refactor)
            before = after
            if relaxation.observe(rate, g):
                x = x + relaxation.omega * (g - x)  # >= base, as x and g are
                ratio = self.secant_ratio(x, base, base_ratio)
                internal = self._forces(u, ratio, jump)
            else:
                x = g
            history.append(after)
            window = 0 if monotone else opts.stagnation_window
            if window and k > window and min(history[-window:]) > 0.5 * min(history[:-window]):
                return False, u, g, jump, k, lam  # no progress: a smaller increment does better
        return False, u, g, jump, opts.max_iterations, lam

    def _start(self, constraint: Constraint) -> tuple[np.ndarray, np.ndarray, float, np.ndarray, np.ndarray]:
        """An attempt's first trial state: openings x (m, g) (``_predict``ed, or the committed
        ones), their ratios, lambda's guess, u (3n,) with the prescribed dofs at lambda, and the
        internal forces (3n,) N there."""
        x = self._predict(constraint.target) if self.problem.options.predictor else self.kappa
        ratio = self.secant_ratio(x)
        lam = constraint.guess(self)
        u = self.u.copy()
        u[self.prescribed] = lam * self.load_factor_of_dof[self.prescribed]
        u = self.model.tie(u)  # platen slaves follow their masters
        return x, ratio, lam, u, self._forces(u, ratio)

    def _record_rate(self, rate: float, refactored: bool) -> None:
        """Note an iteration's residual reduction for ``needs_factor``: the drift since the
        factorisation and, after a refactorisation, the fresh factor's rate."""
        self.drift = (self.drift[0] * rate, min(self.drift[1], self.drift[0] * rate))
        if refactored:
            self.factor_rate = rate

    def unit_solution(self) -> np.ndarray:
        """Displacements (3n,) for load factor 1 under the committed moduli (a fresh factor)."""
        self._factorise(self.ratio)
        u = np.zeros(self.problem.lattice.n_dofs)
        u[self.prescribed] = self.load_factor_of_dof[self.prescribed]
        u = self.model.tie(u)
        internal = self.response.internal_forces(self.full, u, self.assembled_ratio)
        scale = float(np.linalg.norm(internal[self.prescribed]))
        self.response.correct(self.linear, self.full, u, internal, self.assembled_ratio, scale)
        return self.model.tie(u)

    def onset_load_factor(self, unit: np.ndarray | None = None) -> float:
        """The load factor (mm) at which the first Gauss point would start to crack under the
        committed moduli (inf if none opens under the load); ``unit``: the ``unit_solution``,
        if already computed."""
        unit = self.unit_solution() if unit is None else unit
        opening = self.opening(self.response.law_jumps(unit, self.ratio))
        reach = np.maximum(self.kappa, self.w0)[opening > 0] / opening[opening > 0]
        return float(reach.min()) if len(reach) else float("inf")

    def _predict(self, target: float) -> np.ndarray:
        """Openings kappa (normal or effective) of the cracks already open, extrapolated linearly
        from the last two committed states to the control value ``target`` (the imposed
        displacement, a gauge reading or a dissipated energy): a better first secant stiffness."""
        if self.previous is None:
            return self.kappa
        value_prev, kappa_prev = self.previous
        if self.control_value == value_prev:
            return self.kappa
        growth = (self.kappa - kappa_prev) * ((target - self.control_value) / (self.control_value - value_prev))
        open_cracks = (kappa_prev > self.w0) & (growth > 0)
        return np.where(open_cracks, self.kappa + growth, self.kappa)

    def _path_dissipation(self, kappa: np.ndarray, jump: np.ndarray, intervals: int = SHEAR_PATH_INTERVALS) -> float:
        """Energy (N mm) released in a step by the springs whose energy the law does not count:
        as the ratio r drops, a spring with jump q gives up 1/2 E q^2 (-dr) / L per area. With
        ``ShearCoupling.PAPER`` those are the shear springs (q the slip, E = E_s); with COUPLED
        the normal springs while closed (q = min(w_n, 0), E = E_n). Only the step's end points are
        known; along the step the opening kappa tracks (normal or effective) and the jumps are
        taken to move linearly from the committed state to the new one, kappa following the
        opening once it exceeds the committed kappa, and the Stieltjes integral of q^2 dr is
        summed over ``intervals`` pieces. (A trapezoid over the step's end points charged a
        facet that breaks and then slides far in one step with energy it never stored.)"""
        grown = np.flatnonzero(kappa > self.kappa)
        if len(grown) == 0:
            return 0.0
        k_old, k_new = self.kappa.ravel()[grown], kappa.ravel()[grown]
        w_old = self.opening(self.jump).ravel()[grown]
        part = 0 if self.coupled else 1
        q_old, q_new = self.jump[:, :, part].ravel()[grown], jump[:, :, part].ravel()[grown]
        edges = np.linspace(0.0, 1.0, intervals + 1)
        path = np.maximum(k_old[:, None], w_old[:, None] + edges * (k_new - w_old)[:, None])
        ratio = np.ones(path.shape)
        beyond = path > self.w0.ravel()[grown][:, None]
        rows = np.nonzero(beyond)[0]
        ratio[beyond] = self._cracked_ratio(path[beyond], grown[rows])
        middle = 0.5 * (edges[1:] + edges[:-1])
        q = q_old[:, None] + middle * (q_new - q_old)[:, None]
        if self.coupled:
            q = np.minimum(q, 0.0)  # an open normal spring is the law's
        release = np.sum(q**2 * (ratio[:, :-1] - ratio[:, 1:]), axis=1)
        wf = self.geometry.weight_factor.ravel()[grown]
        mat = self.problem.material
        return float(0.5 * (mat.normal_modulus if self.coupled else mat.shear_modulus) * np.sum(wf * release))

    def commit(
        self, lam: float, u: np.ndarray, kappa: np.ndarray, jump: np.ndarray, control_value: float | None = None
    ) -> np.ndarray:
        """Accept the trial state (u, kappa, jump) at load factor lam (the imposed displacement,
        mm) and ``control_value`` (what the step controlled; None: lam): secant ratios, load, the
        work and path dissipation of the step. Returns the reactions (3n,), N."""
        ratio = self.secant_ratio(kappa)
        reactions = self._forces(u, ratio, jump)
        load = float(reactions[self.loaded] @ self.problem.load_factors)
        self.external_work += 0.5 * (load + self.load) * (lam - self.lam)
        released = self._path_dissipation(kappa, jump)
        if self.coupled:
            self.compression_dissipation += released
        else:
            self.shear_dissipation += released
        self.auxiliary_dissipation += self.response.commit(u, ratio)
        self.jump = jump
        self.previous = (self.control_value, self.kappa)
        self.u, self.kappa, self.ratio, self.lam, self.load = u, kappa, ratio, lam, load
        self.control_value = lam if control_value is None else control_value
        dissipated = self.problem.law.dissipated(kappa, self.w0, self.strength, self.toughness)
        self.law_dissipation = float(np.sum(self.area * dissipated))
        return reactions
