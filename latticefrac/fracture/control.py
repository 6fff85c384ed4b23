"""What a secant step holds fixed: the imposed displacement, a gauge's reading (indirect
displacement control, "cmod") or the energy the softening law dissipates ("dissipation", the
dissipation-based arc length of Gutierrez 2004 and Verhoosel, Remmers and Gutierrez 2009 for a
secant model).

At fixed secant ratios the lattice is linear: the displacements for load factor lambda (the
loaded dofs moved by lambda ``load_factors``, mm) are lambda times those for lambda = 1, and so
are the facet jumps and the gauge readings. Each secant iteration therefore solves for some
lambda, and a ``Constraint`` then picks the lambda that meets its target, by which the
iteration scales its trial state before it updates the openings kappa; the iteration has
converged when that scaled state is in equilibrium under the moduli of the openings it gives.
Displacement control leaves lambda alone, so it is the plain secant iteration.

Dissipation control. The controlled quantity is the energy the law dissipates,
sum over Gauss points of area x ``law.dissipated(kappa)`` (N mm). A step asks for a given
increment; with the trial jumps j of lambda = 1 the openings at s are max(kappa_c,
opening(s j)), whose dissipation D(s) is non-decreasing in s (openings are positively
homogeneous of degree 1 in the jumps), so the root D(s) = increment is unique where D grows
and bracketed by doubling, then found by Brent's method. A single softening spring then converges in one iteration at any
point of its softening branch, through snap-back included: the load factor may fall from one
step to the next. What the law does not count (the shear springs' release with coupling
"paper", the auxiliary stresses of the homogeneous model) is not controlled but still reported.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np

from latticefrac.errors import InputError, LatticeFracError
from latticefrac.gauges import AttachedGauges

if TYPE_CHECKING:
    from latticefrac.fracture.problem import FractureProblem
    from latticefrac.fracture.secant import SecantState

ROOT_TOLERANCE = 1e-12
"""Relative tolerance of the dissipation root (``scipy.optimize.brentq``)."""
MAX_DOUBLINGS = 200


class ControlExhaustedError(LatticeFracError):
    """The controlled quantity cannot reach its target any more: no Gauss point left to
    dissipate the energy asked for (the specimen has come apart). The run ends there."""


class Constraint(Protocol):
    """What one secant (sub)step holds fixed: ``target``, a value of the controlled quantity."""

    @property
    def target(self) -> float:
        """The value the step holds."""
        ...

    def guess(self, state: SecantState) -> float:
        """The load factor lambda of the first solve (nonzero)."""
        ...

    def load_factor(self, state: SecantState, lam: float, jump: np.ndarray, u: np.ndarray, base: np.ndarray) -> float:
        """The lambda meeting the target, given the trial state (u (3n,), law jumps (m, g, 2))
        solved at load factor ``lam``; ``base`` (m, g): the openings kappa never falls below."""
        ...


@dataclass(frozen=True)
class DisplacementConstraint:
    """Imposed displacement: lambda = target (mm)."""

    target: float

    def guess(self, state: SecantState) -> float:
        """The target itself."""
        return self.target

    def load_factor(self, state: SecantState, lam: float, jump: np.ndarray, u: np.ndarray, base: np.ndarray) -> float:
        """The target itself."""
        return self.target


@dataclass(frozen=True)
class GaugeConstraint:
    """Indirect displacement control: gauge ``index`` of ``gauges`` reads ``target`` (mm)."""

    gauges: AttachedGauges
    index: int
    target: float

    def guess(self, state: SecantState) -> float:
        """Extrapolated from the committed state's reading (linear in lambda), else the target."""
        reading = state.control_value
        if state.lam != 0 and reading != 0:
            return state.lam * self.target / reading
        return self.target

    def load_factor(self, state: SecantState, lam: float, jump: np.ndarray, u: np.ndarray, base: np.ndarray) -> float:
        """lam x target / reading(u): the reading is linear in lambda at fixed ratios."""
        reading = read_gauge(self.gauges, self.index, u)
        if reading == 0 or not np.isfinite(reading):
            raise ControlExhaustedError(
                f"gauge {self.gauges.names[self.index]!r} reads {reading!r} mm under load factor {lam:.6g}: it no "
                "longer responds to the load and cannot control the run"
            )
        return lam * self.target / reading


def read_gauge(gauges: AttachedGauges, index: int, u: np.ndarray) -> float:
    """Reading (mm) of gauge ``index`` at displacements u (3n,)."""
    return gauges.read(u)[gauges.names[index]]


@dataclass(frozen=True)
class DissipationConstraint:
    """The law's dissipated energy reaches ``target`` (N mm) over the whole specimen."""

    target: float

    def guess(self, state: SecantState) -> float:
        """The committed load factor (the root is found after the first solve)."""
        return state.lam if state.lam != 0 else 1.0

    def load_factor(self, state: SecantState, lam: float, jump: np.ndarray, u: np.ndarray, base: np.ndarray) -> float:
        """The s > 0 with the dissipation of max(base, opening(s jump / lam)) = target (Brent's method)."""
        law = state.problem.law
        unit = state.opening(jump).ravel() / lam  # openings at lambda = 1, (m g,)
        floor = np.maximum(base.ravel(), state.w0.ravel())
        area, w0, strength = state.area.ravel(), state.w0.ravel(), state.strength.ravel()
        toughness = None if state.toughness is None else state.toughness.ravel()
        at_base = _base_dissipation(state, base)
        live = np.flatnonzero(unit > 0)
        if len(live) == 0:
            raise ControlExhaustedError("no Gauss point opens under the load: nothing left to dissipate")
        reach = floor[live] / unit[live]  # the load factor at which each live point opens beyond its floor
        order = np.argsort(reach)
        ordered, reach = live[order], reach[order]
        base_before = np.concatenate([[0.0], np.cumsum(at_base[ordered])])
        everything = float(np.sum(at_base)) - self.target

        def excess(s: float) -> float:
            # only the points whose reach lies below s dissipate beyond their base
            n = int(np.searchsorted(reach, s))
            points = ordered[:n]
            kappa = np.maximum(floor[points], s * unit[points])
            tough = None if toughness is None else toughness[points]
            dissipated = float(np.sum(area[points] * law.dissipated(kappa, w0[points], strength[points], tough)))
            return dissipated + everything - float(base_before[n])

        low = float(reach[0])
        if everything >= 0:
            return low  # the floor (monotone rescue) already dissipates what is asked
        high = 2.0 * low
        for _ in range(MAX_DOUBLINGS):
            if excess(high) >= 0:
                break
            low, high = high, 2.0 * high
        else:
            raise ControlExhaustedError(
                f"the cracks left cannot dissipate the {self.target - state.law_dissipation:.4g} N mm asked for "
                f"(dissipated so far {state.law_dissipation:.6g} N mm): the specimen has come apart"
            )
        if excess(high) == 0:
            return high
        from scipy.optimize import brentq

        # the excess is monotone and piecewise smooth in s: Brent's method takes ~10 evaluations where
        # bisection to the same tolerance took ~40
        return float(brentq(excess, low, high, xtol=1e-300, rtol=ROOT_TOLERANCE))


def _base_dissipation(state: SecantState, base: np.ndarray) -> np.ndarray:
    """area x the law's dissipation (m g,) N mm at the openings ``base`` (m, g), kept while the
    same array comes back (the committed openings, all the iterations of a step)."""
    cached = state.base_dissipation
    if cached is not None and cached[0] is base:
        return cached[1]
    toughness = None if state.toughness is None else state.toughness.ravel()
    law = state.problem.law
    values = state.area.ravel() * law.dissipated(base.ravel(), state.w0.ravel(), state.strength.ravel(), toughness)
    state.base_dissipation = (base, values)
    return values


TARGET_ITERATIONS = 20
"""Secant iterations per substep that a dissipation increment adapts to (it shrinks when substeps
need more, and grows back, up to its largest value, when they need fewer)."""
FIRST_FRACTION = 1 / 16
"""The first dissipation step takes this fraction of the increment; easy steps double it back."""


def default_increment(problem: FractureProblem) -> float:
    """G_f t b / n (N mm): a crack across the specimen's narrower side b (its bounding box), t
    the thickness, opened in about as many steps n as ``problem.targets`` has."""
    lat = problem.lattice
    extent = lat.nodes.max(axis=0) - lat.nodes.min(axis=0)
    return problem.law.fracture_energy * lat.thickness * float(extent.min()) / len(problem.targets)


def adapted_increment(size: float, iterations: int, substeps: int, largest: float) -> float:
    """The next dissipation increment (N mm) after a step of ``substeps`` converged substeps and
    ``iterations`` secant iterations at increment ``size``: aimed at ``TARGET_ITERATIONS`` per
    substep (at most halved or doubled), at most ``largest``."""
    per_substep = iterations / max(substeps, 1)
    growth = float(np.clip(np.sqrt(TARGET_ITERATIONS / max(per_substep, 1.0)), 0.5, 2.0))
    return min(largest, size / max(substeps, 1) * growth)


def gauge_index(gauges: AttachedGauges, name: str | None) -> int:
    """The index of the gauge that controls a "cmod" run: ``name``, or the problem's only gauge,
    or the one named "cmod"; InputError naming the gauges there are otherwise."""
    names = gauges.names
    if not names:
        raise InputError(
            "control 'cmod' needs a gauge on the problem (FractureProblem.gauges, e.g. the three-point-bending "
            "scene's 'cmod'); this problem has none: use control 'displacement', 'dissipation' or 'events'"
        )
    if name is None:
        if len(names) == 1:
            return 0
        if "cmod" in names:
            return names.index("cmod")
        raise InputError(f"control 'cmod' needs control_gauge, one of {', '.join(names)}")
    if name not in names:
        raise InputError(f"control_gauge {name!r} is not a gauge of this problem; it has {', '.join(names)}")
    return names.index(name)


@dataclass(frozen=True)
class Controlled:
    """What the steps of a run control: its ``name`` and ``unit`` in messages and the curve,
    and ``constraint``, the Constraint that holds it at a target."""

    name: str
    unit: str
    constraint: Callable[[float], Constraint]


CURVE_QUANTITY = {
    "displacement": ("imposed displacement", "mm"),
    "cmod": ("gauge reading", "mm"),
    "dissipation": ("dissipated energy (the softening law's)", "N mm"),
    "events": ("load factor at the event", "mm"),
}
"""What ``StepResult.control_value`` (``curve.control``) is under each control, and its unit."""

IMPOSED_DISPLACEMENT = Controlled("imposed displacement", "mm", DisplacementConstraint)
DISSIPATED_ENERGY = Controlled("dissipated energy", "N mm", DissipationConstraint)


def gauge_reading(gauges: AttachedGauges, index: int) -> Controlled:
    """Control by the reading of gauge ``index`` (mm)."""
    return Controlled(f"gauge {gauges.names[index]!r}", "mm", lambda target: GaugeConstraint(gauges, index, target))
