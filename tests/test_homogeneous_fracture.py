"""The homogeneous lattice model (``model="homogeneous"``) in the fracture driver.

Uniform tension of a small Voronoi panel, rigid platens (end particles held from turning): the
first Gauss point cracks at a macroscopic stress f_n with the homogeneous model, at about 0.6 f_n
with the paper's springs at nu about 0.2; a single facet dissipates the law's separation work; the
energy balance (with the auxiliary dissipation, ``response.HomogeneousResponse``) closes per step on
a small double-edge-notched panel; "springs" stays the default.
"""

from __future__ import annotations

import numpy as np
import pytest

from latticefrac import fracture, generate
from latticefrac.constraints import prescribe
from latticefrac.errors import InputError
from latticefrac.lattice import Lattice
from latticefrac.params import resolve
from latticefrac.problem import ElasticMaterial
from latticefrac.scenes import fracture as scenes
from latticefrac.softening import make_law
from latticefrac.vocabulary import LatticeModel

E, NU, F_N, G_F = 25000.0, 0.2, 1.0, 0.003  # MPa, -, MPa, N/mm
E0 = E / (1 + NU)


@pytest.fixture(scope="module")
def panel() -> Lattice:
    return generate.voronoi_lattice(generate.rectangle(10.0, 10.0), 0.8, seed=1)


def platen_pull(lattice: Lattice, material: ElasticMaterial, targets, **model) -> list[fracture.StepResult]:
    """Bottom held vertically, top moved up, end particles held from turning, one bottom particle held sideways."""
    bottom, top = lattice.node_set("bottom"), lattice.node_set("top")
    pin = bottom[np.argmin(np.abs(lattice.nodes[bottom, 0] - 5.0))]
    fixed = prescribe(bottom, 1).merged(prescribe(pin, 0)).merged(prescribe(np.concatenate([bottom, top]), 2))
    law = make_law("exponential", F_N, G_F)
    problem = fracture.FractureProblem(lattice, material, law, fixed, 3 * top + 1, np.asarray(targets), **model)
    steps = list(fracture.run(problem, solver="superlu"))
    assert all(s.converged for s in steps)
    return steps


def first_crack_stress(lattice: Lattice, material: ElasticMaterial, **model) -> float:
    """Macroscopic stress (MPa) at which the first Gauss point cracks: predicted from an elastic
    step, then checked by the driver on both sides of it (no crack at 0.99, a crack at 1.01)."""
    width = float(np.ptp(lattice.nodes[:, 0]))
    (elastic,) = platen_pull(lattice, material, [1e-5], **model)
    onset = 1e-5 * F_N / elastic.stress[..., 0].max()
    before, after = platen_pull(lattice, material, [0.99 * onset, 1.01 * onset], **model)
    assert before.cracked_gauss_points == 0 and after.cracked_gauss_points > 0
    return elastic.load / width * onset / 1e-5


def test_first_crack_at_fn_with_homogeneous_and_early_with_springs(panel):
    homogeneous = first_crack_stress(panel, ElasticMaterial(E0, E0), model="homogeneous", poissons_ratio=NU)
    springs = first_crack_stress(panel, ElasticMaterial(E, 0.35 * E))  # nu about 0.2 (tests/test_homogeneous.py)
    assert homogeneous == pytest.approx(F_N, rel=0.02)
    assert 0.5 * F_N < springs < 0.7 * F_N


def two_particles() -> Lattice:
    """Two particles 1 mm apart sharing a 1 mm facet (area 1 mm^2)."""
    return Lattice(np.array([[0.0, 0.0], [1.0, 0.0]]), np.array([[0, 1]]), np.array([[[0.5, -0.5], [0.5, 0.5]]]), 1.0)


def test_single_facet_dissipates_the_separation_work():
    w0 = F_N / E0
    law = make_law("exponential", F_N, G_F)
    final = 1.05 * float(law.critical_opening(w0, 1e-7))
    targets = np.concatenate([np.linspace(0, 2 * w0, 41)[1:], np.linspace(2 * w0, final, 401)[1:]])
    fixed = prescribe([0], 0).merged(prescribe([0], 1)).merged(prescribe([0], 2)).merged(prescribe([1], 1))
    fixed = fixed.merged(prescribe([1], 2))
    problem = fracture.FractureProblem(
        two_particles(),
        ElasticMaterial(E0, E0),
        law,
        fixed,
        np.array([3]),
        targets,
        model="homogeneous",
        poissons_ratio=NU,
    )
    steps = list(fracture.run(problem, solver="superlu"))
    assert all(s.converged for s in steps)
    # the facet's own uniaxial stress adds p = nu / (1 - nu) x the spring stress: stiffer by 1 / (1 - nu)
    stiffness = E0 / (1 - NU)
    assert steps[0].load == pytest.approx(stiffness * steps[0].imposed_displacement, rel=1e-9)
    # onset at the total traction f_n: the last intact step is below it, the first cracked one beyond
    first = next(k for k, s in enumerate(steps) if s.cracked_gauss_points)
    assert steps[first - 1].load < F_N <= stiffness * steps[first].imposed_displacement * (1 + 1e-12)
    separation = float(law.separation_work(w0))  # x 1 mm^2
    assert steps[-1].dissipated_energy == pytest.approx(separation, rel=1e-2)
    assert steps[-1].external_work == pytest.approx(separation, rel=1e-2)
    assert max(abs(s.energy_balance_error) for s in steps) < 1e-2


def test_energy_balance_per_step_on_a_notched_panel():
    p = resolve(
        scenes.PanelParams,
        {
            "width": "20",
            "height": "20",
            "notch_depth": "4",
            "min_distance": "1.5",
            "final_displacement": "0.004",
            "steps": "40",
            "model": "homogeneous",
            "poissons_ratio": "0.3",
        },
    )
    problem = scenes.panel_problem(p)
    steps = list(fracture.run(problem))
    assert all(s.converged for s in steps)
    loads = np.array([s.load for s in steps])
    assert loads[-1] < 0.5 * loads.max()  # well past the peak
    assert steps[-1].cracked_gauss_points > 10
    # measured 2.4e-3; without the auxiliary dissipation 9.8e-3
    assert max(abs(s.energy_balance_error) for s in steps) < 5e-3


def test_scene_reads_normal_modulus_as_youngs_modulus():
    p = resolve(
        scenes.DirectTensionParams, {"model": "homogeneous", "poissons_ratio": "0.25", "normal_modulus": "30000"}
    )
    material = p.material()
    assert material.normal_modulus == material.shear_modulus == pytest.approx(24000.0)
    lattice = generate.voronoi_lattice(generate.rectangle(6.0, 6.0), 1.0, seed=1)
    problem = scenes._problem(p, lattice, prescribe(lattice.node_set("bottom"), 1), 3 * lattice.node_set("top") + 1)
    assert problem.model is LatticeModel.HOMOGENEOUS
    assert problem.homogeneous_material().youngs_modulus == pytest.approx(30000.0)
    assert problem.homogeneous_material().poissons_ratio == 0.25


def test_springs_stay_the_default():
    p = resolve(scenes.PanelParams, {})
    assert p.model is LatticeModel.SPRINGS
    assert p.material() == ElasticMaterial(p.normal_modulus, p.shear_modulus)


def test_bad_model_input_is_named(panel):
    law = make_law("exponential", F_N, G_F)
    fixed = prescribe(panel.node_set("bottom"), 1)
    args = (panel, ElasticMaterial(E0, E0), law, fixed, 3 * panel.node_set("top") + 1, [1e-3])
    with pytest.raises(InputError, match="model must be one of springs, homogeneous"):
        fracture.FractureProblem(*args, model="continuum")
    with pytest.raises(InputError, match="poissons_ratio"):
        fracture.FractureProblem(*args, model="homogeneous", poissons_ratio=0.7)
    with pytest.raises(InputError, match="poissons_ratio"):
        fracture.FractureProblem(*args, model="homogeneous", poissons_ratio=float("nan"))
    with pytest.raises(InputError, match="shear_modulus = normal_modulus"):
        fracture.FractureProblem(panel, ElasticMaterial(E, 0.4 * E), *args[2:], model="homogeneous")
    with pytest.raises(InputError, match="poissons_ratio"):
        resolve(scenes.PanelParams, {"model": "homogeneous", "poissons_ratio": "0.6"})
