"""Linear solvers behind one interface.

A solver is made once per model by a factory, told about new matrix values with ``update``
(same sparsity pattern each time) and asked for solutions with ``solve``. Each keeps counters
(analyses, factorisations, iterations, seconds) that the results report.

- ``CholmodSolver``: supernodal sparse Cholesky (scikit-sparse); the fill-reducing analysis is
  done once, later updates only refactorise numerically.
- ``SuperLUSolver``: scipy's LU, for machines without CHOLMOD; no reuse of the analysis.
- ``AMGSolver``: PyAMG smoothed aggregation with the three rigid-body modes as near-nullspace,
  preconditioning CG.
"""

from __future__ import annotations

import contextlib
import time
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from latticefrac.errors import InputError, SolverError
from latticefrac.vocabulary import SolverKind

# above this many free dofs the automatic choice is AMG: CHOLMOD needs about 3.5 GB at 2.8M
# dofs here and its factorisation grows faster than AMG's setup (docs/solvers.md)
AUTO_DIRECT_LIMIT = 3_000_000


def cholmod_available() -> bool:
    """Whether scikit-sparse's CHOLMOD can be imported (Debian's libsuitesparse-dev, extra ``cholmod``)."""
    try:
        import sksparse.cholmod  # noqa: F401
    except ImportError:
        return False
    return True


@dataclass
class SolverStats:
    """Counts and seconds of one solver's work over a run (deterministic counts first)."""

    name: str
    analyses: int = 0
    factorisations: int = 0
    solves: int = 0
    iterations: int = 0
    analyse_seconds: float = 0.0
    factor_seconds: float = 0.0
    solve_seconds: float = 0.0
    extra: dict = field(default_factory=dict)

    def as_dict(self) -> dict:
        """The counts, seconds and extras as a JSON-ready dict."""
        d = {
            k: getattr(self, k)
            for k in (
                "name",
                "analyses",
                "factorisations",
                "solves",
                "iterations",
                "analyse_seconds",
                "factor_seconds",
                "solve_seconds",
            )
        }
        d.update(self.extra)
        return d


class OneBlasThread:
    """Context manager: every BLAS library of ``controller`` (a ``threadpoolctl.ThreadpoolController``,
    whose library scan is done once) runs on one thread inside the block, and on its former
    number of threads after it: what ``controller.limit(limits=1, user_api="blas")`` does,
    without that call's ``info()`` of every library at each entry (90 us a block, 3 % of a small
    fracture run when every solve was limited). One block at a time (not re-entrant); a library that cannot report its
    number of threads is left alone."""

    def __init__(self, controller: Any) -> None:
        self._libraries = controller.select(user_api="blas").lib_controllers
        self._restore: list[tuple[Any, int]] = []

    def __enter__(self) -> None:
        self._restore = []
        for library in self._libraries:
            threads = library.num_threads
            if threads is not None and threads != 1:
                library.set_num_threads(1)
                self._restore.append((library, threads))

    def __exit__(self, *exc: object) -> None:
        for library, threads in self._restore:
            library.set_num_threads(threads)
        self._restore = []


# below this many unknowns a supernodal CHOLMOD factor works with one BLAS thread: BLAS threads that spin
# between calls competed with the Numba kernels and doubled a small fracture run's time here
SINGLE_THREAD_BLAS_BELOW = 200_000
# below this many unknowns the simplicial factorisation was faster than the supernodal one on
# 2-D lattices here, one BLAS thread (refactorisation 7.9 against 14 ms at 4.8k unknowns, 41-44
# against 57-60 ms at 13k; a tie at 23k-30k, 101-171 against 122-170 ms; supernodal ahead from
# 38k, 194-210 against 259-300 ms, and 2x at 75k)
SIMPLICIAL_BELOW = 30_000


class CholmodSolver:
    """Sparse Cholesky (CHOLMOD): simplicial below ``SIMPLICIAL_BELOW`` unknowns, supernodal
    above, unless ``mode`` says which.

    ``reuse_analysis=False`` redoes the fill-reducing analysis at every factorisation (only to
    measure what its reuse saves).
    """

    def __init__(self, reuse_analysis: bool = True, mode: str | None = None):
        from sksparse import cholmod
        from threadpoolctl import ThreadpoolController

        self._cholmod = cholmod
        self._factor: Any = None
        self._mode: str | None = None  # of the analysed factor
        self._csc: tuple[tuple[np.ndarray, ...], sp.csc_matrix] | None = None  # ``_as_csc``
        self._one_thread = OneBlasThread(ThreadpoolController())
        if mode not in (None, "simplicial", "supernodal"):
            raise InputError(f"cholmod mode must be 'simplicial', 'supernodal' or None (by size), got {mode!r}")
        self.mode = mode
        self.reuse_analysis = reuse_analysis
        self.stats = SolverStats("cholmod")

    def _blas_limit(self, n: int, mode: str | None) -> contextlib.AbstractContextManager[None]:
        # only a supernodal factor calls BLAS: gdb breakpoints on dgemm_, dsyrk_, dtrsm_, dtrsv_,
        # dgemv_ and dpotrf_ were hit hundreds of times by a supernodal factorisation and solve
        # here and never by a simplicial one (Debian's CHOLMOD 3, SuiteSparse 5.12), for which
        # the limit would cost its entry and exit only
        if mode == "supernodal" and n < SINGLE_THREAD_BLAS_BELOW:
            return self._one_thread
        return contextlib.nullcontext()

    def _as_csc(self, matrix: sp.csr_matrix) -> sp.csc_matrix:
        """``matrix``'s CSR arrays read as CSC, the same matrix as it is symmetric. Kept while
        ``matrix`` holds the same arrays (a run refills one matrix's values in place): scipy's
        checks of a new CSC matrix cost 0.2 ms a factorisation."""
        arrays = (matrix.data, matrix.indices, matrix.indptr)
        held = self._csc
        if held is not None and held[1].shape == matrix.shape and all(a is b for a, b in zip(held[0], arrays)):
            return held[1]
        csc = sp.csc_matrix(arrays, shape=matrix.shape)
        # kept only if it shares the values, so that refilling them refills it
        shares = csc.data.shape == matrix.data.shape and np.shares_memory(csc.data, matrix.data)
        self._csc = (arrays, csc) if shares else None
        return csc

    direct = True  # solve() after update() solves exactly; without update(), with the last factor

    @property
    def name(self) -> str:
        """The solver's name as reported in summaries."""
        return self.stats.name

    def update(self, matrix: sp.csr_matrix) -> None:
        """Factorise ``matrix`` (n, n), symmetric positive definite (the analysis is reused)."""
        csc = self._as_csc(matrix)
        analyse = self._factor is None or not self.reuse_analysis
        mode = self._mode
        if analyse:
            mode = self.mode or ("simplicial" if matrix.shape[0] < SIMPLICIAL_BELOW else "supernodal")
        with warnings.catch_warnings(), self._blas_limit(matrix.shape[0], mode):
            warnings.simplefilter("error", self._cholmod.CholmodWarning)
            try:
                if analyse:
                    t0 = time.perf_counter()
                    self._mode = mode
                    self._factor = self._cholmod.analyze(csc, mode=self._mode)
                    self.stats.extra["mode"] = self._mode
                    self.stats.analyses += 1
                    self.stats.analyse_seconds += time.perf_counter() - t0
                t0 = time.perf_counter()
                self._factor.cholesky_inplace(csc)
                if self._mode == "simplicial":
                    # simplicial CHOLMOD factorises LDL^T and raises only on an exactly zero
                    # pivot: an indefinite matrix would pass silently (checked here: D = 2, 2, -4)
                    pivots = self._factor.D()
                    if not (pivots > 0).all():
                        bad = int(np.flatnonzero(~(pivots > 0))[0])
                        raise self._cholmod.CholmodNotPositiveDefiniteError(
                            f"pivot {bad} of the LDL^T factor is {pivots[bad]:.3g}"
                        )
            except (self._cholmod.CholmodNotPositiveDefiniteError, self._cholmod.CholmodWarning) as exc:
                raise SolverError(
                    f"the stiffness matrix is not positive definite ({exc}); a mechanism or a floating part remains"
                ) from None
        self.stats.factorisations += 1
        self.stats.factor_seconds += time.perf_counter() - t0

    def solve(self, rhs: np.ndarray, reference_norm: float | None = None) -> np.ndarray:
        """The solution for ``rhs`` with the last factor (``reference_norm``, the size of the
        whole problem for an iterative solver, does not matter to a direct one)."""
        t0 = time.perf_counter()
        with self._blas_limit(len(rhs), self._mode):
            x = self._factor(rhs)
        self.stats.solves += 1
        self.stats.solve_seconds += time.perf_counter() - t0
        return x

    def update_low_rank(self, columns: np.ndarray | sp.spmatrix, subtract: bool = False) -> None:
        """Change the factor of A into that of A + C C^T (``subtract``: A - C C^T) without
        refactorising (CHOLMOD's updown, ``Factor.update_inplace``): C = ``columns`` (n, k), in
        the matrix's own row order (scikit-sparse 0.4.16 applies the fill-reducing permutation
        itself; tests/test_events.py checks this against a fresh factor). Cost grows with k and
        the rows' reach in the factor, not with n (one Gauss point of a lattice element: k = 2,
        ``fracture.events``). A supernodal factor turns simplicial at the first update (CHOLMOD's rule).
        Raises SolverError without a factor or if the downdate loses positive definiteness."""
        if self._factor is None:
            raise SolverError("update_low_rank needs a factor: call update(matrix) first")
        n = self._factor.P().shape[0]
        ready = isinstance(columns, sp.csc_matrix) and columns.dtype == np.float64
        csc = columns if ready else sp.csc_matrix(columns, dtype=np.float64)
        if csc.shape[0] != n:
            raise InputError(f"update_low_rank: columns must have {n} rows (the factor's size), got {csc.shape}")
        t0 = time.perf_counter()
        # no BLAS limit: updown does no BLAS work, and the limit's context costs more than the update
        with warnings.catch_warnings():
            warnings.simplefilter("error", self._cholmod.CholmodWarning)
            try:
                self._factor.update_inplace(csc, subtract=bool(subtract))
            except (self._cholmod.CholmodError, self._cholmod.CholmodWarning) as exc:
                raise SolverError(f"the low-rank {'downdate' if subtract else 'update'} failed ({exc})") from None
        # updown leaves an LDL^T factor and, like the simplicial factorisation, raises nothing when
        # a downdate makes the matrix indefinite (checked here: D = -3, 2, 3)
        pivots = self._factor.D()
        if not (pivots > 0).all():
            bad = int(np.flatnonzero(~(pivots > 0))[0])
            raise SolverError(
                f"the low-rank downdate left the matrix not positive definite (pivot {bad} of the LDL^T factor "
                f"is {pivots[bad]:.3g}); refactorise the changed matrix instead"
            )
        extra = self.stats.extra
        extra["low_rank_updates"] = extra.get("low_rank_updates", 0) + 1
        extra["low_rank_seconds"] = extra.get("low_rank_seconds", 0.0) + time.perf_counter() - t0


def update_low_rank(
    solver: CholmodSolver | SuperLUSolver | AMGSolver,
    columns: np.ndarray | sp.spmatrix,
    subtract: bool,
    matrix: sp.csr_matrix | None = None,
) -> bool:
    """Bring ``solver``'s factor from A to A +- C C^T (C = ``columns`` (n, k); ``subtract``: minus).
    CHOLMOD updates its factor in place (``CholmodSolver.update_low_rank``) and returns True; any
    other solver refactorises ``matrix``, the changed matrix itself, and returns False (SuperLU
    has no update). Raises SolverError naming the cause when neither is possible."""
    if isinstance(solver, CholmodSolver):
        solver.update_low_rank(columns, subtract)
        return True
    if matrix is None:
        cause = "scikit-sparse's CHOLMOD is not installed" if not cholmod_available() else "it is not CHOLMOD"
        raise SolverError(
            f"solver {solver.name!r} has no low-rank factor update ({cause}); pass the changed matrix to refactorise"
        )
    solver.update(matrix)
    return False


class SuperLUSolver:
    """Sparse LU (SciPy's SuperLU): the fallback direct solver, always available."""

    def __init__(self):
        self._lu: Any = None
        self.stats = SolverStats("superlu")

    direct = True

    @property
    def name(self) -> str:
        """The solver's name as reported in summaries."""
        return self.stats.name

    def update(self, matrix: sp.csr_matrix) -> None:
        """Factorise ``matrix`` (n, n)."""
        t0 = time.perf_counter()
        try:
            self._lu = spla.splu(matrix.tocsc())
        except RuntimeError as exc:
            raise SolverError(f"LU factorisation failed ({exc}); the matrix is singular") from None
        self.stats.factorisations += 1
        self.stats.factor_seconds += time.perf_counter() - t0

    def solve(self, rhs: np.ndarray, reference_norm: float | None = None) -> np.ndarray:
        """The solution (n,) for ``rhs`` (n,) with the last factor."""
        t0 = time.perf_counter()
        x = self._lu.solve(rhs)
        self.stats.solves += 1
        self.stats.solve_seconds += time.perf_counter() - t0
        return x


class AMGSolver:
    """Smoothed aggregation with near-nullspace ``near_nullspace`` (nf, 3), preconditioning CG
    to a relative residual ``tolerance``. ``reuse_hierarchy`` keeps the first hierarchy as the
    preconditioner of every later matrix (cheaper set-up, more iterations). ``warm_start``:
    ``solve(rhs, reference_norm)`` of a correction stops at ``tolerance`` x ``reference_norm``
    (the size of the whole problem) rather than x ``|rhs|``: a correction needs only the
    accuracy of the displacements it corrects."""

    def __init__(
        self,
        near_nullspace: np.ndarray,
        tolerance: float = 1e-10,
        max_iterations: int = 1000,
        reuse_hierarchy: bool = False,
        warm_start: bool = True,
    ):
        if not (0 < tolerance < 1):
            raise InputError(f"amg tolerance must lie in (0, 1), got {tolerance!r}")
        self._near_nullspace = near_nullspace
        self.tolerance = tolerance
        self.max_iterations = max_iterations
        self.warm_start = warm_start
        self.reuse_hierarchy = reuse_hierarchy
        self._hierarchy: Any = None
        from threadpoolctl import ThreadpoolController

        # BLAS on one thread: a small single-level hierarchy does a dense SVD per update, and
        # threaded BLAS under load made a 65-particle run 80x slower (79 s against 1 s)
        self._one_thread = OneBlasThread(ThreadpoolController())
        self._matrix = None
        self.stats = SolverStats("amg-cg")

    direct = False  # solve() always works on the last matrix given to update()

    @property
    def name(self) -> str:
        """The solver's name as reported in summaries."""
        return self.stats.name

    def update(self, matrix: sp.csr_matrix) -> None:
        """Set up the AMG hierarchy of ``matrix`` (n, n) (kept when ``reuse_hierarchy``)."""
        import pyamg

        self._matrix = matrix
        if self._hierarchy is not None and self.reuse_hierarchy:
            return
        t0 = time.perf_counter()
        with self._one_thread:
            self._hierarchy = pyamg.smoothed_aggregation_solver(
                matrix, B=self._near_nullspace, symmetry="symmetric", max_coarse=500
            )
        self.stats.factorisations += 1
        self.stats.factor_seconds += time.perf_counter() - t0

    def solve(self, rhs: np.ndarray, reference_norm: float | None = None) -> np.ndarray:
        """CG preconditioned by the hierarchy to ``tolerance`` relative residual (or, with
        ``warm_start``, to ``tolerance`` x ``reference_norm``)."""
        t0 = time.perf_counter()
        residuals: list[float] = []
        norm = np.linalg.norm(rhs)
        if norm == 0.0:
            return np.zeros_like(rhs)
        preconditioner = self._hierarchy.aspreconditioner(cycle="V")
        atol = self.tolerance * reference_norm if (self.warm_start and reference_norm) else 0.0
        with self._one_thread:
            x, info = spla.cg(
                self._matrix,
                rhs,
                rtol=self.tolerance,
                atol=atol,
                maxiter=self.max_iterations,
                M=preconditioner,
                callback=lambda xk: residuals.append(0.0),
            )
        self.stats.iterations += len(residuals)
        self.stats.solves += 1
        self.stats.solve_seconds += time.perf_counter() - t0
        if info != 0 or not np.isfinite(x).all():
            raise SolverError(
                f"AMG-preconditioned CG did not reach the relative residual "
                f"{self.tolerance:g} in {self.max_iterations} iterations"
            )
        return x


def make_solver(
    kind: SolverKind | str, n_free: int, near_nullspace: np.ndarray | None = None, **options: Any
) -> CholmodSolver | SuperLUSolver | AMGSolver:
    """A solver for a system with ``n_free`` unknowns. ``kind`` is a SolverKind or its name;
    AUTO picks CHOLMOD up to AUTO_DIRECT_LIMIT unknowns (when installed), AMG above."""
    kind = SolverKind.parse(kind)
    if kind is SolverKind.AUTO:
        kind = (
            SolverKind.CHOLMOD
            if (cholmod_available() and n_free <= AUTO_DIRECT_LIMIT)
            else (SolverKind.AMG if n_free > 20_000 else SolverKind.SUPERLU)
        )
    if kind is SolverKind.DIRECT:
        kind = SolverKind.CHOLMOD if cholmod_available() else SolverKind.SUPERLU
    if kind is SolverKind.CHOLMOD:
        if not cholmod_available():
            raise InputError(
                "solver 'cholmod' needs scikit-sparse (pip install 'latticefrac[cholmod]', "
                "with Debian's libsuitesparse-dev installed)"
            )
        return CholmodSolver(**{k: v for k, v in options.items() if k in ("reuse_analysis", "mode")})
    if kind is SolverKind.SUPERLU:
        return SuperLUSolver()
    if near_nullspace is None:
        raise InputError("solver 'amg' needs the rigid-body modes as near-nullspace")
    return AMGSolver(near_nullspace, **{k: v for k, v in options.items() if k not in ("reuse_analysis", "mode")})
