"""Snap-through bridges (``latticefrac.fracture.bridge``): a displacement step that does not
converge at the finest cut follows the path under dissipation control instead of the monotone
rescue, and ends in equilibrium (checked with the dense reference stiffness of tests/reference.py)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import reference as ref

from latticefrac import fracture
from latticefrac.errors import InputError
from latticefrac.fracture import bridge as bridge_module
from latticefrac.fracture import driver
from latticefrac.fracture.options import SecantOptions
from latticefrac.params import resolve
from latticefrac.scenes.fracture import panel_problem
from latticefrac.scenes.params import PanelParams

# seed 23 of benchmarks/stress/realisations.py: step 93 (0.0188 mm) fails at every cut while a
# crack runs through the ligament; the bridge follows it in dissipation substeps, where the
# monotone rescue fails
PANEL = dict(width="50", height="50", notch_depth="5", notch_width="2", min_distance="2.5", seed="23",
             final_displacement="0.019", steps="95", stop_fraction="0.02")  # fmt: skip


def _panel(bridge: bool) -> fracture.FractureProblem:
    problem = panel_problem(resolve(PanelParams, PANEL))
    return dataclasses.replace(problem, options=dataclasses.replace(problem.options, bridge=bridge))


def test_a_bridged_step_needs_no_monotone_rescue_and_ends_in_equilibrium(monkeypatch):
    outcomes = []

    def recording(state, goal):
        outcome = bridge_module.bridge(state, goal)
        outcomes.append(outcome)
        return outcome

    monkeypatch.setattr(driver, "bridge", recording)
    problem = _panel(bridge=True)
    steps, _, _ = fracture.execute(problem, "auto", keep="all")
    assert all(s.converged for s in steps) and not any(s.message for s in steps)
    assert outcomes and all(o.reached for o in outcomes) and sum(o.substeps for o in outcomes) > 1
    bridged = max(steps, key=lambda s: s.substeps)  # the step the bridge went through
    lat, mat = problem.lattice, problem.material
    ratio = 1.0 - bridged.damage
    stiffness = ref.global_stiffness_ref(
        lat.nodes, lat.elements, lat.facets, mat.normal_modulus * ratio, mat.shear_modulus * ratio,
        problem.gauss_points, lat.thickness,
    )  # fmt: skip
    forces = stiffness @ bridged.displacement
    prescribed = np.concatenate([problem.fixed.dofs, problem.loaded_dofs])
    free = np.setdiff1d(np.arange(lat.n_dofs), prescribed)
    assert np.linalg.norm(forces[free]) <= problem.options.residual_tolerance * np.linalg.norm(forces[prescribed]) * (
        1 + 1e-6
    )
    assert bridged.imposed_displacement == pytest.approx(problem.targets[bridged.step], rel=1e-12)
    assert abs(steps[-1].energy_balance_error) < 0.01
    # without the bridge the monotone rescue is tried at the same step, and fails there
    unbridged, _, _ = fracture.execute(_panel(bridge=False), "auto")
    assert unbridged[-1].step == bridged.step and not unbridged[-1].converged
    assert "did not converge" in unbridged[-1].message


def test_bridge_must_be_a_bool():
    with pytest.raises(InputError, match="bridge"):
        SecantOptions(bridge="yes")  # type: ignore[arg-type]
