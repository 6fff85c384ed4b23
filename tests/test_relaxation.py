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
    rng = np.random.default_rng(0)

    def moving():  # trial openings that never come back: only growths count
        return rng.random(50)

    relaxation = secant.OpeningRelaxation(0.5)
    small = secant.OSCILLATION_GROWTH * 0.99  # a stale factor's growth: not counted
    for _ in range(10):
        assert not relaxation.observe(small, moving())
    for _ in range(secant.OSCILLATION_COUNT - 1):
        assert not relaxation.observe(0.5, moving()) and not relaxation.observe(2.0, moving())
    assert relaxation.observe(2.0, moving()) and relaxation.omega == 0.5
    assert relaxation.observe(0.5, moving()) and relaxation.omega == 0.5  # a falling residual keeps it
    omegas = [relaxation.omega for _ in range(5) if relaxation.observe(2.0, moving())]
    assert omegas == [0.25, 0.125, 0.125, 0.125, 0.125] and secant.SMALLEST_RELAXATION * 0.5 == 0.125
    never = secant.OpeningRelaxation(1.0)
    assert not any(never.observe(10.0, moving()) for _ in range(20))
    sparse = secant.OpeningRelaxation(0.5)  # growths too far apart to make a window's count
    gap = -(-secant.OSCILLATION_WINDOW // (secant.OSCILLATION_COUNT - 1))
    assert not any(sparse.observe(2.0 if k % gap == 0 else 0.5, moving()) for k in range(10 * gap))


def test_a_two_cycle_of_the_openings_counts_like_a_growth():
    a, b = np.zeros(40), np.linspace(0.0, 1.0, 40)
    cycle = secant.OpeningRelaxation(0.5)  # a, b, a, b, ... at a flat residual
    started = [cycle.observe(1.0, (a, b)[k % 2]) for k in range(2 + secant.OSCILLATION_COUNT)]
    assert started == [False] * (1 + secant.OSCILLATION_COUNT) + [True]
    spiral = secant.OpeningRelaxation(0.5)  # an oscillation that contracts by half is no cycle
    trials = [(a + b) / 2 + (b - a) * (-0.5) ** k for k in range(12)]
    assert not any(spiral.observe(1.0, t) for t in trials)


@pytest.mark.parametrize("value", [0.0, -0.5, 1.5, float("nan")])
def test_relaxation_outside_0_1_is_refused_by_name(value):
    with pytest.raises(InputError, match="relaxation"):
        SecantOptions(relaxation=value)
    with pytest.raises(InputError, match="relaxation"):
        resolve(PanelParams, {"relaxation": str(value)}).secant_options()


def test_relaxed_attempts_end_in_equilibrium_under_the_moduli_of_their_own_openings(monkeypatch):
    relaxing = []
    observe, iterate = secant.OpeningRelaxation.observe, secant.SecantState.iterate

    def noting(self, rate, trial):
        relaxed = observe(self, rate, trial)
        relaxing[-1] = relaxing[-1] or relaxed
        return relaxed

    checked = []

    def checking(state, constraint, monotone, crack_limit=0):
        relaxing.append(False)
        out = iterate(state, constraint, monotone, crack_limit)
        converged, u, kappa, jump = out[:4]
        if converged and relaxing[-1] and len(checked) < 5:  # a dense check costs 0.2 s
            # the openings are the committed ones or the new normal jumps (coupling "paper") ...
            np.testing.assert_array_equal(kappa, np.maximum(state.kappa, jump[:, :, 0]))
            # ... and u is in equilibrium under their moduli (the dense reference stiffness)
            lat, mat = state.problem.lattice, state.problem.material
            ratio = state.secant_ratio(kappa)
            stiffness = ref.global_stiffness_ref(
                lat.nodes, lat.elements, lat.facets, mat.normal_modulus * ratio, mat.shear_modulus * ratio,
                state.problem.gauss_points, lat.thickness,
            )  # fmt: skip
            forces = stiffness @ u
            reaction = np.linalg.norm(forces[state.prescribed])
            assert np.linalg.norm(forces[state.free]) <= state.problem.options.residual_tolerance * reaction * 1.000001
            checked.append(constraint.target)
        return out

    monkeypatch.setattr(secant.OpeningRelaxation, "observe", noting)
    monkeypatch.setattr(secant.SecantState, "iterate", checking)
    params = resolve(
        PanelParams,
        dict(width="50", height="50", notch_depth="5", notch_width="2", min_distance="2.5", seed="37",
             final_displacement="0.1", steps="500", stop_fraction="0.02"),
    )  # fmt: skip
    steps, _, _ = fracture.execute(panel_problem(params), "auto")
    assert all(s.converged for s in steps)
    assert checked, "no attempt of this run relaxes and converges any more: pick a seed that does"
