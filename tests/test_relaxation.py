"""The under-relaxation of oscillating secant attempts (``secant.OpeningRelaxation``,
``SecantOptions.relaxation``): when it starts, how far it goes, and that a relaxed attempt still
ends in an equilibrium under the moduli of its own openings (checked with the dense reference
stiffness of tests/reference.py)."""

from __future__ import annotations

import numpy as np
import pytest
import reference as ref

from latticefrac import fracture
from latticefrac.errors import InputError
from latticefrac.fracture import secant
from latticefrac.fracture.options import SecantOptions
from latticefrac.params import resolve
from latticefrac.scenes.fracture import panel_problem
from latticefrac.scenes.params import PanelParams


def test_relaxation_starts_after_the_counted_growths_and_halves_down_to_its_floor():
    relaxation = secant.OpeningRelaxation(0.5)
    small = secant.OSCILLATION_GROWTH * 0.99  # a stale factor's growth: not counted
    for _ in range(10):
        assert not relaxation.observe(small)
    for _ in range(secant.OSCILLATION_COUNT - 1):
        assert not relaxation.observe(0.5) and not relaxation.observe(2.0)
    assert relaxation.observe(2.0) and relaxation.omega == 0.5
    assert relaxation.observe(0.5) and relaxation.omega == 0.5  # a falling residual keeps it
    omegas = [relaxation.omega for _ in range(5) if relaxation.observe(2.0)]
    assert omegas == [0.25, 0.125, 0.125, 0.125, 0.125] and secant.SMALLEST_RELAXATION * 0.5 == 0.125
    never = secant.OpeningRelaxation(1.0)
    assert not any(never.observe(10.0) for _ in range(20))


@pytest.mark.parametrize("value", [0.0, -0.5, 1.5, float("nan")])
def test_relaxation_outside_0_1_is_refused_by_name(value):
    with pytest.raises(InputError, match="relaxation"):
        SecantOptions(relaxation=value)
    with pytest.raises(InputError, match="relaxation"):
        resolve(PanelParams, {"relaxation": str(value)}).secant_options()


def test_relaxed_steps_end_in_equilibrium_under_the_moduli_of_their_own_openings(monkeypatch):
    started = []
    observe = secant.OpeningRelaxation.observe

    def counting(self, rate):
        before = self.omega
        relaxed = observe(self, rate)
        started.extend([1] if before == 1.0 and relaxed else [])
        return relaxed

    monkeypatch.setattr(secant.OpeningRelaxation, "observe", counting)
    params = resolve(
        PanelParams,
        dict(width="30", height="30", notch_depth="3", min_distance="2.5", seed="0", final_displacement="0.06",
             steps="120", stop_fraction="0.02"),
    )  # fmt: skip
    problem = panel_problem(params)
    steps, _, _ = fracture.execute(problem, "auto", keep="all")
    assert started, "the run no longer relaxes any attempt: pick a case that does"
    assert all(s.converged for s in steps)
    lat, mat = problem.lattice, problem.material
    prescribed = np.concatenate([problem.fixed.dofs, problem.loaded_dofs])
    free = np.setdiff1d(np.arange(lat.n_dofs), prescribed)
    kappa = np.zeros_like(steps[0].kappa)
    for step in steps:
        # the openings are the committed ones or the step's own normal jumps (coupling "paper")
        np.testing.assert_array_equal(step.kappa, np.maximum(kappa, step.jump[:, :, 0]))
        kappa = step.kappa
        ratio = 1.0 - step.damage
        stiffness = ref.global_stiffness_ref(
            lat.nodes, lat.elements, lat.facets, mat.normal_modulus * ratio, mat.shear_modulus * ratio,
            problem.gauss_points, lat.thickness,
        )  # fmt: skip
        forces = stiffness @ step.displacement
        reaction = np.linalg.norm(forces[prescribed])
        assert np.linalg.norm(forces[free]) <= problem.options.residual_tolerance * reaction * (1 + 1e-6)
