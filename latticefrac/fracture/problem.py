"""What a fracture run is: its options, its problem, its step results, and element-size checks.

Units: mm, N, MPa; energies in N mm. The loaded dofs move together by the imposed displacement
(load factor) lambda times ``load_pattern``; the steps control lambda itself, a gauge reading or
the dissipated energy (``fracture.control``).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from latticefrac.checks import _show
from latticefrac.constraints import Supports, underconstrained_groups, validate_supports
from latticefrac.dofs import describe_dof, finite_array, index_array, refuse_repeats
from latticefrac.errors import InputError
from latticefrac.fracture.options import SecantOptions
from latticefrac.gauges import Gauge, attach
from latticefrac.lattice import Lattice
from latticefrac.platens import Platen, check_platens
from latticefrac.problem import ElasticMaterial
from latticefrac.softening import SofteningLaw
from latticefrac.vocabulary import LatticeModel, ShearCoupling, check_gauss_points

if TYPE_CHECKING:
    from latticefrac.elements import ElementGeometry
    from latticefrac.homogeneous import HomogeneousMaterial


def _loaded_dofs(values, fixed: Supports, n_dofs: int) -> np.ndarray:
    loaded = index_array(values, "loaded_dofs", "dof", n_dofs)
    if len(loaded) == 0:
        raise InputError("loaded_dofs is empty: no dof would carry the imposed displacement (an empty node set?)")
    refuse_repeats(loaded, "loaded_dofs")
    overlap = np.isin(loaded, fixed.dofs)
    if overlap.any():
        raise InputError(
            f"loaded_dofs overlap the fixed supports: {'; '.join(describe_dof(d) for d in loaded[overlap][:8])}"
        )
    return loaded


def uniform_targets(final: float, steps: int) -> np.ndarray:
    """Imposed displacements final / steps, 2 final / steps, ..., final (mm)."""
    if steps < 1:
        raise InputError(f"steps must be >= 1, got {steps!r}")
    if not np.isfinite(final) or final == 0:
        raise InputError(f"final imposed displacement must be a nonzero number of mm, got {final!r}")
    return final * np.arange(1, steps + 1) / steps


def _strength_factor(values: ArrayLike, lat: Lattice, gauss_points: int, name: str = "strength_factor") -> np.ndarray:
    """``values`` as a positive finite factor of shape (m,) or (m, g), named ``name`` in errors."""
    m = lat.n_elements
    sf = finite_array(values, name, "-")
    if sf.shape not in ((m,), (m, gauss_points)):
        raise InputError(
            f"{name} must have shape ({m},) per element or ({m}, {gauss_points}) per Gauss point, got {sf.shape}"
        )
    if not (sf > 0).all():
        bad = np.flatnonzero((sf <= 0).reshape(m, -1).any(axis=1))
        raise InputError(
            f"{name} must be > 0 per element (and Gauss point): elements {_show(bad)} have {sf[bad[:8]].tolist()}"
        )
    return sf


@dataclass(frozen=True, eq=False)
class FractureProblem:
    """A displacement-controlled fracture run.

    fixed: supports held at zero for the whole run; loaded_dofs (k,) moved together by the
    imposed displacement lambda times ``load_pattern`` (ones by default); targets: the imposed
    displacements of the steps (mm), any sequence (unloading allowed); strength_factor scales
    f_n per element (m,) (a weakened layer) or per element and Gauss point (m, g) (a random
    field, ``latticefrac.fields``), None for uniform strength; toughness_factor likewise scales G_f.
    The load is the work-conjugate of lambda: sum of reactions on loaded_dofs x load_pattern (N).
    shear_coupling: how the shear springs soften (``vocabulary.ShearCoupling``): "paper" (the
    default, Section 4.1) or "coupled" (one effective opening bounds the energy of normal and
    shear springs together); a material choice, so it lives here, not in ``options``.
    model: "springs" (the paper's, default) or "homogeneous" (``vocabulary.LatticeModel``): then
    ``material`` holds the springs' E_n = E_s = E_0 and the macroscopic Young's modulus is
    E = E_0 (1 + poissons_ratio) (``homogeneous_material``); poissons_ratio is unused by "springs".
    platens: particles tied rigidly to a master particle (``platens.Platen``); fixed and
    loaded_dofs then name the masters' dofs and the load is the platens' reaction.
    gauges: name -> ``gauges.Gauge``, read at every step into ``StepResult.gauges`` (mm).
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
    toughness_factor: np.ndarray | None = None
    options: SecantOptions = field(default_factory=SecantOptions)
    shear_coupling: ShearCoupling = ShearCoupling.PAPER
    model: LatticeModel = LatticeModel.SPRINGS
    poissons_ratio: float = 0.0
    platens: tuple[Platen, ...] = ()
    gauges: Mapping[str, Gauge] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "shear_coupling", ShearCoupling.parse(self.shear_coupling))
        object.__setattr__(self, "model", LatticeModel.parse(self.model))
        lat = self.lattice
        if not isinstance(lat, Lattice):
            raise InputError(f"lattice must be a Lattice, got {type(lat).__name__}")
        check_gauss_points(self.gauss_points)
        validate_supports(self.fixed, lat.n_dofs)
        if np.any(self.fixed.values != 0):
            raise InputError(
                "fixed supports must hold zero displacement in a fracture run "
                "(the imposed displacement acts on loaded_dofs)"
            )
        loaded = _loaded_dofs(self.loaded_dofs, self.fixed, lat.n_dofs)
        object.__setattr__(self, "loaded_dofs", loaded)
        targets = finite_array(self.targets, "targets", "mm")
        if targets.ndim != 1 or len(targets) == 0:
            raise InputError(f"targets must be a non-empty 1-D list of imposed displacements (mm), got {targets!r}")
        object.__setattr__(self, "targets", targets)
        if self.load_pattern is not None:
            pattern = finite_array(self.load_pattern, "load_pattern", "-", loaded.shape)
            object.__setattr__(self, "load_pattern", pattern)
        if self.strength_factor is not None:
            object.__setattr__(self, "strength_factor", _strength_factor(self.strength_factor, lat, self.gauss_points))
        if self.toughness_factor is not None:
            toughness = _strength_factor(self.toughness_factor, lat, self.gauss_points, "toughness_factor")
            object.__setattr__(self, "toughness_factor", toughness)
        object.__setattr__(self, "platens", tuple(self.platens))
        check_platens(self.platens, lat.n_nodes, np.concatenate([self.fixed.dofs, loaded]))
        if not isinstance(self.gauges, Mapping):
            raise InputError(f"gauges must be a mapping of names to Gauge, got {type(self.gauges).__name__}")
        attach(self.gauges, lat.nodes)
        if self.model is LatticeModel.HOMOGENEOUS:
            self.homogeneous_material()

    def homogeneous_material(self) -> HomogeneousMaterial:
        """E = E_0 (1 + nu) and nu of ``model`` "homogeneous" (E_0 = normal_modulus, MPa);
        InputError if shear_modulus differs from normal_modulus or poissons_ratio is outside (-1, 0.5]."""
        from latticefrac.homogeneous import HomogeneousMaterial

        mat, nu = self.material, self.poissons_ratio
        if mat.shear_modulus != mat.normal_modulus:
            raise InputError(
                "model 'homogeneous' needs shear_modulus = normal_modulus (E_n = E_s = E_0), got "
                f"{mat.shear_modulus!r} and {mat.normal_modulus!r} MPa"
            )
        if isinstance(nu, bool):
            raise InputError(f"poissons_ratio must be a number, got {nu!r}")
        nu = HomogeneousMaterial(1.0, nu).poissons_ratio
        return HomogeneousMaterial(mat.normal_modulus * (1.0 + nu), nu)

    @property
    def load_factors(self) -> np.ndarray:
        """The factor (k,) each loaded dof moves by per unit imposed displacement: ``load_pattern``,
        or ones."""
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
    monotone iterations); gauges: the readings of ``FractureProblem.gauges`` (mm);
    control_value: what the run's steps control (``fracture.control``): the imposed
    displacement (mm), a gauge reading (mm) or the law's dissipated energy (N mm).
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
    gauges: dict[str, float] = field(default_factory=dict)
    control_value: float = float("nan")

    @property
    def energy_balance_error(self) -> float:
        """(external work - stored - dissipated) / external work."""
        return _balance(self.external_work, self.stored_energy, self.dissipated_energy)


def _balance(work: float, stored: float, dissipated: float) -> float:
    return 0.0 if work == 0 else (work - stored - dissipated) / work


@dataclass(frozen=True, eq=False)
class StepScalars:
    """The scalars of a StepResult (same names and units), without its (3n,) and (m, g)
    arrays: what the run loop keeps of every step (``fracture.execute``)."""

    step: int
    imposed_displacement: float
    load: float
    converged: bool
    iterations: int
    factorisations: int
    substeps: int
    cracked_gauss_points: int
    detached_particles: int
    floor_force: float
    external_work: float
    stored_energy: float
    dissipated_energy: float
    seconds: float
    solver: dict
    message: str
    gauges: dict[str, float]
    control_value: float

    @staticmethod
    def of(result: StepResult) -> StepScalars:
        """The scalars of ``result``."""
        return StepScalars(**{name: getattr(result, name) for name in StepScalars.__dataclass_fields__})

    @property
    def energy_balance_error(self) -> float:
        """(external work - stored - dissipated) / external work."""
        return _balance(self.external_work, self.stored_energy, self.dissipated_energy)


def floor_state(
    lattice: Lattice, ratio: np.ndarray, floor: float, held: np.ndarray, cache: dict[str, Any] | None = None
) -> tuple[np.ndarray, int]:
    """Which Gauss points (m, g) sit on the floor ratio ``floor`` (fully opened), and how many
    particles are detached: held only by floor springs, with the dofs ``held`` prescribed.
    ``cache``, a dict kept by the caller over a run, holds the last count and the elements it
    was counted for: the count (a rank analysis of the groups) is redone only when they change."""
    on_floor = ratio <= floor * (1 + 1e-12)
    active = ~on_floor.all(axis=1)
    if active.all():
        return on_floor, 0
    if cache is not None and "active" in cache and np.array_equal(cache["active"], active):
        return on_floor, int(cache["detached"])
    groups = underconstrained_groups(lattice.nodes, lattice.elements[active], held)
    detached = sum(len(members) for members, *_ in groups)
    if cache is not None:
        cache.update(active=active, detached=detached)
    return on_floor, detached


def local_strength(problem: FractureProblem, shape: tuple[int, ...]) -> np.ndarray:
    """f_n per element and Gauss point (m, g), MPa: the law's f_n times ``strength_factor``
    (per element (m,) or per Gauss point (m, g))."""
    sf = problem.strength_factor
    factor = 1.0 if sf is None else np.asarray(sf, float) if np.ndim(sf) == 2 else np.asarray(sf, float)[:, None]
    return np.broadcast_to(problem.law.tensile_strength * factor, shape).copy()


def local_toughness(problem: FractureProblem, shape: tuple[int, ...]) -> np.ndarray | None:
    """G_f per element and Gauss point (m, g), N/mm: the law's G_f times ``toughness_factor``;
    None without one (the law's own G_f everywhere)."""
    tf = problem.toughness_factor
    if tf is None:
        return None
    factor = np.asarray(tf, float) if np.ndim(tf) == 2 else np.asarray(tf, float)[:, None]
    return np.broadcast_to(problem.law.fracture_energy * factor, shape).copy()


def onset_openings(problem: FractureProblem, geometry: ElementGeometry) -> np.ndarray:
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


def check_element_size(problem: FractureProblem, geometry: ElementGeometry | None = None) -> str | None:
    """A warning naming the elements longer than the admissible length, or None."""
    if geometry is None:
        from latticefrac.elements import build_element_geometry

        geometry = build_element_geometry(problem.lattice, problem.gauss_points)
    limit = admissible_element_length(problem.law, problem.material)
    # a weaker element stores less at onset, a tougher one dissipates more: the admissible length
    # scales with G / f^2, so compare L (f / f_n)^2 / (G / G_f) against the limit, at the worst Gauss point
    shape = geometry.r1.shape
    sf, tf = problem.strength_factor, problem.toughness_factor
    strength = np.ones(shape) if sf is None else np.broadcast_to(np.asarray(sf).reshape(shape[0], -1), shape)
    toughness = np.ones(shape) if tf is None else np.broadcast_to(np.asarray(tf).reshape(shape[0], -1), shape)
    factor = (strength**2 / toughness).max(axis=1)
    too_long = np.flatnonzero(geometry.length * factor > limit)
    if len(too_long) == 0:
        return None
    return (
        f"{len(too_long)} elements are longer than the admissible length {limit:.4g} mm "
        f"(elastic energy at onset exceeds the softening energy: snap-back within the element): "
        f"elements {_show(too_long)}"
    )
