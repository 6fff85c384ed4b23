"""Event-by-event analysis: low-rank factor updates, the saw-tooth law, the snap-back bar, the
energy balance and the refusals (latticefrac.fracture.events, latticefrac.solvers)."""

import dataclasses

import numpy as np
import pytest
import scipy.sparse as sp
from test_fracture import E_N, E_S, F_N, G_F, two_particles

from latticefrac import elastic, generate
from latticefrac.constraints import prescribe
from latticefrac.errors import InputError, SolverError
from latticefrac.fracture import FractureProblem
from latticefrac.fracture.events import run_events
from latticefrac.fracture.sawtooth import sawtooth
from latticefrac.problem import ElasticMaterial, Problem
from latticefrac.scenes.fracture import PanelParams, TensionParams, panel_problem, tension_problem
from latticefrac.softening import ExponentialSoftening, LinearSoftening
from latticefrac.solvers import CholmodSolver, SuperLUSolver, cholmod_available, update_low_rank

needs_cholmod = pytest.mark.skipif(not cholmod_available(), reason="scikit-sparse (CHOLMOD) not installed")


def lattice_matrix():
    """The free-free stiffness (nf, nf) of a small square lattice held at its bottom edge."""
    lat = generate.square_lattice(6.0, 6.0, 6, 6, extend_boundary=True)
    bottom = lat.node_set("bottom")
    supports = prescribe(bottom, 0).merged(prescribe(bottom, 1))
    model = elastic.build_model(Problem(lat, ElasticMaterial(E_N, E_S), 2, supports))
    return model.assemble()[1].copy()


@needs_cholmod
@pytest.mark.parametrize("subtract", [True, False])
@pytest.mark.parametrize("rank", [1, 2])
def test_low_rank_update_equals_a_fresh_factorisation(rank, subtract):
    kff = lattice_matrix()
    n = kff.shape[0]
    rng = np.random.default_rng(rank)
    rows = rng.choice(n, 6, replace=False)  # an element's reach: a few dofs
    dense = np.zeros((n, rank))
    # a downdate keeps the matrix positive definite when C C^T is a part of it
    dense[rows] = rng.normal(size=(6, rank)) * np.sqrt(0.1 * kff.diagonal()[rows].min())
    solver = CholmodSolver()
    solver.update(kff)
    solver.update_low_rank(sp.csc_matrix(dense), subtract)
    changed = (kff - sp.csr_matrix(dense @ dense.T) if subtract else kff + sp.csr_matrix(dense @ dense.T)).tocsr()
    fresh = CholmodSolver()
    fresh.update(changed)
    rhs = rng.normal(size=n)
    x = solver.solve(rhs)
    assert np.abs(x - fresh.solve(rhs)).max() <= 1e-11 * np.abs(x).max()
    assert np.linalg.norm(changed @ x - rhs) <= 1e-10 * np.linalg.norm(rhs)
    # the update changed the factor: the old matrix no longer solves it
    assert np.linalg.norm(kff @ x - rhs) > 1e-6 * np.linalg.norm(rhs)
    assert solver.stats.extra["low_rank_updates"] == 1


def test_update_low_rank_falls_back_to_refactorising_and_names_the_cause():
    kff = lattice_matrix()
    column = np.zeros((kff.shape[0], 1))
    column[3, 0] = 1.0
    solver = SuperLUSolver()
    solver.update(kff)
    changed = (kff + sp.csr_matrix(column @ column.T)).tocsr()
    assert update_low_rank(solver, column, False, changed) is False
    rhs = np.ones(kff.shape[0])
    assert np.linalg.norm(changed @ solver.solve(rhs) - rhs) < 1e-9 * np.linalg.norm(rhs)
    with pytest.raises(SolverError, match="superlu.*no low-rank factor update"):
        update_low_rank(solver, column, False)


@needs_cholmod
def test_update_low_rank_refuses_a_wrong_shape_and_a_missing_factor():
    solver = CholmodSolver()
    with pytest.raises(SolverError, match="call update"):
        solver.update_low_rank(np.ones((4, 1)))
    solver.update(lattice_matrix())
    with pytest.raises(InputError, match="rows"):
        solver.update_low_rank(np.ones((4, 1)))


@needs_cholmod
def test_a_downdate_that_makes_the_matrix_indefinite_is_refused():
    solver = CholmodSolver()
    solver.update(sp.csr_matrix(np.diag([1.0, 2.0, 3.0])))
    with pytest.raises(SolverError, match="not positive definite.*pivot 0"):
        solver.update_low_rank(np.array([[2.0], [0.0], [0.0]]), subtract=True)


@pytest.mark.parametrize("law_cls", [ExponentialSoftening, LinearSoftening])
@pytest.mark.parametrize("opening", ["total", "from-onset"])
def test_sawtooth_keeps_the_energy_and_stays_near_the_envelope(law_cls, opening):
    law = law_cls(F_N, G_F, opening)
    length = np.array([1.0, 2.0])
    w0 = F_N * length / E_N
    teeth = sawtooth(law, w0, np.full(2, F_N), length, E_N, 150, 1e-9)
    # every drop at its break opening releases exactly the law's dissipation increment
    drop = teeth.ratio[:, :-1] - teeth.ratio[:, 1:]
    released = 0.5 * drop * E_N * teeth.break_opening**2 / length[:, None]
    np.testing.assert_allclose(np.cumsum(released, axis=1), teeth.dissipated[:, 1:], rtol=1e-10)
    np.testing.assert_allclose(teeth.dissipated[:, -1], law.separation_work(w0), rtol=1e-12)
    assert (np.diff(teeth.break_opening, axis=1) > 0).all()
    # peaks above the envelope at their break opening, by less than the stated ripple
    envelope = law.envelope(teeth.break_opening, w0[:, None])
    gap = (teeth.peak_stress - envelope) / F_N
    assert gap.min() > -1e-9
    assert (gap.max(axis=1) < 1.5 * teeth.ripple).all()
    assert teeth.peak_stress[:, 0] == pytest.approx(F_N, rel=2 * teeth.ripple.max())


def single_facet_problem(law):
    lat = two_particles()
    fixed = (
        prescribe([0], 0)
        .merged(prescribe([0], 1))
        .merged(prescribe([0], 2))
        .merged(prescribe([1], 1))
        .merged(prescribe([1], 2))
    )
    return FractureProblem(lat, ElasticMaterial(E_N, E_S), law, fixed, np.array([3]), [0.1])


@pytest.mark.parametrize("solver", ["superlu", pytest.param("cholmod", marks=needs_cholmod)])
def test_single_facet_dissipates_the_separation_work_with_an_exact_balance(solver):
    law = ExponentialSoftening(F_N, G_F)
    steps = list(run_events(single_facet_problem(law), teeth=30, solver=solver))
    # the two Gauss points are tied: each event breaks both, one tooth each
    assert len(steps) == 30 and all(s.substeps == 1 and s.converged and s.iterations == 0 for s in steps)
    assert max(abs(s.energy_balance_error) for s in steps) < 1e-9
    last = steps[-1]
    w0 = F_N / E_N
    # the last tooth releases what the last event stores, but for the floor ratio (area 1 mm^2)
    assert last.dissipated_energy + last.stored_energy == pytest.approx(float(law.separation_work(w0)), rel=1e-6)
    ripple = float(sawtooth(law, np.array([w0]), np.array([F_N]), np.ones(1), E_N, 30, 1e-9).ripple[0])
    assert 0.1 < ripple < 0.2  # 30 teeth are coarse where l_ch / L = 75
    assert F_N < steps[0].load < F_N * (1 + ripple)
    assert steps[0].imposed_displacement == pytest.approx(steps[0].load / E_N, rel=1e-9)


def bar_analytic(p: TensionParams, ny: int) -> tuple[np.ndarray, np.ndarray]:
    """The one-layer curve: elastic to the weak layer's onset, then sigma(w) with the rest of the
    bar elastic, displacement = (height - L) sigma / E_n + w (back when it snaps back); (d, P)."""
    law = p.softening()
    f, length = p.tensile_strength * p.weak_factor, p.height / ny
    w0 = f * length / p.normal_modulus
    section = (p.width + p.spacing) * p.thickness  # the boundary facets are extended
    w = w0 * np.geomspace(1.0, 2000.0, 40000)
    sigma = law.envelope(w, w0, f)
    d = np.concatenate([[0.0, p.height * f / p.normal_modulus], (p.height - length) * sigma / p.normal_modulus + w])
    return d, np.concatenate([[0.0, f * section], sigma * section])


@pytest.mark.parametrize("law", ["linear", "exponential"])
def test_snap_back_bar_follows_the_analytic_curve(law):
    # l_ch = G_f E_n / f_n^2 = 15 mm < 40 mm: the bar snaps back
    p = TensionParams(width=4.0, height=40.0, spacing=2.0, fracture_energy=0.0006, law=law, steps=10)
    problem, ny, _ = tension_problem(p)
    steps = list(run_events(problem, teeth=200, max_displacement=1.0))
    d = np.array([s.imposed_displacement for s in steps])
    load = np.array([s.load for s in steps])
    ad, aload = bar_analytic(p, ny)
    d_scale, peak = ad[1], aload[1]
    gap = np.hypot((d[:, None] - ad[None, :]) / d_scale, (load[:, None] - aload[None, :]) / peak).min(axis=1)
    # the saw-tooth's peaks lie above the law by up to its ripple (1.3-1.4 % of f_n at 200 teeth
    # for this bar, its s_total about 2.8): the points are within 1 % of the peak of the curve
    assert gap.max() < 0.01
    assert load.max() == pytest.approx(peak, rel=0.005)
    top = int(np.argmax(load))
    assert d[top:].min() < 0.9 * d[top]  # the displacement goes back: snap-back followed
    assert load[-1] < 0.2 * peak
    assert max(abs(s.energy_balance_error) for s in steps) < 0.02


def small_panel():
    p = PanelParams(width=30.0, height=30.0, notch_depth=3.0, notch_width=3.0, min_distance=3.0, steps=10)
    return panel_problem(p)


def test_panel_energy_balance_within_the_sawtooth_error_and_low_rank_equals_refactorising():
    problem = small_panel()
    kwargs = dict(teeth=20, max_events=300, max_displacement=1.0)
    steps = list(run_events(problem, solver="superlu", low_rank=False, **kwargs))
    assert len(steps) == 300 and all(s.converged for s in steps)
    # the relaxation after each drop at fixed displacement dissipates beyond the law (an O(1/N)
    # error of the saw-tooth: 1.5 % at 20 teeth here)
    assert max(abs(s.energy_balance_error) for s in steps) < 0.02
    assert all(b.dissipated_energy >= a.dissipated_energy for a, b in zip(steps, steps[1:]))
    load = np.array([s.load for s in steps])
    top = int(np.argmax(load))
    assert 0 < top < len(steps) - 1 and load[-1] < load[top]
    # the reported state is in equilibrium under a matrix assembled afresh from its damage
    last = steps[-1]
    supports = problem.fixed.merged(prescribe(problem.loaded_dofs // 3, 1, last.imposed_displacement))
    model = elastic.build_model(Problem(problem.lattice, problem.material, 2, supports, loaded=problem.loaded_dofs))
    force = model.assemble(1.0 - last.damage)[0] @ last.displacement
    assert np.abs(force[model.split.free]).max() < 1e-8 * np.abs(force).max()
    assert force[problem.loaded_dofs].sum() == pytest.approx(last.load, rel=1e-10)
    if cholmod_available():
        updated = list(run_events(problem, solver="cholmod", **kwargs))
        assert updated[-1].solver["low_rank_updates"] == 299 and updated[-1].solver["refactorisations"] == 1
        np.testing.assert_allclose([s.load for s in updated], load, rtol=1e-8)


def test_every_thins_the_events_but_keeps_the_peaks():
    problem = small_panel()
    all_steps = list(run_events(problem, teeth=10, max_events=120, solver="superlu"))
    thin = list(run_events(problem, teeth=10, max_events=120, solver="superlu", every=25))
    assert sum(s.substeps for s in thin) == 120 and len(thin) < len(all_steps)
    assert max(s.load for s in thin) == max(s.load for s in all_steps)
    assert thin[-1].external_work == pytest.approx(all_steps[-1].external_work, rel=1e-12)


def test_the_last_event_is_yielded_however_thin():
    p = TensionParams(width=4.0, height=40.0, spacing=2.0, fracture_energy=0.0006, law="linear", steps=10)
    problem, _, _ = tension_problem(p)
    every = list(run_events(problem, teeth=30, max_displacement=1.0, solver="superlu"))
    thin = list(run_events(problem, teeth=30, max_displacement=1.0, solver="superlu", every=1000))
    assert sum(s.substeps for s in thin) == len(every) == 30  # ends when the layer has no tooth left
    assert thin[-1].imposed_displacement == every[-1].imposed_displacement
    assert thin[-1].dissipated_energy == pytest.approx(every[-1].dissipated_energy, rel=1e-12)
    np.testing.assert_array_equal(thin[-1].damage, every[-1].damage)


def test_stop_fraction_ends_the_run_after_the_peak():
    p = TensionParams(width=4.0, height=40.0, spacing=2.0, fracture_energy=0.0006, law="linear", steps=10)
    problem, _, _ = tension_problem(p)
    steps = list(run_events(problem, teeth=50, stop_fraction=0.5, max_displacement=1.0, solver="superlu"))
    peak = max(s.load for s in steps)
    assert steps[-1].load < 0.5 * peak and all(s.load >= 0.5 * peak for s in steps[:-1])


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(teeth=0), "teeth must be an integer from 1"),
        (dict(teeth=2.5), "teeth must be an integer"),
        (dict(every=0), "every must be an integer >= 1"),
        (dict(max_events=0), "max_events must be an integer >= 1"),
        (dict(stop_fraction=1.0), r"stop_fraction must lie in \[0, 1\)"),
        (dict(max_displacement=-1.0), "max_displacement must be a positive number"),
        (dict(tie_tolerance=2.0), "tie_tolerance"),
        (dict(solver="superlu", low_rank=True), "low_rank=True needs solver 'cholmod'"),
        (dict(solver="amg"), "needs a direct solver"),
    ],
)
def test_bad_combinations_are_refused_by_name(kwargs, match):
    problem = single_facet_problem(ExponentialSoftening(F_N, G_F))
    with pytest.raises(InputError, match=match):
        next(run_events(problem, **kwargs))


def test_coupled_shear_is_refused():
    problem = dataclasses.replace(single_facet_problem(ExponentialSoftening(F_N, G_F)), shear_coupling="coupled")
    with pytest.raises(InputError, match="shear_coupling 'paper' only"):
        next(run_events(problem))


def test_scenes_take_control_events(tmp_path, capsys):
    """``--set control=events`` runs a scene event by event (no iterations), through the same
    summary, and a control name that does not exist is refused with the names that do."""
    import json

    from latticefrac.cli import main

    out = tmp_path / "ev.json"
    args = ["run", "double-edge-notched", "--set", "min_distance=8", "--set", "control=events", "--set", "teeth=10"]
    assert main([*args, "--json", str(out), "-q"]) == 0
    summary = json.loads(out.read_text())
    assert summary["all_converged"] and summary["total_iterations"] == 0 and summary["solver"]["events"] > 10
    assert summary["parameters"]["control"] == "events" and summary["peak_load"] > 0
    assert main(["run", "double-edge-notched", "--set", "control=arc-length", "-q"]) == 2
    assert "'control' must be one of displacement, cmod, dissipation, events" in capsys.readouterr().err
