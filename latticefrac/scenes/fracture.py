"""The paper's fracture examples (Section 4.2), the OOFEM comparison run, and user meshes: each
builds its ``FractureProblem`` from its parameters (``scenes.params``) and runs it."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from latticefrac import fields, fracture, generate, selectors
from latticefrac.constraints import Supports, prescribe
from latticefrac.gauges import Gauge
from latticefrac.lattice import Lattice
from latticefrac.params import as_dict
from latticefrac.platens import Platen
from latticefrac.problem import ElasticMaterial
from latticefrac.scenes import SceneResult
from latticefrac.scenes.params import (  # noqa: F401 (re-exported: scenes.fracture.PanelParams etc.)
    DirectTensionParams,
    FractureMaterialParams,
    MeshParams,
    PanelParams,
    TensionParams,
    ThreePointBendingParams,
    check_selectors,
)

SCENE_KEEP_BYTES = 64 * 2**20
"""A scene's run keeps every step's arrays up to this many bytes (figures, tests), then only
the scalars (``fracture.execute``'s ``keep``): memory stays bounded over long runs."""


def _problem(
    p: TensionParams | PanelParams | MeshParams | ThreePointBendingParams,
    lattice: Lattice,
    fixed: Supports,
    loaded_dofs: np.ndarray,
    strength_factor: np.ndarray | None = None,
    material: ElasticMaterial | None = None,
    platens: Sequence[Platen] = (),
    gauges: Mapping[str, Gauge] | None = None,
    load_pattern: np.ndarray | None = None,
    **options: Any,
) -> fracture.FractureProblem:
    """The scene's FractureProblem: its material (``p.material()`` unless ``material`` is
    given), law, Gauss points and numerics, the uniform targets ``final_displacement / steps``
    (the scene's own fields), its platens and gauges, and ``options`` for ``SecantOptions``.
    strength_factor (m,): the scene's own (a weak layer), times the f_n field at the Gauss
    points (``drawn_fields``) when strength_cov > 0; the G_f factor from the same draw when
    toughness_cov > 0."""
    targets = fracture.uniform_targets(p.final_displacement, p.steps)
    drawn, toughness = drawn_fields(p, lattice)
    if drawn is not None:
        strength_factor = drawn if strength_factor is None else np.asarray(strength_factor, float)[:, None] * drawn
    return fracture.FractureProblem(
        lattice,
        p.material() if material is None else material,
        p.softening(),
        fixed,
        loaded_dofs,
        targets,
        p.gauss_points,
        load_pattern=load_pattern,
        strength_factor=strength_factor,
        toughness_factor=toughness,
        options=p.secant_options(**options),
        shear_coupling=p.shear_coupling,
        model=p.model,
        poissons_ratio=p.poissons_ratio,
        platens=tuple(platens),
        gauges=dict(gauges or {}),
    )


def drawn_fields(p: FractureMaterialParams, lattice: Lattice) -> tuple[np.ndarray | None, np.ndarray | None]:
    """The f_n and G_f factors (m, g) of the parameters' random field (``p.random_field`` with
    strength_cov and toughness_cov) at the Gauss points of the lattice's facets, from one draw of
    the standard Gaussian field (its correlation length the mean element length, mm, when
    correlation_length is 0); None for a cov of 0."""
    length = _mean_element_length(lattice)
    made = [p.random_field(length, cov) for cov in ("strength_cov", "toughness_cov")]
    first = next((f for f in made if f is not None), None)
    if first is None:
        return None, None
    xy = fields.gauss_point_coordinates(lattice, p.gauss_points)
    z = fields.standard_gaussian(first, xy.reshape(-1, 2))
    strength, toughness = (
        None if f is None else fields.to_marginal(z, f.cov, f.marginal).reshape(xy.shape[:2]) for f in made
    )
    return strength, toughness


def _mean_element_length(lattice: Lattice) -> float:
    ends = lattice.nodes[lattice.elements]
    return float(np.linalg.norm(ends[:, 1] - ends[:, 0], axis=1).mean()) if lattice.n_elements else 1.0


def field_summary(p: FractureMaterialParams, lattice: Lattice) -> dict[str, Any]:
    """The summary's ``field`` block: the f_n field's parameters (the correlation length used,
    mm, and the model's correlation at that lag) and the sample statistics of the field drawn
    at the Gauss points (mean, cov, min, max; drawn again: the same seed gives the same field; the
    field alone, not times the scene's own factor such as the bar's weak layer)."""
    strength, tough = drawn_fields(p, lattice)
    drawn = strength if strength is not None else tough
    field = p.random_field(_mean_element_length(lattice), "strength_cov" if strength is not None else "toughness_cov")
    if drawn is None or field is None:
        return {"strength_cov": 0.0, "toughness_cov": 0.0, "uniform": True}
    return {
        "strength_cov": p.strength_cov,
        "toughness_cov": p.toughness_cov,
        "toughness_sample": fields.field_statistics(tough) if tough is not None else None,
        "correlation_length": field.correlation_length,
        "correlation_length_from": "correlation_length" if p.correlation_length else "mean element length",
        "field_seed": field.seed,
        "marginal": field.marginal,
        "model": field.model,
        "model_correlation_at_length": float(field.correlation(field.correlation_length)),
        "gauss_points": int(drawn.size),
        "sample": fields.field_statistics(strength) if strength is not None else None,
        "library": "gstools.SRF (len_scale = correlation_length)",
    }


def run_scene_problem(
    p: FractureMaterialParams,
    problem: fracture.FractureProblem,
    scene: str,
    progress: Callable[[Any], None] | None,
    observers: Sequence[Any],
) -> tuple[Any, dict[str, Any], float]:
    """``fracture.execute`` as every fracture scene runs it: its solver, its control and the
    scene's memory budget; the observers get the scene name and parameters."""
    return fracture.execute(
        problem,
        p.solver,
        progress,
        observers,
        {"scene": scene, "parameters": as_dict(p)},
        SCENE_KEEP_BYTES,
        control=str(p.control),
        control_options=p.control_options(),
    )


def tension_problem(p: TensionParams) -> tuple[fracture.FractureProblem, int, np.ndarray]:
    """The bar of Figs. 14-15: square lattice, weakened layer at mid-height; returns (problem,
    rows, weak mask). Its gauge ``crack_opening`` reads the opening of the weak layer at mid-width
    (the relative displacement of the particles either side, mm): ``control=cmod`` runs on it."""
    nx = max(1, int(round(p.width / p.spacing)))
    ny = max(2, int(round(p.height / p.spacing)))
    lat = generate.square_lattice(p.width, p.height, nx, ny, thickness=p.thickness, extend_boundary=True)
    el = lat.nodes[lat.elements]
    vertical = np.abs(el[:, 0, 0] - el[:, 1, 0]) < 1e-9 * p.width
    y_mid = 0.5 * (el[:, 0, 1] + el[:, 1, 1])
    row = p.height / ny
    layer = (ny // 2 + 0.5) * row
    weak = vertical & (np.abs(y_mid - layer) < 1e-6 * p.height)
    bottom, top = lat.node_set("bottom"), lat.node_set("top")
    fixed = prescribe(bottom, 1).merged(prescribe(bottom[:1], 0))
    x_mid = (nx // 2) * p.width / nx
    gauge = Gauge(np.array([x_mid, layer - 0.5 * row]), np.array([x_mid, layer + 0.5 * row]), np.array([0.0, 1.0]))
    problem = _problem(
        p,
        lat,
        fixed,
        3 * top + 1,
        strength_factor=np.where(weak, p.weak_factor, 1.0),
        gauges={"crack_opening": gauge},
    )
    return problem, ny, weak


ONSET_ROUND_OFF = 1e-9
"""Relative distance from the onset opening w0 within which ``tension_analytic`` reads an opening
as w0 itself: a run stepped exactly to onset reads w0 to round-off, on either side of it."""


def tension_analytic(
    p: TensionParams, ny: int, opening: np.ndarray, load: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """The bar with one cracking layer and an elastic remainder at weak-layer openings
    ``opening`` (mm): (imposed displacement, mm; load, N). The layer carries sigma = E_n w / L up
    to its onset w0, then law(w); imposed = (ny - 1) sigma L / E_n + w. Parametrised by the
    opening, the curve holds through snap-back (the imposed displacement falling as w grows
    beyond the peak, when the bar is longer than about G_f E_n / f_n^2).

    With the paper's total-opening laws the traction drops at w0, from f_n to law(w0): there the
    curve is the segment of tractions between them at w = w0. An opening within
    ``ONSET_ROUND_OFF`` of w0 takes the point of that segment nearest to the run's ``load`` (N,
    like ``opening``; None: the uncracked end, f_n)."""
    law = p.softening()
    length = p.height / ny
    f = p.tensile_strength * p.weak_factor
    w0 = f * length / p.normal_modulus
    section = (p.width + p.width / max(1, int(round(p.width / p.spacing)))) * p.thickness  # extended facets
    w = np.maximum(np.asarray(opening, float), 0.0)
    sigma = np.where(w <= w0, p.normal_modulus * w / length, law.envelope(np.maximum(w, w0), w0, f))
    at_onset = np.abs(w - w0) <= ONSET_ROUND_OFF * w0
    drop = float(law.envelope(w0, w0, f))
    ran = np.full(w.shape, f) if load is None else np.asarray(load, float) / section
    sigma = np.where(at_onset, np.clip(ran, min(drop, f), max(drop, f)), sigma)
    w = np.where(at_onset, w0, w)
    return (ny - 1) * sigma * length / p.normal_modulus + w, sigma * section


def run_tension(
    p: TensionParams, progress: Callable[[Any], None] | None = None, observers: Sequence[Any] = ()
) -> SceneResult:
    """Figs. 14-15: the bar against the analytic one-layer curve, with the dissipated energy."""
    problem, ny, weak = tension_problem(p)
    steps, stats, wall = run_scene_problem(p, problem, "tension-fracture", progress, observers)
    loads = np.array([s.load for s in steps])
    imposed = np.array([s.imposed_displacement for s in steps])
    openings = np.array([s.gauges["crack_opening"] for s in steps])
    analytic_imposed, analytic = tension_analytic(p, ny, openings, loads)
    peak_imposed = p.tensile_strength * p.weak_factor * p.height / p.normal_modulus
    law = problem.law
    f = p.tensile_strength * p.weak_factor
    w0 = f * (p.height / ny) / p.normal_modulus
    facets = problem.lattice.facets[weak]
    crack_area = float(np.linalg.norm(facets[:, 1] - facets[:, 0], axis=1).sum() * p.thickness)
    snap_back_length = p.fracture_energy * p.normal_modulus / p.tensile_strength**2
    extra = {
        "analytic_load": analytic.tolist(),
        "analytic_displacement": analytic_imposed.tolist(),
        "max_load_error_vs_analytic": float(np.abs(loads - analytic).max() / max(analytic.max(), 1e-300)),
        "max_displacement_error_vs_analytic": float(np.abs(imposed - analytic_imposed).max() / peak_imposed),
        "crack_area": crack_area,
        "fracture_energy_times_area": p.fracture_energy * crack_area,
        "law_separation_work_times_area": float(law.separation_work(w0, f)) * crack_area,
        "snap_back_length": snap_back_length,
        "field": field_summary(p, problem.lattice),
    }
    return SceneResult(
        fracture.summarize(problem, steps, wall, _solver_stats(stats, p.solver), extra),
        {"steps": steps, "last": steps.last, "problem": problem},
    )


def _solver_stats(stats: dict[str, Any], requested: object) -> dict[str, Any]:
    return {"requested": requested, **stats}


# ------------------------------------------------------------- double-edge-notched, Figs 16-18
def panel_problem(p: PanelParams) -> fracture.FractureProblem:
    """The double-edge-notched (or unnotched direct-tension) Voronoi panel of Figs. 16-18."""
    domain = (
        generate.double_edge_notched(p.width, p.height, p.notch_depth, p.notch_width)
        if p.notch_depth > 0
        else generate.rectangle(p.width, p.height)
    )
    lat = generate.voronoi_lattice(domain, p.min_distance, seed=p.seed, thickness=p.thickness)
    bottom, top = lat.node_set("bottom"), lat.node_set("top")
    fixed = prescribe(bottom, 0).merged(prescribe(bottom, 1))
    if p.top_platen:
        fixed = fixed.merged(prescribe(top, 0))
    return _problem(p, lat, fixed, 3 * top + 1, stop_fraction=p.stop_fraction)


def cracks_at_notches(problem: fracture.FractureProblem, step: fracture.StepResult, p: PanelParams) -> dict[str, int]:
    """Cracked Gauss points within 3 min_distance of each notch tip."""
    if p.notch_depth <= 0:
        return {}
    lat = problem.lattice
    centre = 0.5 * (lat.facets[:, 0] + lat.facets[:, 1])
    cracked = (step.damage > 0).any(axis=1)
    out = {}
    for name, tip in (("left", (p.notch_depth, 0.5 * p.height)), ("right", (p.width - p.notch_depth, 0.5 * p.height))):
        near = np.linalg.norm(centre - np.array(tip), axis=1) < 3 * p.min_distance
        out[name] = int((cracked & near).sum())
    return out


def run_panel(
    p: PanelParams, progress: Callable[[Any], None] | None = None, observers: Sequence[Any] = ()
) -> SceneResult:
    """Figs. 16-18 (and the OOFEM direct-tension run): peak, energies, cracks at the notch tips."""
    problem = panel_problem(p)
    name = "direct-tension" if isinstance(p, DirectTensionParams) else "double-edge-notched"
    steps, stats, wall = run_scene_problem(p, problem, name, progress, observers)
    last = steps.last
    extra = {
        "cracked_elements_near_notch_tips": cracks_at_notches(problem, last, p) if last else {},
        "field": field_summary(p, problem.lattice),
    }
    return SceneResult(
        fracture.summarize(problem, steps, wall, _solver_stats(stats, p.solver), extra),
        {"steps": steps, "last": last, "problem": problem},
    )


# ------------------------------------------------------------------- user meshes (gmsh .msh)
def mesh_problem(p: MeshParams) -> fracture.FractureProblem:
    """A user's mesh: its dual cells, one named node set held, another pulled."""
    lat = generate.mesh_dual_lattice(p.mesh, thickness=p.thickness, extend_boundary=p.extend_boundary)
    lat = selectors.with_selections(lat, check_selectors(p.selectors))
    fixed_nodes, loaded_nodes = lat.node_set(p.fixed), lat.node_set(p.loaded)
    axis = 1 if p.direction == "y" else 0
    fixed = prescribe(fixed_nodes, 0).merged(prescribe(fixed_nodes, 1))
    if p.hold_loaded_sideways:
        fixed = fixed.merged(prescribe(loaded_nodes, 1 - axis))
    return _problem(p, lat, fixed, 3 * loaded_nodes + axis)


def run_mesh(
    p: MeshParams, progress: Callable[[Any], None] | None = None, observers: Sequence[Any] = ()
) -> SceneResult:
    """Your mesh pulled apart between two named node sets."""
    problem = mesh_problem(p)
    steps, stats, wall = run_scene_problem(p, problem, "mesh-fracture", progress, observers)
    return SceneResult(
        fracture.summarize(
            problem, steps, wall, _solver_stats(stats, p.solver), {"field": field_summary(p, problem.lattice)}
        ),
        {"steps": steps, "last": steps.last, "problem": problem},
    )
