"""The parameters of every built-in scene, as frozen dataclasses (units in each help text).

Kept apart from the scenes' run code so that listing scenes, ``--help`` and parameter errors
import nothing heavy: this module needs only ``params``, ``vocabulary`` and ``softening`` names.
Every float is checked finite and every named option parsed by ``params.Params``.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from latticefrac.errors import InputError
from latticefrac.params import Params, check_positive, check_range, param
from latticefrac.vocabulary import GAUSS_POINTS, ControlMode, LatticeModel, OpeningMeasure, ShearCoupling, SolverKind

if TYPE_CHECKING:
    from latticefrac.fields import RandomField
    from latticefrac.fracture.options import SecantOptions
    from latticefrac.problem import ElasticMaterial
    from latticefrac.softening import SofteningLaw

ARRANGEMENTS = ("square", "triangular")
LAW_NAMES = ("exponential", "linear", "bilinear", "fib2010")  # softening.LAWS (tests/test_softening.py)
FIELD_MARGINALS = ("lognormal", "gaussian", "weibull")  # fields.MARGINALS (tests/test_fields.py)
FIELD_MODELS = ("gaussian", "exponential", "matern")  # fields.MODELS (tests/test_fields.py)
FIELD_PARAMETERS = ("correlation_length", "field_seed", "field_marginal", "field_model")
"""The parameters of the random field besides strength_cov and toughness_cov: refused away from
their defaults when both are 0 (they would be ignored silently)."""


def check_selectors(text: str) -> dict[str, Any]:
    """The selector tables of a ``selectors`` parameter (JSON text, "" for none): a mapping of
    names to tables (``latticefrac.selectors.select`` checks their contents on the lattice)."""
    if not text:
        return {}
    try:
        tables = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(f"parameter 'selectors' is not JSON ({exc}): {text!r}") from None
    if not isinstance(tables, dict) or not all(isinstance(v, dict) for v in tables.values()):
        raise InputError(
            f"parameter 'selectors' must map names to tables such as {{\"nearest\": [x, y]}}, got {text!r}"
        )
    return tables


def _check_moduli(p: Any) -> None:
    """E_n > 0 and E_s >= 0 (MPa): what ``problem.ElasticMaterial`` asks, checked without importing it."""
    check_positive(p, "normal_modulus")
    check_range(p, "shear_modulus", low=0.0)


# ---------------------------------------------------------------------------- elastic scenes
@dataclass(frozen=True)
class Table1Params(Params):
    """Table 1 / Fig. 8: zero eigenvalues of the Fig. 7 models per Gauss order."""

    gauss_points: tuple[int, ...] = param((1, 2), "Gauss points per facet to compare", choices=GAUSS_POINTS)
    normal_modulus: float = param(1.0, "E_n, MPa")
    shear_modulus: float = param(1.0, "E_s, MPa")

    def __post_init__(self) -> None:
        super().__post_init__()
        _check_moduli(self)


@dataclass(frozen=True)
class UniaxialParams(Params):
    """Figs. 9-11: a square specimen stretched uniaxially."""

    width: float = param(10.0, "specimen width, mm")
    height: float = param(10.0, "specimen height, mm")
    divisions: int = param(10, "element divisions along the width")
    arrangements: tuple[str, ...] = param(ARRANGEMENTS, "square and/or triangular", choices=ARRANGEMENTS)
    normal_modulus: float = param(1.0, "E_n, MPa")
    shear_modulus: float = param(1.0, "E_s, MPa")
    gauss_points: int = param(2, "Gauss points per facet", choices=GAUSS_POINTS)
    strain: float = param(1.0, "imposed vertical strain (the paper's unit strain; the problem is linear)")
    solver: SolverKind = param(SolverKind.AUTO, "linear solver")

    def __post_init__(self) -> None:
        super().__post_init__()
        check_positive(self, "width", "height", "divisions", "strain")
        _check_moduli(self)

    def estimated_particles(self) -> float:
        """About how many particles the largest model has."""
        return (self.divisions + 1) * (self.divisions * self.height / self.width + 1) * 1.2


@dataclass(frozen=True)
class BeamParams(Params):
    """Figs. 12-13: a 1:5 cantilever at several resolutions."""

    depth: float = param(10.0, "beam depth D, mm (length is 5 D)")
    depth_divisions: tuple[int, ...] = param((4, 8, 16, 32, 64), "element divisions over the depth, one model each")
    arrangements: tuple[str, ...] = param(ARRANGEMENTS, "square and/or triangular", choices=ARRANGEMENTS)
    normal_modulus: float = param(1.0, "E_n, MPa")
    shear_modulus: float = param(1.0, "E_s, MPa")
    gauss_points: int = param(2, "Gauss points per facet", choices=GAUSS_POINTS)
    load: float = param(1.0, "tip load P, N")
    extend_boundary: bool = param(False, "extend boundary facets (Fig. 11)")
    solver: SolverKind = param(SolverKind.AUTO, "linear solver")

    def __post_init__(self) -> None:
        super().__post_init__()
        check_positive(self, "depth", "depth_divisions", "load")
        _check_moduli(self)

    def estimated_particles(self) -> float:
        """About how many particles the largest model has."""
        n = max(self.depth_divisions)
        return (n + 1) * (5 * n + 1) * 1.2


# --------------------------------------------------------------------------- fracture scenes
@dataclass(frozen=True)
class FractureMaterialParams(Params):
    """Material, softening law and numerics shared by the fracture scenes.

    With model "homogeneous", normal_modulus is Young's modulus E of the material (the model
    reproduces E and poissons_ratio without calibration: ``homogeneous.identify``) and the
    springs get E_n = E_s = E / (1 + nu); shear_modulus is not used.
    """

    model: LatticeModel = param(
        LatticeModel.SPRINGS,
        "springs: the paper's (nu from E_s < E_n); homogeneous: E_n = E_s plus auxiliary stresses (any nu)",
    )
    normal_modulus: float = param(25000.0, "E_n, MPa (model=homogeneous: Young's modulus E)")
    shear_modulus: float = param(20000.0, "E_s, MPa (not used by model=homogeneous)")
    poissons_ratio: float = param(0.2, "nu of model=homogeneous (plane stress, -1 < nu <= 0.5); springs: not used")
    tensile_strength: float = param(1.0, "f_n, MPa")
    fracture_energy: float = param(0.003, "G_f, N/mm")
    law: str = param("exponential", "softening law", choices=LAW_NAMES)
    opening: OpeningMeasure = param(OpeningMeasure.TOTAL, "w of the law: total jump (paper) or from-onset")
    shear_coupling: ShearCoupling = param(
        ShearCoupling.PAPER,
        "paper: shear softens with the normal opening; coupled: one effective opening, G_f bounds both",
    )
    gauss_points: int = param(2, "Gauss points per facet", choices=GAUSS_POINTS)
    thickness: float = param(1.0, "out-of-plane thickness, mm")
    solver: SolverKind = param(SolverKind.AUTO, "linear solver")
    residual_tolerance: float = param(1e-3, "secant iteration: out-of-balance force / force at the prescribed dofs")
    reuse_factor: bool = param(True, "secant iterations go on with the last factorisation while it converges fast")
    relaxation: float = param(
        0.5, "secant iteration: under-relaxation of the trial openings once an attempt oscillates, (0, 1]; 1: never"
    )
    control: ControlMode = param(
        ControlMode.DISPLACEMENT,
        "displacement (secant iterations), cmod (a gauge's reading), dissipation (arc length on the dissipated "
        "energy) or events (event-by-event); all but displacement follow snap-back",
    )
    teeth: int = param(100, "control=events: saw-tooth teeth per Gauss point (more: closer to the law, more events)")
    cmod_final: float = param(0.0, "control=cmod: the gauge's reading at the last step, mm (0: final_displacement)")
    control_gauge: str = param("", "control=cmod: the gauge that controls (empty: the only gauge, or 'cmod')")
    dissipation_increment: float = param(
        0.0, "control=dissipation: law's dissipated energy per step, N mm (0: G_f x thickness x narrow side / steps)"
    )
    max_steps: int = param(0, "control=dissipation: the most steps (0: 10 x steps)")
    strength_cov: float = param(
        0.0, "coefficient of variation of a random field of f_n at the Gauss points (0: uniform strength)"
    )
    correlation_length: float = param(
        0.0, "correlation length of the f_n field, mm (GSTools len_scale; 0: the lattice's mean element length)"
    )
    toughness_cov: float = param(
        0.0, "coefficient of variation of G_f at the Gauss points, from the f_n field's own draw (0: uniform G_f)"
    )
    field_seed: int = param(1, "random seed of the f_n field")
    field_marginal: str = param("lognormal", "distribution of the f_n factor (mean 1)", choices=FIELD_MARGINALS)
    field_model: str = param("gaussian", "covariance model of the f_n field (GSTools)", choices=FIELD_MODELS)

    def __post_init__(self) -> None:
        super().__post_init__()
        check_positive(self, "tensile_strength", "fracture_energy", "thickness", "teeth")
        check_range(self, "dissipation_increment", low=0.0)
        check_range(self, "max_steps", low=0)
        check_range(self, "strength_cov", low=0.0)
        check_range(self, "toughness_cov", low=0.0)
        check_range(self, "correlation_length", low=0.0)
        check_range(self, "field_seed", low=0)
        self._check_field()
        _check_moduli(self)
        if not -1.0 < self.poissons_ratio <= 0.5:
            raise InputError(f"parameter 'poissons_ratio' must be in (-1, 0.5], got {self.poissons_ratio!r}")
        self.secant_options()
        self.control_options()

    def _check_field(self) -> None:
        """The field parameters used only with strength_cov or toughness_cov > 0, and the cov the marginal allows."""
        if self.strength_cov == 0 and self.toughness_cov == 0:
            defaults = {f.name: f.default for f in dataclasses.fields(FractureMaterialParams)}
            for name in FIELD_PARAMETERS:
                if getattr(self, name) != defaults[name]:
                    raise InputError(
                        f"parameter {name!r} applies to a random field only, but strength_cov and toughness_cov are 0"
                    )
            return
        for name in ("strength_cov", "toughness_cov"):
            try:
                self.random_field(1.0, name)
            except InputError as exc:
                raise InputError(f"parameter {name!r} (field_marginal={self.field_marginal}): {exc}") from None

    def random_field(self, mean_element_length: float, cov: str = "strength_cov") -> RandomField | None:
        """The field (``fields.RandomField``) of these parameters with the coefficient of variation
        ``cov`` ("strength_cov": f_n; "toughness_cov": G_f, the same seed, model and length, so the
        same underlying Gaussian draw: fully correlated with f_n), its correlation length
        ``mean_element_length`` (mm) when correlation_length is 0; None when that cov is 0."""
        value = getattr(self, cov)
        if value == 0:
            return None
        from latticefrac.fields import RandomField

        length = self.correlation_length or mean_element_length
        return RandomField(value, length, self.field_seed, self.field_marginal, self.field_model)

    def control_options(self) -> dict[str, Any]:
        """The options of ``control`` for ``fracture.execute`` (``fracture.driver.CONTROL_OPTIONS``);
        InputError for a control parameter set away from its default under a control that does not
        use it (it would be ignored silently)."""
        mode = self.control
        options: dict[str, Any] = {}
        if mode is ControlMode.EVENTS:
            options = {"teeth": self.teeth}
        elif mode is ControlMode.CMOD:
            final = self.cmod_final or getattr(self, "final_displacement", 0.0) or None
            options = {"final": final, "gauge": self.control_gauge or None}
        elif mode is ControlMode.DISSIPATION:
            options = {"increment": self.dissipation_increment or None, "max_steps": self.max_steps or None}
        used = {
            ControlMode.EVENTS: ("teeth",),
            ControlMode.CMOD: ("cmod_final", "control_gauge"),
            ControlMode.DISSIPATION: ("dissipation_increment", "max_steps"),
        }
        defaults = {f.name: f.default for f in dataclasses.fields(FractureMaterialParams)}
        for other, names in used.items():
            for name in names:
                if other is not mode and getattr(self, name) != defaults[name]:
                    raise InputError(
                        f"parameter {name!r} applies to control={other.value} only, but control is {mode.value!r}"
                    )
        if mode is ControlMode.EVENTS and self.relaxation != defaults["relaxation"]:
            raise InputError(
                "parameter 'relaxation' applies to the secant iteration (control=displacement, cmod or "
                "dissipation) only, but control is 'events'"
            )
        return options

    def secant_options(self, **more: Any) -> SecantOptions:
        """The secant iteration's options (``fracture.SecantOptions``) from these parameters."""
        from latticefrac.fracture.options import SecantOptions

        return SecantOptions(
            residual_tolerance=self.residual_tolerance,
            reuse_factor=self.reuse_factor,
            relaxation=self.relaxation,
            **more,
        )

    def material(self) -> ElasticMaterial:
        """The springs' E_n and E_s as a ``problem.ElasticMaterial``: E_n = E_s = E / (1 + nu)
        with model "homogeneous"."""
        from latticefrac.problem import ElasticMaterial

        if self.model is LatticeModel.HOMOGENEOUS:
            e0 = self.normal_modulus / (1.0 + self.poissons_ratio)
            return ElasticMaterial(e0, e0)
        return ElasticMaterial(self.normal_modulus, self.shear_modulus)

    def softening(self) -> SofteningLaw:
        """The softening law of the facets (``softening.make_law``)."""
        from latticefrac.softening import make_law

        return make_law(self.law, self.tensile_strength, self.fracture_energy, self.opening)


@dataclass(frozen=True)
class TensionParams(FractureMaterialParams):
    """Figs. 14-15: a bar in tension with a weakened layer at mid-height."""

    width: float = param(10.0, "bar width, mm")
    height: float = param(20.0, "bar height, mm (snap-back beyond G_f E_n / f_n^2)")
    spacing: float = param(1.0, "particle spacing, mm (square lattice, boundary facets extended)")
    weak_factor: float = param(0.95, "strength factor of the layer of vertical elements at mid-height")
    final_displacement: float = param(0.02, "imposed displacement at the last step, mm")
    steps: int = param(400, "uniform load steps")

    def __post_init__(self) -> None:
        super().__post_init__()
        check_positive(self, "width", "height", "spacing", "weak_factor", "final_displacement", "steps")
        check_range(self, "weak_factor", high=1.0)

    def estimated_particles(self) -> float:
        """Particles of the square lattice."""
        return (round(self.width / self.spacing) + 1) * (round(self.height / self.spacing) + 1)


@dataclass(frozen=True)
class PanelParams(FractureMaterialParams):
    """Figs. 16-18: a double-edge-notched panel pulled at the top."""

    width: float = param(100.0, "panel width, mm")
    height: float = param(100.0, "panel height, mm")
    notch_depth: float = param(10.0, "depth of each edge notch, mm (0: no notch)")
    notch_width: float = param(2.0, "opening of each notch, mm")
    min_distance: float = param(2.0, "minimum distance of the Voronoi nodes, mm")
    seed: int = param(1, "random seed of the particle arrangement")
    final_displacement: float = param(0.02, "imposed displacement of the top edge at the last step, mm")
    steps: int = param(200, "uniform load steps")
    top_platen: bool = param(True, "hold the top edge horizontally as well (a rigid platen)")
    stop_fraction: float = param(0.0, "stop when the load falls below this fraction of the peak (0: never)")

    def __post_init__(self) -> None:
        super().__post_init__()
        check_positive(self, "width", "height", "min_distance", "final_displacement", "steps")
        check_range(self, "notch_depth", low=0.0)
        if self.notch_depth > 0:
            check_positive(self, "notch_width")
            if 2 * self.notch_depth >= self.width:
                raise InputError(
                    f"parameter 'notch_depth' must be below half the width ({0.5 * self.width:g} mm), "
                    f"got {self.notch_depth!r}"
                )
            if self.notch_width >= self.height:
                raise InputError(
                    f"parameter 'notch_width' must be below the height ({self.height:g} mm), got {self.notch_width!r}"
                )
        check_range(self, "stop_fraction", 0.0, 1.0)

    def estimated_particles(self) -> float:
        """Voronoi nodes at minimum distance d fill about 0.6 / d^2 per mm^2 (measured on
        rectangles with ``generate.voronoi_lattice``)."""
        return 0.6 * self.width * self.height / self.min_distance**2


@dataclass(frozen=True)
class DirectTensionParams(PanelParams):
    """The 100 mm direct-tension run of the OOFEM comparison (benchmarks/bench_oofem.py)."""

    notch_depth: float = param(0.0, "no notch")
    min_distance: float = param(2.0, "node spacing, mm")
    normal_modulus: float = param(30000.0, "E_n, MPa")
    shear_modulus: float = param(9000.0, "E_s, MPa")
    tensile_strength: float = param(3.0, "f_t, MPa")
    fracture_energy: float = param(0.0495, "G_f, N/mm")
    final_displacement: float = param(0.1, "mm")
    steps: int = param(100, "uniform load steps")


@dataclass(frozen=True)
class MeshParams(FractureMaterialParams):
    """Your mesh's dual cells pulled apart between two named node sets."""

    mesh: str = param("", "path of a triangle/quad mesh meshio reads (gmsh .msh); particles are its dual cells")
    fixed: str = param("bottom", "node set held (gmsh physical line name, or bottom/top/left/right)")
    loaded: str = param("top", "node set moved by the imposed displacement")
    direction: str = param("y", "direction of the imposed displacement", choices=("x", "y"))
    hold_loaded_sideways: bool = param(True, "hold the loaded set in the other direction as well")
    final_displacement: float = param(0.01, "imposed displacement at the last step, mm")
    steps: int = param(100, "uniform load steps")
    extend_boundary: bool = param(False, "extend boundary facets (Fig. 11)")
    selectors: str = param(
        "",
        "node sets picked by geometry, as JSON {name: {nearest|box|circle|segment: [...]}} "
        "(a TOML scene's [selectors.NAME] tables); fixed and loaded may name them",
    )

    def __post_init__(self) -> None:
        check_selectors(self.selectors)
        if not self.mesh:
            raise InputError("parameter 'mesh' is required: the path of a .msh (or any mesh meshio reads)")
        super().__post_init__()
        check_positive(self, "final_displacement", "steps")


@dataclass(frozen=True)
class ThreePointBendingParams(FractureMaterialParams):
    """Gregoire, Rojas-Solano, Pijaudier-Cabot 2013 (IJNAMG 37:1434): the notched D = 50 mm beam in
    three-point bending, supports and load as 5 mm platens, CMOD across the notch mouth. With
    ``calibrate`` (default) the facet parameters come from ``latticefrac.calibrate`` for the
    concrete's E, nu, f_t and G_F at the beam's spacing, law, shear coupling and model (cached
    after the first run); without it f_n = f_t, G_f = G_F, and E_n, E_s give the beam's arrangement
    Young's modulus E with E_s / E_n = shear_ratio (about nu = 0.2)."""

    length: float = param(175.0, "beam length, mm")
    span: float = param(125.0, "distance between the supports, mm")
    depth: float = param(50.0, "beam depth D, mm")
    thickness: float = param(50.0, "out-of-plane thickness, mm")
    notch_depth: float = param(25.0, "depth of the central notch from the bottom, mm")
    notch_width: float = param(2.0, "width of the notch, mm (not given by the paper; the CMOD gauge spans it)")
    plate_width: float = param(5.0, "width of the support and loading plates (platens), mm")
    youngs_modulus: float = param(37000.0, "Young's modulus E of the concrete, MPa")
    shear_ratio: float = param(0.4, "E_s / E_n (0.4 gives nu of about 0.2 on Voronoi arrangements)")
    identify_moduli: bool = param(
        True, "E_n from a uniaxial test of the beam's arrangement (else normal/shear_modulus)"
    )
    tensile_strength: float = param(3.9, "f_t of the concrete, MPa (f_n itself without calibrate)")
    fracture_energy: float = param(0.1432, "G_F of the concrete, N/mm (G_f itself without calibrate)")
    calibrate: bool = param(True, "facet parameters from latticefrac.calibrate for E, nu, f_t, G_F (cached)")
    min_distance: float = param(1.5, "minimum distance of the Voronoi nodes, mm (about 2600 particles)")
    seed: int = param(1, "random seed of the particle arrangement")
    final_displacement: float = param(0.16, "downward displacement of the loading plate at the last step, mm")
    steps: int = param(100, "uniform load steps")
    stop_fraction: float = param(0.0, "stop when the load falls below this fraction of the peak (0: never)")
    crack_threshold: float = param(0.5, "damage from which a facet counts as an open crack (crack_path)")

    def __post_init__(self) -> None:
        super().__post_init__()
        check_positive(self, "length", "span", "depth", "notch_width", "plate_width", "youngs_modulus", "shear_ratio")
        check_positive(self, "min_distance", "final_displacement", "steps")
        check_range(self, "notch_depth", low=0.0)
        check_range(self, "stop_fraction", 0.0, 1.0)
        check_range(self, "crack_threshold", 0.0, 1.0)
        if self.span + self.plate_width >= self.length:
            raise InputError(f"parameter 'span' must leave room for the plates within the length, got {self.span!r}")
        if not 0 < self.notch_depth < self.depth:
            raise InputError(f"parameter 'notch_depth' must lie between 0 and the depth, got {self.notch_depth!r}")

    def estimated_particles(self) -> float:
        """Voronoi nodes at minimum distance d fill about 0.6 / d^2 per mm^2."""
        return 0.6 * self.length * self.depth / self.min_distance**2
