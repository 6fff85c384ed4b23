"""Laboratory tests: the notched three-point bending beam of Gregoire, Rojas-Solano and
Pijaudier-Cabot 2013 (IJNAMG 37:1434, the D = 50 mm beam), with its supports and loading plate
as platens, a CMOD gauge, and the measured load-CMOD envelope to compare with.

Units: mm, N, MPa. The beam spans x in [0, length], y in [0, depth]; the notch rises from the
bottom at mid-length; supports at mid-length -/+ span / 2 on the bottom, the load at the top.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from importlib import resources
from typing import Any

import numpy as np

from latticefrac import fracture, generate, selectors
from latticefrac.errors import InputError
from latticefrac.gauges import Gauge
from latticefrac.identify import identify_elastic_constants
from latticefrac.lattice import Lattice
from latticefrac.platens import Platen, platen_at
from latticefrac.problem import ElasticMaterial
from latticefrac.scenes import SceneResult
from latticefrac.scenes.fracture import _problem, _solver_stats, field_summary, run_scene_problem
from latticefrac.scenes.params import ThreePointBendingParams

EXPERIMENT = "gregoire2013_d50_load_cmod.csv"
EXPERIMENT_SOURCE = (
    "Gregoire, Rojas-Solano, Pijaudier-Cabot 2013, IJNAMG 37:1434, D = 50 mm beam: measured load-CMOD envelope "
    "as published in github.com/mark-hobbs/pypd examples/data/half_notched_beam.csv"
)
BAND_CMOD = 0.2  # mm: fraction_in_band is measured up to this CMOD


def notched_beam(p: ThreePointBendingParams) -> generate.Domain:
    """The beam outline with its central notch (width ``notch_width``, depth ``notch_depth``)."""
    x0, x1 = 0.5 * (p.length - p.notch_width), 0.5 * (p.length + p.notch_width)
    return generate.Domain(
        np.array(
            [
                [0, 0],
                [x0, 0],
                [x0, p.notch_depth],
                [x1, p.notch_depth],
                [x1, 0],
                [p.length, 0],
                [p.length, p.depth],
                [0, p.depth],
            ],
            dtype=float,
        )
    )


def identified_material(p: ThreePointBendingParams) -> tuple[ElasticMaterial, dict[str, Any]]:
    """E_n and E_s = shear_ratio E_n such that the unnotched beam's arrangement (same spacing and
    seed) has Young's modulus ``youngs_modulus`` in a uniaxial test along x (E is linear in E_n
    at a fixed ratio). Also what the identification measured."""
    lat = generate.voronoi_lattice(
        generate.rectangle(p.length, p.depth), p.min_distance, seed=p.seed, thickness=p.thickness
    )
    trial = ElasticMaterial(1.0, p.shear_ratio)
    constants = identify_elastic_constants(lat, trial, p.gauss_points, direction="x", solver=p.solver)
    e_n = p.youngs_modulus / constants.youngs_modulus
    info = {
        "normal_modulus": e_n,
        "shear_modulus": p.shear_ratio * e_n,
        "youngs_modulus": p.youngs_modulus,
        "poissons_ratio_of_arrangement": constants.poissons_ratio,
        "how": "identify_elastic_constants on the unnotched beam's arrangement, E_s / E_n = shear_ratio",
    }
    return ElasticMaterial(e_n, p.shear_ratio * e_n), info


def calibrated(p: ThreePointBendingParams) -> tuple[ThreePointBendingParams, dict[str, Any]]:
    """``p`` with the facet parameters of ``calibrate.calibrate_material`` for its concrete
    (youngs_modulus, poissons_ratio, tensile_strength, fracture_energy) at its min_distance, law,
    shear coupling and model; and what was used."""
    from latticefrac.calibrate import calibrate_material

    model = str(p.model)
    found = calibrate_material(
        p.youngs_modulus,
        p.poissons_ratio,
        p.tensile_strength,
        p.fracture_energy,
        p.min_distance,
        law=p.law,
        model=model,
        scene_options={"shear_coupling": str(p.shear_coupling)},
    )
    source = found.pop("source")
    facet = {k: v for k, v in found.items() if k != "model"}
    info = {**facet, "calibration": f"latticefrac.calibrate ({source})", "youngs_modulus": p.youngs_modulus}
    return dataclasses.replace(p, **facet), info


def _plate(lat: Lattice, centre: tuple[float, float], width: float, rotation_free: bool) -> Platen:
    """A platen over the boundary particles on the segment of ``width`` centred at ``centre`` on
    the edge (the one nearest the centre if the lattice is too coarse to have any there)."""
    x, y = centre
    try:
        ids = selectors.along_segment(lat, (x - 0.5 * width, y, x + 0.5 * width, y))
    except InputError:
        ids = selectors.nearest(lat, centre)
    return platen_at(lat.nodes, ids, centre, rotation_free)


def bending_problem(p: ThreePointBendingParams) -> tuple[fracture.FractureProblem, dict[str, Any]]:
    """The beam, its two supports (free to rotate; the left one also held horizontally) and its
    loading plate as platens, the load plate's master moved down, and the ``cmod`` gauge across
    the notch mouth (``notch_width`` apart). Returns (problem, material info)."""
    lat = generate.voronoi_lattice(notched_beam(p), p.min_distance, seed=p.seed, thickness=p.thickness)
    mid = 0.5 * p.length
    left = _plate(lat, (mid - 0.5 * p.span, 0.0), p.plate_width, True)
    right = _plate(lat, (mid + 0.5 * p.span, 0.0), p.plate_width, True)
    load = _plate(lat, (mid, p.depth), p.plate_width, True)
    for name, plate in (("support_left", left), ("support_right", right), ("load_plate", load)):
        lat = lat.with_node_set(name, np.append(plate.nodes, plate.master))
    fixed = left.supports(u=0.0, v=0.0).merged(right.supports(v=0.0))
    half = 0.5 * p.notch_width
    cmod = Gauge(np.array([mid - half, 0.0]), np.array([mid + half, 0.0]), np.array([1.0, 0.0]))
    if p.calibrate:
        p, info = calibrated(p)
        material = p.material()
    elif p.identify_moduli:
        material, info = identified_material(p)
    else:
        material, info = p.material(), {"normal_modulus": p.normal_modulus, "shear_modulus": p.shear_modulus}
    problem = _problem(
        p,
        lat,
        fixed,
        np.array([load.dof(1)]),
        material=material,
        platens=(left, right, load),
        gauges={"cmod": cmod},
        load_pattern=np.array([-1.0]),
        stop_fraction=p.stop_fraction,
    )
    return problem, info


def experiment_band() -> np.ndarray:
    """The measured envelope (k, 3): CMOD (mm), least and largest load (N), sorted by CMOD."""
    text = resources.files("latticefrac").joinpath("data", EXPERIMENT).read_text()
    rows = np.loadtxt(text.splitlines(), delimiter=",", comments="#", skiprows=2)
    return rows[np.argsort(rows[:, 0], kind="stable")]


def compare_with_experiment(cmod: np.ndarray, load: np.ndarray, band: np.ndarray) -> dict[str, Any]:
    """The measured peak range and the fraction of the computed curve (points with CMOD up to
    ``BAND_CMOD`` and within the measured CMOD range) inside the band."""
    lo_peak, hi_peak = int(np.argmax(band[:, 1])), int(np.argmax(band[:, 2]))
    inside = (cmod >= band[0, 0]) & (cmod <= min(BAND_CMOD, band[-1, 0]))
    low = np.interp(cmod[inside], band[:, 0], band[:, 1])
    high = np.interp(cmod[inside], band[:, 0], band[:, 2])
    hit = (load[inside] >= low) & (load[inside] <= high)
    return {
        "source": EXPERIMENT_SOURCE,
        "peak_load_range": [float(band[lo_peak, 1]), float(band[hi_peak, 2])],
        "cmod_at_peak_range": sorted([float(band[lo_peak, 0]), float(band[hi_peak, 0])]),
        "fraction_in_band": float(hit.mean()) if len(hit) else 0.0,
        "points_compared": int(inside.sum()),
        "up_to_cmod": BAND_CMOD,
    }


def crack_path(lattice: Lattice, damage: np.ndarray, threshold: float, start: np.ndarray) -> list[list[list[float]]]:
    """The facets whose largest Gauss-point damage is >= ``threshold``, chained into polylines
    (lists of [x, y], mm) through shared end points; the polyline nearest ``start`` (the notch
    tip) comes first and begins at its end nearest ``start``."""
    cracked = np.flatnonzero(damage.max(axis=1) >= threshold)
    if len(cracked) == 0:
        return []
    ends = lattice.facets[cracked].reshape(-1, 2)
    scale = max(float(np.ptp(lattice.nodes, axis=0).max()), 1.0)
    keys = np.round(ends / (1e-9 * scale)).astype(np.int64)
    _, vertex = np.unique(keys, axis=0, return_inverse=True)
    vertex = vertex.reshape(-1, 2)
    points = np.zeros((int(vertex.max()) + 1, 2))
    points[vertex.ravel()] = ends
    edges: dict[int, list[tuple[int, int]]] = {}
    for k, (a, b) in enumerate(vertex):
        edges.setdefault(int(a), []).append((k, int(b)))
        edges.setdefault(int(b), []).append((k, int(a)))
    used = np.zeros(len(vertex), dtype=bool)
    order = sorted(edges, key=lambda v: (len(edges[v]) != 1, float(np.linalg.norm(points[v] - start))))
    lines = []
    for v0 in order:
        while any(not used[k] for k, _ in edges[v0]):
            line, v = [v0], v0
            while True:
                nxt = next(((k, w) for k, w in edges[v] if not used[k]), None)
                if nxt is None:
                    break
                used[nxt[0]] = True
                v = nxt[1]
                line.append(v)
            lines.append(points[line])
    lines.sort(key=lambda pts: float(np.linalg.norm(pts - start, axis=1).min()))
    if np.linalg.norm(lines[0][-1] - start) < np.linalg.norm(lines[0][0] - start):
        lines[0] = lines[0][::-1]
    return [pts.tolist() for pts in lines]


def run_three_point_bending(
    p: ThreePointBendingParams, progress: Callable[[Any], None] | None = None, observers: Sequence[Any] = ()
) -> SceneResult:
    """The D = 50 mm beam of Gregoire et al. 2013: load (the loading plate's reaction, N)
    against CMOD (mm), the peak, the crack path and the comparison with the measured envelope."""
    problem, material = bending_problem(p)
    steps, stats, wall = run_scene_problem(p, problem, "three-point-bending", progress, observers)
    load = np.array([s.load for s in steps])
    cmod = np.array([s.gauges["cmod"] for s in steps])
    peak = int(np.argmax(load)) if len(load) else 0
    band = experiment_band()
    tip = np.array([0.5 * p.length, p.notch_depth])
    extra = {
        "cmod_at_peak": float(cmod[peak]) if len(cmod) else 0.0,
        "experiment": compare_with_experiment(cmod, load, band),
        "calibration": material.get("calibration", "none: f_n = f_t, G_f = G_F"),
        "material": material,
        "crack_threshold": p.crack_threshold,
        "field": field_summary(p, problem.lattice),
        "crack_path": crack_path(problem.lattice, steps.last.damage, p.crack_threshold, tip) if steps.last else [],
    }
    summary = fracture.summarize(problem, steps, wall, _solver_stats(stats, p.solver), extra)
    return SceneResult(summary, {"steps": steps, "last": steps.last, "problem": problem, "band": band})
