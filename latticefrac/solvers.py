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
import enum
import time
import warnings
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from latticefrac.errors import InputError, SolverError


class SolverKind(enum.Enum):
    AUTO = "auto"
    DIRECT = "direct"  # CHOLMOD when installed, else SuperLU
    CHOLMOD = "cholmod"
    SUPERLU = "superlu"
    AMG = "amg"

    @classmethod
    def parse(cls, value) -> "SolverKind":
        if isinstance(value, cls):
            return value
        try:
            return cls(str(value).lower())
        except ValueError:
            names = ", ".join(k.value for k in cls)
            raise InputError(f"solver must be one of {names}, got {value!r}") from None


# above this many free dofs the automatic choice is AMG: CHOLMOD needs about 3.5 GB at 2.8M
# dofs here and its factorisation grows faster than AMG's setup (../shared/docs/solvers.md)
AUTO_DIRECT_LIMIT = 3_000_000


def cholmod_available() -> bool:
    try:
        import sksparse.cholmod  # noqa: F401
    except ImportError:
        return False
    return True


@dataclass
class SolverStats:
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
        d = {k: getattr(self, k) for k in ("name", "analyses", "factorisations", "solves", "iterations",
                                           "analyse_seconds", "factor_seconds", "solve_seconds")}
        d.update(self.extra)
        return d


# below this many unknowns CHOLMOD factorises with one BLAS thread: BLAS threads that spin
# between calls competed with the Numba kernels and doubled a small fracture run's time here
SINGLE_THREAD_BLAS_BELOW = 200_000
REUSE_FACTOR_FROM = 1_000_000


class CholmodSolver:
    """Supernodal Cholesky.

    ``reuse_factor``: after a matrix update, first try CG preconditioned with the last factor
    (exact for the matrix it was made from, close for one where a few facets softened) and
    refactorise only when CG needs more than ``max_reuse_iterations`` iterations to reach the
    relative residual ``tolerance``. At 1M nodes that was 4x cheaper than refactorising after
    10 softened members (../shared/docs/solvers.md); on a 1670-particle fracture run here it
    was 1.75x slower (benchmarks/bench_fracture.py), so ``None`` (default) turns it on from
    ``REUSE_FACTOR_FROM`` unknowns only.
    ``reuse_analysis=False`` redoes the fill-reducing analysis at every factorisation (only to
    measure what its reuse saves).
    """

    def __init__(self, reuse_analysis: bool = True, reuse_factor: bool | None = None,
                 max_reuse_iterations: int = 25, tolerance: float = 1e-10):
        from sksparse import cholmod

        from threadpoolctl import ThreadpoolController

        self._cholmod = cholmod
        self._factor = None
        self._matrix = None
        self._stale = False
        self._threadpools = ThreadpoolController()  # one library scan; limits are cheap after it
        self.reuse_analysis = reuse_analysis
        self.reuse_factor = reuse_factor
        self.max_reuse_iterations = max_reuse_iterations
        self.tolerance = tolerance
        self.stats = SolverStats("cholmod", extra={"reused_factor_solves": 0})

    def _blas_limit(self, n):
        if n < SINGLE_THREAD_BLAS_BELOW:
            return self._threadpools.limit(limits=1, user_api="blas")
        return contextlib.nullcontext()

    @property
    def name(self) -> str:
        return self.stats.name

    def update(self, matrix: sp.csr_matrix) -> None:
        self._matrix = matrix
        reuse = self.reuse_factor if self.reuse_factor is not None else matrix.shape[0] >= REUSE_FACTOR_FROM
        if self._factor is None or not reuse:
            self._refactor()
        else:
            self._stale = True

    def _refactor(self) -> None:
        matrix = self._matrix
        # the matrix is symmetric: its CSR arrays read as CSC are the same matrix
        csc = sp.csc_matrix((matrix.data, matrix.indices, matrix.indptr), shape=matrix.shape)
        with warnings.catch_warnings(), self._blas_limit(matrix.shape[0]):
            warnings.simplefilter("error", self._cholmod.CholmodWarning)
            try:
                if self._factor is None or not self.reuse_analysis:
                    t0 = time.perf_counter()
                    self._factor = self._cholmod.analyze(csc, mode="supernodal")
                    self.stats.analyses += 1
                    self.stats.analyse_seconds += time.perf_counter() - t0
                t0 = time.perf_counter()
                self._factor.cholesky_inplace(csc)
            except (self._cholmod.CholmodNotPositiveDefiniteError, self._cholmod.CholmodWarning) as exc:
                raise SolverError(f"the stiffness matrix is not positive definite ({exc}); "
                                  "a mechanism or a floating part remains") from None
        self._stale = False
        self.stats.factorisations += 1
        self.stats.factor_seconds += time.perf_counter() - t0

    def solve(self, rhs: np.ndarray, x0: np.ndarray | None = None) -> np.ndarray:
        t0 = time.perf_counter()
        with self._blas_limit(len(rhs)):
            # decisions depend on iteration counts only, never on timings: runs stay repeatable
            x = self._preconditioned(rhs, x0) if self._stale else None
            if x is None:
                if self._stale:
                    self._refactor()
                x = self._factor(rhs)
        self.stats.solves += 1
        self.stats.solve_seconds += time.perf_counter() - t0
        return x

    def _preconditioned(self, rhs, x0):
        """CG on the current matrix preconditioned by the last factor; None if too slow."""
        if not np.any(rhs):
            return np.zeros_like(rhs)
        n = len(rhs)
        factor = self._factor
        preconditioner = spla.LinearOperator((n, n), matvec=lambda v: factor(v), dtype=np.float64)
        count = [0]

        def tick(_):
            count[0] += 1

        x, info = spla.cg(self._matrix, rhs, x0=factor(rhs) if x0 is None else x0, rtol=self.tolerance,
                          maxiter=self.max_reuse_iterations, M=preconditioner, callback=tick)
        self.stats.iterations += count[0]
        if info != 0 or not np.isfinite(x).all():
            return None
        self.stats.extra["reused_factor_solves"] += 1
        return x


class SuperLUSolver:
    def __init__(self):
        self._lu = None
        self.stats = SolverStats("superlu")

    @property
    def name(self) -> str:
        return self.stats.name

    def update(self, matrix: sp.csr_matrix) -> None:
        t0 = time.perf_counter()
        try:
            self._lu = spla.splu(matrix.tocsc())
        except RuntimeError as exc:
            raise SolverError(f"LU factorisation failed ({exc}); the matrix is singular") from None
        self.stats.factorisations += 1
        self.stats.factor_seconds += time.perf_counter() - t0

    def solve(self, rhs, x0=None):
        t0 = time.perf_counter()
        x = self._lu.solve(rhs)
        self.stats.solves += 1
        self.stats.solve_seconds += time.perf_counter() - t0
        return x


class AMGSolver:
    """Smoothed aggregation with near-nullspace ``near_nullspace`` (nf, 3), preconditioning CG
    to a relative residual ``tolerance``. ``reuse_hierarchy`` keeps the first hierarchy as the
    preconditioner of every later matrix (cheaper set-up, more iterations)."""

    def __init__(self, near_nullspace: np.ndarray, tolerance: float = 1e-10, max_iterations: int = 1000,
                 reuse_hierarchy: bool = False, warm_start: bool = True):
        if not (0 < tolerance < 1):
            raise InputError(f"amg tolerance must lie in (0, 1), got {tolerance!r}")
        self._near_nullspace = near_nullspace
        self.tolerance = tolerance
        self.max_iterations = max_iterations
        self.reuse_hierarchy = reuse_hierarchy
        self.warm_start = warm_start
        self._hierarchy = None
        from threadpoolctl import ThreadpoolController

        # BLAS on one thread: a small single-level hierarchy does a dense SVD per update, and
        # threaded BLAS under load made a 65-particle run 80x slower (79 s against 1 s)
        self._threadpools = ThreadpoolController()
        self._matrix = None
        self.stats = SolverStats("amg-cg")

    @property
    def name(self) -> str:
        return self.stats.name

    def update(self, matrix: sp.csr_matrix) -> None:
        import pyamg

        self._matrix = matrix
        if self._hierarchy is not None and self.reuse_hierarchy:
            return
        t0 = time.perf_counter()
        with self._threadpools.limit(limits=1, user_api="blas"):
            self._hierarchy = pyamg.smoothed_aggregation_solver(matrix, B=self._near_nullspace,
                                                                symmetry="symmetric", max_coarse=500)
        self.stats.factorisations += 1
        self.stats.factor_seconds += time.perf_counter() - t0

    def solve(self, rhs, x0=None):
        t0 = time.perf_counter()
        residuals: list[float] = []
        norm = np.linalg.norm(rhs)
        if norm == 0.0:
            return np.zeros_like(rhs)
        preconditioner = self._hierarchy.aspreconditioner(cycle="V")
        with self._threadpools.limit(limits=1, user_api="blas"):
            x, info = spla.cg(self._matrix, rhs, x0=x0 if self.warm_start else None, rtol=self.tolerance,
                              maxiter=self.max_iterations, M=preconditioner,
                              callback=lambda xk: residuals.append(0.0))
        self.stats.iterations += len(residuals)
        self.stats.solves += 1
        self.stats.solve_seconds += time.perf_counter() - t0
        if info != 0 or not np.isfinite(x).all():
            raise SolverError(f"AMG-preconditioned CG did not reach the relative residual "
                              f"{self.tolerance:g} in {self.max_iterations} iterations")
        return x


def make_solver(kind, n_free: int, near_nullspace: np.ndarray | None = None, **options):
    """A solver for a system with ``n_free`` unknowns. ``kind`` is a SolverKind or its name;
    AUTO picks CHOLMOD up to AUTO_DIRECT_LIMIT unknowns (when installed), AMG above."""
    kind = SolverKind.parse(kind)
    if kind is SolverKind.AUTO:
        kind = SolverKind.CHOLMOD if (cholmod_available() and n_free <= AUTO_DIRECT_LIMIT) else (
            SolverKind.AMG if n_free > 20_000 else SolverKind.SUPERLU)
    if kind is SolverKind.DIRECT:
        kind = SolverKind.CHOLMOD if cholmod_available() else SolverKind.SUPERLU
    if kind is SolverKind.CHOLMOD:
        if not cholmod_available():
            raise InputError("solver 'cholmod' needs scikit-sparse (pip install 'latticefrac[cholmod]', "
                             "with Debian's libsuitesparse-dev installed)")
        return CholmodSolver(**{k: v for k, v in options.items()
                                if k in ("reuse_analysis", "reuse_factor", "max_reuse_iterations", "tolerance")})
    if kind is SolverKind.SUPERLU:
        return SuperLUSolver()
    if near_nullspace is None:
        raise InputError("solver 'amg' needs the rigid-body modes as near-nullspace")
    return AMGSolver(near_nullspace, **{k: v for k, v in options.items()
                                        if k not in ("reuse_analysis", "reuse_factor", "max_reuse_iterations")})
