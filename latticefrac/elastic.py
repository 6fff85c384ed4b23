"""Linear-elastic solve: the model is built once, then solved (and re-solved) cheaply."""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse import csgraph

from latticefrac import assembly, elements, platens
from latticefrac.checks import _show, components
from latticefrac.constraints import check_rigid_body_suppressed
from latticefrac.dofs import describe_dof, rigid_body_modes
from latticefrac.errors import SolverError, UnderConstrainedError
from latticefrac.problem import Problem
from latticefrac.solvers import SolverKind, make_solver


@dataclass(frozen=True, eq=False)
class Model:
    """Everything built once per problem: Gauss-point geometry, sparsity, free/prescribed split,
    the preallocated element matrices and CSR values, and the full and free-free CSR matrices
    that share those values (refilled in place, never rebuilt)."""

    problem: Problem
    geometry: elements.ElementGeometry
    sparsity: assembly.Sparsity
    split: assembly.Partition
    element_matrices: np.ndarray  # (m, 6, 6)
    data: np.ndarray  # (nnz,) full CSR values
    free_data: np.ndarray  # (nnz_ff,)
    full_matrix: sp.csr_matrix  # (3n, 3n) over data
    free_free_matrix: sp.csr_matrix  # (nf, nf) over free_data
    timings: dict
    tied: platens.TiedAssembly | None = None  # with platens: full_matrix, free_free_matrix are P^T K P

    def tie(self, u: np.ndarray) -> np.ndarray:
        """The displacements (3n,) with every platen slave moved rigidly with its master
        (``platens.transform``); ``u`` itself without platens."""
        return u if self.tied is None else self.tied.transform @ u

    def assemble(
        self,
        secant_ratio: np.ndarray | None = None,
        element_ids: np.ndarray | None = None,
        node_ids: np.ndarray | None = None,
    ) -> tuple[sp.csr_matrix, sp.csr_matrix]:
        """Refill element matrices (all, or element_ids) and the CSR values (all rows, or the
        rows of node_ids) in place; return the full and the free-free matrices."""
        mat = self.problem.material
        elements.element_stiffness(
            self.geometry, mat.normal_modulus, mat.shear_modulus, secant_ratio, element_ids, out=self.element_matrices
        )
        assembly.refill(self.sparsity, self.problem.lattice.elements, self.element_matrices, self.data, node_ids)
        if self.tied is not None:
            return self.tied.refill(self.data)
        self.split.gather(self.data, self.free_data)
        return self.full_matrix, self.free_free_matrix


SORT_NODES_BELOW = 32
"""``element_nodes`` sorts the element ends when 32 x their number is below the node count."""


def changed_elements(ratio: np.ndarray, assembled: np.ndarray) -> np.ndarray:
    """The elements (k,), ascending, with a Gauss point whose ratio differs between ``ratio``
    and ``assembled`` (both (m, g); NaN differs from everything): the rows where
    ``np.any(ratio != assembled, axis=1)``, found from the few differing points rather than by
    a reduction along the short axis g, which cost more than the comparison itself."""
    g = ratio.shape[1]
    points = np.flatnonzero(ratio != assembled)
    if g == 1 or len(points) == 0:
        return points
    rows = points // g
    return rows[np.concatenate(([True], rows[1:] != rows[:-1]))]


def element_nodes(connectivity: np.ndarray, ids: np.ndarray, mark: np.ndarray) -> np.ndarray:
    """The nodes (ascending, each once) of the elements ``ids`` of ``connectivity`` (m, 2):
    ``np.unique(connectivity[ids])``. ``mark`` (n,) bool, all False on entry and on return:
    the nodes are marked there and read back in one pass over the n flags, cheaper than
    np.unique's hash and sort unless the elements are few against n (then a plain sort)."""
    ends = connectivity[ids].ravel()
    if SORT_NODES_BELOW * len(ends) < len(mark):
        ends = np.sort(ends)
        first = np.ones(len(ends), dtype=bool)
        first[1:] = ends[1:] != ends[:-1]
        return ends[first]
    mark[ends] = True
    nodes = np.flatnonzero(mark)
    mark[nodes] = False
    return nodes


def build_model(problem: Problem, check: bool = True, ties: Sequence[platens.Platen] = ()) -> Model:
    """Geometry, sparsity and free/prescribed split of ``problem``, after ``check_solvable``:
    a model is only built for a problem whose stiffness matrix is regular. ``check=False`` skips
    that for a model that is only evaluated (responses to given displacements), never solved.
    ``ties``: platens (``platens.Platen``) whose slave particles follow their master rigidly;
    the model then holds K' = P^T K P, its free dofs exclude the slaves' and the reactions at the
    masters are the platens' (the check of regularity ignores the ties, which only stiffen)."""
    t = {}
    t0 = time.perf_counter()
    geometry = elements.build_element_geometry(problem.lattice, problem.gauss_points)
    t["geometry_seconds"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    if check:
        check_solvable(problem, geometry)
    t["checks_seconds"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    sparsity = assembly.build_sparsity(problem.lattice)
    platens.check_platens(ties, problem.lattice.n_nodes, problem.supports.dofs)
    held = np.concatenate([problem.supports.dofs, platens.slave_dofs(ties)])
    split = assembly.partition(sparsity, held)
    m = problem.lattice.n_elements
    data = np.zeros(sparsity.nnz)
    if ties:
        p = platens.transform(problem.lattice.nodes, ties)
        tied = platens.tied_assembly(sparsity.dof_ptr, sparsity.dof_cols, p, split.free)
        full, free_data, kff = tied.full_matrix, tied.free_data, tied.free_matrix
    else:
        tied, full, free_data = None, sparsity.matrix(data), np.zeros(len(split.gather_index))
        kff = split.free_matrix(data, out=free_data)
    t["sparsity_seconds"] = time.perf_counter() - t0
    return Model(problem, geometry, sparsity, split, np.zeros((m, 6, 6)), data, free_data, full, kff, t, tied)


def check_solvable(problem: Problem, geometry: elements.ElementGeometry) -> None:
    """Every check that the free-free stiffness matrix of ``problem`` is regular, cheapest
    and most specific first: rigid-body motions (``check_rigid_body_suppressed``), the free
    rotation with E_s = 0 (``check_shear_free_rotation``), other zero-energy modes
    (``check_zero_energy_modes``). Raises UnderConstrainedError naming the free motion."""
    lat = problem.lattice
    check_rigid_body_suppressed(lat.nodes, lat.elements, problem.supports.dofs)
    check_shear_free_rotation(problem, geometry)
    check_zero_energy_modes(problem, geometry)


def check_shear_free_rotation(problem: Problem, geometry: elements.ElementGeometry) -> None:
    """With E_s = 0 only the normal springs resist, and turning every particle of a connected
    group by the same angle without translating it opens no facet whose normal lies along its
    member (Voronoi and structured lattices; dual-mesh facets are oblique and resist it).
    Raise UnderConstrainedError naming such a group if none of its rotations is prescribed."""
    if problem.material.shear_modulus != 0:
        return
    lat = problem.lattice
    turn = np.zeros(lat.n_dofs)
    turn[2::3] = 1.0
    jump, _ = elements.facet_jumps_and_stresses(geometry, lat, turn, problem.material.normal_modulus, 0.0)
    resisting = np.abs(jump[:, :, 0]).max(axis=1) > 1e-9 * geometry.length
    count, label = components(lat.n_nodes, lat.elements)
    rotation_held = np.zeros(count, dtype=bool)
    held = problem.supports.dofs[problem.supports.dofs % 3 == 2] // 3
    rotation_held[label[held]] = True
    rotation_held[label[lat.elements[resisting, 0]]] = True
    for group in np.flatnonzero(~rotation_held):
        members = np.flatnonzero(label == group)
        where = "the whole lattice" if count == 1 else f"a group of {len(members)} particles (nodes {_show(members)})"
        raise UnderConstrainedError(
            f"shear_modulus (E_s) is 0: with normal springs only, {where} can turn as a rigid set of "
            f"particles about their own centres, and no rotation of it is prescribed. Prescribe one, "
            f"e.g. rotation of node {members[0]}, or give E_s > 0"
        )


DENSE_CHECK_DOFS = 600  # free dofs up to which every zero-energy mode is found from the eigenvalues
ZERO_ENERGY = 1e-10  # eigenvalue of the Jacobi-scaled stiffness below which a mode is free


def check_zero_energy_modes(problem: Problem, geometry: elements.ElementGeometry) -> None:
    """Raise UnderConstrainedError if the supports leave a zero-energy mode other than a
    rigid-body motion free (Table 1: with 1 Gauss point a facet resists only what moves its
    midpoint). Call after ``check_rigid_body_suppressed``.

    Three tests, all vectorised: (1) the checkerboard rotation, every particle turning by the
    same angle with alternating sign, which strains no facet whose Gauss point is the member
    midpoint (square lattices and structured quad meshes with extended boundary facets and 1
    Gauss point); (2) a particle that can move alone (its own 3 x 3 stiffness block is
    singular on its free dofs, e.g. a particle held by one member with 1 Gauss point); (3)
    for at most ``DENSE_CHECK_DOFS`` free dofs, the eigenvalues of the whole free-free matrix,
    which find any mode. Larger lattices get (1) and (2) only.
    """
    _check_checkerboard_rotation(problem, geometry)
    _check_lone_particles(problem, geometry)
    n_free = problem.lattice.n_dofs - len(problem.supports.dofs)
    if n_free <= DENSE_CHECK_DOFS:
        _check_dense(problem, geometry)


def _remedy(problem: Problem) -> str:
    if problem.gauss_points == 1:
        return "use gauss_points=2 (Table 1: 1 Gauss point leaves spurious modes), or prescribe it"
    if problem.material.shear_modulus == 0:
        return "give E_s > 0 (with normal springs only the lattice is not stable), or prescribe it"
    return "prescribe it"


def _check_checkerboard_rotation(problem: Problem, geometry: elements.ElementGeometry) -> None:
    lat = problem.lattice
    n, conn = lat.n_nodes, lat.elements
    graph = sp.coo_matrix((np.ones(len(conn)), (conn[:, 0], conn[:, 1])), shape=(n, n)).tocsr()
    count, label = components(n, conn)
    roots = np.unique(label, return_index=True)[1]
    depth = csgraph.dijkstra(graph, directed=False, indices=roots, unweighted=True, min_only=True)
    sign = np.where(depth.astype(np.int64) % 2 == 0, 1.0, -1.0)
    mode = np.zeros(lat.n_dofs)
    mode[2::3] = sign
    mat = problem.material
    jump, _ = elements.facet_jumps_and_stresses(geometry, lat, mode, mat.normal_modulus, mat.shear_modulus)
    strained = np.abs(jump[:, :, 0]).max(axis=1) > 1e-9 * geometry.length
    if mat.shear_modulus > 0:
        strained |= np.abs(jump[:, :, 1]).max(axis=1) > 1e-9 * geometry.length
    strained |= sign[conn[:, 0]] == sign[conn[:, 1]]  # not bipartite: no alternating sign
    resists = np.zeros(count, dtype=bool)
    resists[label[conn[strained, 0]]] = True
    prescribed = problem.supports.dofs
    for group in np.flatnonzero(~resists):
        members = np.flatnonzero(label == group)
        dofs = (3 * members[:, None] + np.arange(3)).ravel()
        held = np.isin(dofs, prescribed)
        if _combination_free(rigid_body_modes(lat.nodes[members]), mode[dofs], held, lat.nodes[members]):
            where = "the whole lattice" if count == 1 else f"a group of {len(members)} particles"
            raise UnderConstrainedError(
                f"zero-energy mode: in {where} every particle can turn by the same angle with alternating "
                f"sign (a checkerboard rotation, e.g. nodes {_show(members[:4])}) without straining any "
                f"facet, as each Gauss point is the midpoint of its member; {_remedy(problem)}"
            )


def _combination_free(rigid: np.ndarray, mode: np.ndarray, held: np.ndarray, nodes: np.ndarray) -> bool:
    """Whether mode + rigid @ c vanishes at the held dofs for some c (the mode is then free)."""
    if not held.any():
        return True
    scale = max(float(np.ptp(nodes, axis=0).max()), 1.0)
    a = rigid[held] * np.array([1.0, 1.0, 1.0 / scale])
    b = mode[held]
    c = np.linalg.lstsq(a, -b, rcond=None)[0]
    return bool(np.linalg.norm(a @ c + b) <= 1e-9 * np.linalg.norm(b))


def _check_lone_particles(problem: Problem, geometry: elements.ElementGeometry) -> None:
    lat = problem.lattice
    mat = problem.material
    # the diagonal particle blocks of eq. (18), theta scaled by the member length so that all
    # entries are in N/mm and the eigenvalues compare
    root = np.sqrt(
        geometry.weight_factor[:, :, None, None] * np.array([mat.normal_modulus, mat.shear_modulus])[:, None]
    )
    m = lat.n_elements
    blocks = np.zeros((lat.n_nodes, 3, 3))
    for end in (0, 1):
        a = (root * geometry.b_matrix[..., 3 * end : 3 * end + 3]).reshape(m, -1, 3)
        ke = a.transpose(0, 2, 1) @ a  # sum over Gauss points of B^T C B
        ke[:, 2, :] *= geometry.length[:, None]
        ke[:, :, 2] *= geometry.length[:, None]
        for i, j in np.ndindex(3, 3):
            blocks[:, i, j] += np.bincount(lat.elements[:, end], ke[:, i, j], minlength=lat.n_nodes)
    held_dofs = np.zeros(lat.n_dofs, dtype=bool)
    held_dofs[problem.supports.dofs] = True
    held = held_dofs.reshape(-1, 3)
    scale = np.abs(blocks).max(axis=(1, 2), keepdims=True)
    scale[scale == 0] = 1.0
    blocks[held] = 0.0
    blocks.transpose(0, 2, 1)[held] = 0.0
    # a held dof cannot move: give it a stiffness of the block's order so it is no zero eigenvalue
    blocks += np.eye(3) * held[:, :, None] * scale
    eig = np.linalg.eigvalsh(blocks)
    loose = np.flatnonzero((eig[:, 0] <= ZERO_ENERGY * eig[:, -1]) & ~held.all(axis=1))
    if len(loose):
        raise UnderConstrainedError(
            f"zero-energy mode: {len(loose)} particles can each move alone without straining any facet "
            f"(nodes {_show(loose)}; e.g. held by a single member); {_remedy(problem)}"
        )


def _check_dense(problem: Problem, geometry: elements.ElementGeometry) -> None:
    lat = problem.lattice
    mat = problem.material
    ke = elements.element_stiffness(geometry, mat.normal_modulus, mat.shear_modulus)
    sparsity = assembly.build_sparsity(lat)
    full = sparsity.matrix(assembly.refill(sparsity, lat.elements, ke, np.zeros(sparsity.nnz)))
    free = np.setdiff1d(np.arange(lat.n_dofs), problem.supports.dofs)
    if len(free) == 0:
        return
    k = full[free][:, free].toarray()
    d = np.diag(k).copy()
    if (d <= 0).any():
        d[d <= 0] = 1.0  # a dof no spring touches: its unit vector is a zero-energy mode, found below
    s = 1.0 / np.sqrt(d)
    w, v = np.linalg.eigh(k * s[:, None] * s[None, :])
    zero = np.flatnonzero(w <= ZERO_ENERGY * max(w[-1], 1e-300))
    if len(zero):
        shape = v[:, zero[0]] * s
        main = free[np.argsort(-np.abs(shape))[:4]]
        raise UnderConstrainedError(
            f"zero-energy mode: the stiffness matrix has {len(zero)} zero eigenvalue(s) beyond the rigid-body "
            f"motions; the first moves mostly {', '.join(describe_dof(x) for x in main)}; {_remedy(problem)}"
        )


@dataclass(frozen=True, eq=False)
class ElasticResult:
    """displacement (3n,) mm/rad; reactions (3n,) N or N mm, nonzero only at prescribed dofs;
    jump and stress (m, g, 2) at the Gauss points (normal, tangential), mm and MPa (None when
    not asked for);
    load: the sum of reactions over problem.loaded (N); solver statistics and timings."""

    displacement: np.ndarray
    reactions: np.ndarray
    jump: np.ndarray | None
    stress: np.ndarray | None
    load: float
    solver: dict
    timings: dict
    relative_residual: float


def solve(
    problem: Problem,
    solver: SolverKind | str = "auto",
    model: Model | None = None,
    stresses: bool = True,
    ties: Sequence[platens.Platen] = (),
    **solver_options: object,
) -> ElasticResult:
    """Solve K u = f with the prescribed displacements of ``problem.supports``.

    ``ties``: platens (``build_model``) when no ``model`` is given; the reactions at a platen's
    master dofs are then its resultant force (N) and moment about the master (N mm).

    ``stresses=False`` skips the Gauss-point jumps and stresses (``jump`` and ``stress`` are
    then None) for callers that need only displacements and reactions.

    Raises UnderConstrainedError if a rigid-body motion or another zero-energy mode is left
    free (``check_solvable``, before any factorisation), SolverError if the solver fails.
    """
    lat = problem.lattice
    if model is None:
        model = build_model(problem, ties=ties)
    elif model.problem is not problem:
        check_solvable(problem, model.geometry)
    timings = dict(model.timings)
    t0 = time.perf_counter()
    full, kff = model.assemble()
    timings["assembly_seconds"] = time.perf_counter() - t0
    free = model.split.free
    u = np.zeros(lat.n_dofs)
    u[problem.supports.dofs] = problem.supports.values
    u = model.tie(u)
    f = problem.force_vector()
    if model.tied is not None:
        f = model.tied.transform.T @ f
    rhs = f[free] - (full @ u)[free]
    near_nullspace = rigid_body_modes(lat.nodes)[free]
    linear = make_solver(solver, len(free), near_nullspace, **solver_options)
    linear.update(kff)
    u[free] = linear.solve(rhs)
    u = model.tie(u)
    if not np.isfinite(u).all():
        raise SolverError(f"solver {linear.name} returned non-finite displacements")
    internal = full @ u
    residual = np.linalg.norm(internal[free] - f[free]) / max(float(np.linalg.norm(rhs)), 1e-300)
    reactions = np.zeros(lat.n_dofs)
    reactions[problem.supports.dofs] = internal[problem.supports.dofs] - f[problem.supports.dofs]
    jump = stress = None
    if stresses:
        t0 = time.perf_counter()
        mat = problem.material
        jump, stress = elements.facet_jumps_and_stresses(model.geometry, lat, u, mat.normal_modulus, mat.shear_modulus)
        timings["stress_seconds"] = time.perf_counter() - t0
    stats = linear.stats.as_dict()
    return ElasticResult(
        u, reactions, jump, stress, float(reactions[problem.loaded].sum()), stats, timings, float(residual)
    )
