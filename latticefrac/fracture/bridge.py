"""Snap-through bridges of displacement control. Where a displacement-controlled substep does not
converge even at the finest cut, the equilibrium path usually drops steeply (a crack jumping
through a ligament) or turns back before the imposed displacement is reached, and the plain
iteration creeps without converging. A bridge follows that stretch of the path under dissipation
control (``control.DissipationConstraint``: the load factor is an unknown) from the committed
state until the load-point displacement passes the substep's target, and then lands on the
target under displacement control. Every substep of it is a converged equilibrium, so the
monotone rescue (which may over-crack) is not needed there.

On the 50 random panels of benchmarks/stress/realisations.py the 9 steps that were still
rescued by monotone iterations (after ``secant.OpeningRelaxation``) were all bridged instead:
73136 secant iterations against 70899, every peak the same, the largest energy balance error
of the runs concerned 0.0100 against 0.0104.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from latticefrac.fracture import control

if TYPE_CHECKING:
    from latticefrac.fracture.secant import SecantState

SMALLEST_FRACTION = 2.0**-16
"""A bridge gives up once a failing substep has been halved below this fraction of
``control.default_increment``."""
MAX_SUBSTEPS = 5000
"""Dissipation-controlled substeps a bridge takes at most."""


@dataclass(frozen=True)
class BridgeOutcome:
    """What a bridge did: whether it ``reached`` its goal (False: it gave up, the state stays at
    its last converged substep), the secant ``iterations`` of all its attempts and the
    ``substeps`` it committed."""

    reached: bool
    iterations: int
    substeps: int


def bridge(state: SecantState, goal: float) -> BridgeOutcome:
    """Commit dissipation-controlled substeps from the committed state until its load factor
    lambda (the imposed displacement, mm) reaches ``goal`` (> lambda), then land on ``goal``: by
    a displacement-controlled attempt from the last substep short of it, where the path moves
    forward again, or, should that fail, with the substep that passed it (the loaded dofs then
    move back to ``goal`` in the next attempt, elastically). A failing substep is halved down to
    ``SMALLEST_FRACTION`` of ``control.default_increment``; the increment adapts
    (``control.adapted_increment``) and is kept for the next bridge of the run
    (``state.bridge_increment``). ``state.control_value`` stays the imposed displacement."""
    largest = control.default_increment(state.problem)
    size = state.bridge_increment or largest * control.FIRST_FRACTION
    iterations = substeps = 0
    while substeps < MAX_SUBSTEPS and size >= SMALLEST_FRACTION * largest:
        state.previous = None  # the predictor extrapolates in the imposed displacement, not in energy
        try:
            ok, u, kappa, jump, its, lam = state.iterate(
                control.DissipationConstraint(state.law_dissipation + size), False
            )
        except control.ControlExhaustedError:
            break  # nothing left to dissipate: the specimen has come apart
        iterations += its
        if not ok:
            size *= 0.5
            continue
        if lam >= goal:
            landed, its = _land(state, goal)
            if not landed:
                state.commit(lam, u, kappa, jump, lam)
            state.previous = None
            return BridgeOutcome(True, iterations + its, substeps + 1)
        state.commit(lam, u, kappa, jump, lam)
        substeps += 1
        size = state.bridge_increment = control.adapted_increment(size, its, 1, largest)
    state.previous = None
    return BridgeOutcome(False, iterations, substeps)


def _land(state: SecantState, goal: float) -> tuple[bool, int]:
    """A displacement-controlled attempt at ``goal`` from the committed state, committed if it
    converges; (converged, its iterations)."""
    ok, u, kappa, jump, its, lam = state.iterate(control.DisplacementConstraint(goal), False)
    if ok:
        state.commit(lam, u, kappa, jump, lam)
    return bool(ok), its
