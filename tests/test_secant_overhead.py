"""The cheaper bookkeeping of the secant iteration against the naive NumPy it replaced: the
changed elements, the nodes whose rows are refilled, the BLAS thread limit around each solve,
the CHOLMOD solver's reuse of its CSC view, the secant ratios evaluated at the grown points only
and the factor kept across attempts."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from latticefrac import elastic
from latticefrac.solvers import OneBlasThread, cholmod_available


def _ratios(rng: np.random.Generator, m: int, g: int, fraction: float) -> tuple[np.ndarray, np.ndarray]:
    """An assembled ratio (m, g) with repeated values and a new one differing at ``fraction`` of the points."""
    assembled = rng.choice([1.0, 0.5, 0.25, 1e-6], size=(m, g))
    ratio = assembled.copy()
    moved = rng.random((m, g)) < fraction
    ratio[moved] = rng.choice([1.0, 0.5, 0.3, 1e-6], size=int(moved.sum()))  # some "moves" keep the value
    return ratio, assembled


@pytest.mark.parametrize("g", [1, 2, 3])
@pytest.mark.parametrize("fraction", [0.0, 0.002, 0.1, 1.0])
def test_changed_elements_are_those_of_the_any_rule(g, fraction):
    rng = np.random.default_rng(g * 100 + int(fraction * 1000))
    for _ in range(5):
        ratio, assembled = _ratios(rng, 700, g, fraction)
        expected = np.flatnonzero(np.any(ratio != assembled, axis=1))
        got = elastic.changed_elements(ratio, assembled)
        np.testing.assert_array_equal(got, expected)
        assert got.dtype.kind == "i"


def test_changed_elements_before_the_first_assembly_are_all_and_nan_counts_as_changed():
    ratio = np.ones((40, 2))
    np.testing.assert_array_equal(elastic.changed_elements(ratio, np.full((40, 2), np.nan)), np.arange(40))
    assembled = np.ones((40, 2))
    assembled[7, 1] = np.nan
    ratio[31, 0] = np.nan  # NaN != NaN as well
    assembled[31, 0] = np.nan
    np.testing.assert_array_equal(elastic.changed_elements(ratio, assembled), [7, 31])


@pytest.mark.parametrize("n_nodes, count", [(50, 0), (50, 3), (50, 60), (5000, 3), (5000, 400), (5000, 3000)])
def test_element_nodes_are_np_unique_and_leave_the_marks_clear(n_nodes, count):
    rng = np.random.default_rng(n_nodes + count)
    connectivity = rng.integers(0, n_nodes, size=(4000, 2))
    mark = np.zeros(n_nodes, dtype=bool)
    for _ in range(3):
        ids = np.sort(rng.choice(len(connectivity), size=count, replace=False))
        nodes = elastic.element_nodes(connectivity, ids, mark)
        np.testing.assert_array_equal(nodes, np.unique(connectivity[ids]))
        assert not mark.any()


def test_one_blas_thread_limits_inside_and_restores_after():
    from threadpoolctl import ThreadpoolController

    controller = ThreadpoolController()
    blas = controller.select(user_api="blas")
    if not blas.lib_controllers:
        pytest.skip("no BLAS library that threadpoolctl can control")
    block = OneBlasThread(controller)
    with controller.limit(limits=2, user_api="blas"):
        before = [lib.num_threads for lib in blas.lib_controllers]
        assert all(n == 2 for n in before if n is not None)
        with block:
            assert all(lib.num_threads == 1 for lib in blas.lib_controllers if lib.num_threads is not None)
        assert [lib.num_threads for lib in blas.lib_controllers] == before
        with pytest.raises(RuntimeError), block:  # restored when the block raises, too
            raise RuntimeError("inside")
        assert [lib.num_threads for lib in blas.lib_controllers] == before


@pytest.mark.skipif(not cholmod_available(), reason="scikit-sparse's CHOLMOD is not installed")
def test_cholmod_refactorises_values_refilled_in_place_through_its_kept_csc_view():
    from latticefrac.solvers import CholmodSolver

    rng = np.random.default_rng(3)
    a = sp.random(60, 60, density=0.1, random_state=4)
    matrix = (a @ a.T + 60.0 * sp.eye(60)).tocsr()
    matrix.sort_indices()  # as the assembled matrices are
    rhs = rng.standard_normal(60)
    base = matrix.data.copy()
    diagonal = matrix.indptr[5] + np.flatnonzero(matrix.indices[matrix.indptr[5] : matrix.indptr[6]] == 5)[0]
    kept = CholmodSolver()
    for scale in (1.0, 3.0, 0.5):
        matrix.data[:] = base * scale  # in place, as a run refills
        matrix.data[diagonal] += 10.0 * scale  # not a mere rescaling of the last values
        kept.update(matrix)
        fresh = CholmodSolver()
        fresh.update(matrix.copy())
        np.testing.assert_array_equal(kept.solve(rhs), fresh.solve(rhs))
    other = matrix.copy()
    other.data *= 2.0  # new arrays: a new view, not the kept one
    kept.update(other)
    fresh = CholmodSolver()
    fresh.update(other)
    np.testing.assert_array_equal(kept.solve(rhs), fresh.solve(rhs))


@pytest.mark.skipif(not cholmod_available(), reason="scikit-sparse's CHOLMOD is not installed")
@pytest.mark.parametrize("mode, blocks", [("simplicial", 0), ("supernodal", 2)])
def test_cholmod_limits_blas_threads_around_a_supernodal_factor_only(mode, blocks):
    from latticefrac.solvers import CholmodSolver

    class Counting:
        entered = 0

        def __enter__(self) -> None:
            Counting.entered += 1

        def __exit__(self, *exc: object) -> None:
            pass

    a = sp.random(40, 40, density=0.1, random_state=5)
    matrix = (a @ a.T + 40.0 * sp.eye(40)).tocsr()
    matrix.sort_indices()
    solver = CholmodSolver(mode=mode)
    solver._one_thread = Counting()
    solver.update(matrix)
    x = solver.solve(np.ones(40))
    assert Counting.entered == blocks
    np.testing.assert_allclose(matrix @ x, np.ones(40), rtol=1e-12)


@pytest.mark.parametrize("coupling", ["paper", "coupled"])
def test_secant_ratio_from_a_base_evaluates_the_grown_points_to_the_same_ratios(coupling):
    from latticefrac.fracture.secant import SecantState
    from latticefrac.scenes.fracture import panel_problem
    from latticefrac.scenes.params import DirectTensionParams

    params = DirectTensionParams(width=12.0, height=12.0, min_distance=2.0, steps=4, shear_coupling=coupling)
    state = SecantState(panel_problem(params), "superlu", {})
    rng = np.random.default_rng(3)
    w0 = state.w0
    base = w0 * rng.choice([0.0, 0.5, 2.0, 40.0], size=w0.shape)  # uncracked, cracked and on the floor
    kappa = np.maximum(base, w0 * rng.choice([0.0, 0.9, 1.5, 3.0, 1e4], size=w0.shape))
    whole = state.secant_ratio(kappa)
    np.testing.assert_array_equal(state.secant_ratio(kappa, base, state.secant_ratio(base)), whole)
    assert (whole < 1).any() and (whole == 1).any() and (whole == state.floor).any()  # every branch is exercised


def test_a_fresh_factors_reduction_is_kept_so_that_a_later_attempt_runs_on_an_earlier_factor(monkeypatch):
    """``needs_factor`` weighs the last factor's residual reduction against the one measured right
    after the last factorisation, kept from attempt to attempt. When it was measured afresh in
    every attempt, an attempt whose first iteration reduced the residual always refactorised at
    its second; now some attempts of several iterations run wholly on an earlier one's factor,
    and the run still ends every step in equilibrium."""
    from latticefrac import fracture
    from latticefrac.fracture.secant import SecantState
    from latticefrac.scenes.fracture import panel_problem
    from latticefrac.scenes.params import DirectTensionParams

    attempts: list[list[tuple[float, bool]]] = []
    iterate, record_rate = SecantState.iterate, SecantState._record_rate

    def iterate_logged(self, *args, **kwargs):
        attempts.append([])
        return iterate(self, *args, **kwargs)

    def record_rate_logged(self, rate, refactored):
        attempts[-1].append((rate, refactored))
        return record_rate(self, rate, refactored)

    params = DirectTensionParams(width=30.0, height=30.0, min_distance=2.0, steps=30, final_displacement=0.03)
    solver = "cholmod" if cholmod_available() else "superlu"
    monkeypatch.setattr(SecantState, "iterate", iterate_logged)
    monkeypatch.setattr(SecantState, "_record_rate", record_rate_logged)
    steps = list(fracture.run(panel_problem(params), solver=solver))
    assert all(s.converged for s in steps) and steps[-1].cracked_gauss_points > 0
    # _record_rate sees every iteration but an attempt's converged last one, with whether it
    # refactorised: (rate, refactored) of iterations 1, 2, ...
    on_an_earlier_factor = [a for a in attempts if len(a) >= 2 and a[0][0] < 1.0 and not any(r for _, r in a)]
    assert len(on_an_earlier_factor) >= 3
