"""Options of the secant iteration: what a user tunes, kept light (numpy only)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from latticefrac.errors import InputError


@dataclass(frozen=True)
class SecantOptions:
    """Tolerances and limits of the secant iteration (eq. 23). Measured effects of the
    defaults: benchmarks/README.md, "Secant options: measured effect of the defaults".

    residual_tolerance: the iteration stops when the out-of-balance force at the free dofs,
    evaluated with the moduli updated from the latest openings, falls below this fraction of
    the force at the prescribed dofs (2-norms), or when no modulus changes.
    max_iterations: per (sub)step and attempt. max_cuts: how many times a step that does not
    converge is halved.
    max_new_cracks: a (sub)step whose first iterate would start more Gauss points cracking than
    this is halved, up to max_onset_cuts times per step, so that the onset order is resolved
    (0, the default, disables it).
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
    ``refactor_cost`` the cost of a factorisation in iterations (see
    ``SecantState.needs_factor``), which also caps the iterations on one factor. On the 100 mm
    direct-tension run (4.8k unknowns, where a factorisation costs about 8 stale-factor
    iterations) 8, 16, 32 and 64 gave 2457, 2548, 2717 and 2955 iterations with 286, 165, 97
    and 61 factorisations, and 32 ran the 50 random panels of benchmarks/stress/realisations.py
    in the least time (10 of them: 15492 iterations and 916 factorisations against 14783 and
    2007 at 8, 20872 and 845 at 64). The converged states satisfy the same test;
    the path between them differs, so results differ within the tolerance. Only direct solvers keep a factor;
    AMG sets up a hierarchy per iteration (unless reuse_hierarchy).
    stagnation_window: a (sub)step whose residual has not halved within this many iterations
    gives up at once and is halved, instead of running to max_iterations (0 disables; never
    applied to the monotone rescue).
    relaxation: the factor omega (0 < omega <= 1; 1: never) by which an attempt whose residual
    keeps jumping up relaxes its trial openings, x + omega (G(x) - x) (``secant.OpeningRelaxation``:
    the same equilibria, reached where the plain iteration oscillates). On the 50 random panels
    of benchmarks/stress/realisations.py 0.5 cut the secant iterations from 215785 to 70899 and
    the monotone-rescued steps from 90 to 9 (before ``bridge``), every peak the same.
    bridge: a substep that does not converge at the finest cut follows the equilibrium path under
    dissipation control until the imposed displacement passes its target (``fracture.bridge``)
    before the monotone rescue is tried; only under displacement control, never when
    ``monotone``. On the 50 random panels it replaced all 9 monotone-rescued steps.
    predictor: the first iterate of a step extrapolates the openings of the cracks already open
    from the last two committed steps (the first secant stiffness is then close to the
    converged one).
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
    refactor_cost: float = 32.0
    stagnation_window: int = 50
    relaxation: float = 0.5
    bridge: bool = True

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
        if not isinstance(self.bridge, (bool, np.bool_)):
            raise InputError(f"bridge must be True or False, got {self.bridge!r}")
        if not (0 < self.relaxation <= 1):
            raise InputError(f"relaxation must lie in (0, 1], got {self.relaxation!r}")
        if not (self.refactor_cost >= 0 and np.isfinite(self.refactor_cost)):
            raise InputError(f"refactor_cost must be a finite number >= 0, got {self.refactor_cost!r}")
        if not (0 <= self.stop_fraction < 1):
            raise InputError(f"stop_fraction must lie in [0, 1), got {self.stop_fraction!r}")
