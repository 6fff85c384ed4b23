"""Per-element Gauss-point geometry, element stiffness and facet jumps (Section 2 of the paper).

The Python layer over ``latticefrac.kernels.element``: it checks shapes, dtypes and index
ranges (a kernel would read or write out of bounds instead of failing), allocates the outputs
and picks the kernel variant with ``select(kernel, work)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from latticefrac.errors import InputError
from latticefrac.kernels.element import element_stiffness as element_stiffness_kernel
from latticefrac.kernels.element import facet_forces as facet_forces_kernel
from latticefrac.kernels.element import facet_jumps_and_stresses as facet_jumps_and_stresses_kernel
from latticefrac.kernels.element import gauss_point_geometry
from latticefrac.kernels.options import select
from latticefrac.lattice import Lattice
from latticefrac.vocabulary import GAUSS_POINTS, check_gauss_points

SUPPORTED_GAUSS_POINTS = GAUSS_POINTS
NO_SECANT_RATIO = np.zeros((0, 0))


def gauss_legendre(points: int) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre points xi (g,) and weights w (g,) on [-1, 1] (weights sum to 2, eq. 18).

    Raises InputError unless ``points`` is one of ``SUPPORTED_GAUSS_POINTS``.
    """
    points = check_gauss_points(points)
    xi, w = np.polynomial.legendre.leggauss(points)
    return np.ascontiguousarray(xi), np.ascontiguousarray(w)


def as_index_array(name: str, values: np.ndarray | list[int], size: int) -> np.ndarray:
    """``values`` as a C-contiguous int64 array (k,) of indices into a range of ``size``.

    Raises InputError naming ``name`` if it is not one-dimensional, not integer, or holds an
    index outside [0, size).
    """
    ids = np.asarray(values)
    if ids.ndim != 1 or not (ids.size == 0 or np.issubdtype(ids.dtype, np.integer)):
        raise InputError(f"{name} must be a 1-D integer array, got shape {ids.shape} of {ids.dtype}")
    if ids.size and (ids.min() < 0 or ids.max() >= size):
        bad = ids[(ids < 0) | (ids >= size)][0]
        raise InputError(f"{name} must lie in [0, {size}), got {int(bad)}")
    return np.ascontiguousarray(ids, dtype=np.int64)


def as_float_array(name: str, values: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
    """``values`` as a C-contiguous float64 array of exactly ``shape``.

    Raises InputError naming ``name`` and the shape it got otherwise.
    """
    if (
        type(values) is np.ndarray
        and values.dtype == np.float64
        and values.shape == shape
        and values.flags.c_contiguous
    ):
        return values  # the secant iteration's own arrays: skip the dtype checks
    a = np.asarray(values)
    if a.shape != shape:
        raise InputError(f"{name} must have shape {shape}, got {a.shape}")
    if not (np.issubdtype(a.dtype, np.floating) or np.issubdtype(a.dtype, np.integer)):
        raise InputError(f"{name} must be numeric, got {a.dtype}")
    return np.ascontiguousarray(a, dtype=np.float64)


def _secant_ratio(secant_ratio: np.ndarray | None, shape: tuple[int, int]) -> np.ndarray:
    return NO_SECANT_RATIO if secant_ratio is None else as_float_array("secant_ratio", secant_ratio, shape)


@dataclass(frozen=True, eq=False)
class ElementGeometry:
    """Geometry of every element at its Gauss points (m elements, g points).

    length L (m,) [mm], facet_length h (m,) [mm], beta (m,) member angle to global x and alpha
    (m,) facet-normal angle to the member axis (Fig. 4) [rad]; r1, ecc (m, g) [mm] axial
    distance from node 1 and offset e of each Gauss point (Fig. 3); b_matrix (m, g, 2, 6) of
    eq. (14); weight_factor (m, g) = t h w_i / (2 L) [mm] of eq. (18).
    """

    gauss_points: int
    length: np.ndarray
    facet_length: np.ndarray
    beta: np.ndarray
    alpha: np.ndarray
    r1: np.ndarray
    ecc: np.ndarray
    b_matrix: np.ndarray
    weight_factor: np.ndarray

    @property
    def r2(self) -> np.ndarray:
        """(m, g) [mm] axial distance of each Gauss point from node 2, L - r1 (Fig. 3)."""
        return self.length[:, None] - self.r1


def build_element_geometry(lattice: Lattice, gauss_points: int = 2) -> ElementGeometry:
    """The Gauss-point geometry and B-matrices (eq. 14) of every element of ``lattice``.

    gauss_points g: 1, 2 or 3 Gauss-Legendre points per facet (InputError otherwise).
    Returns arrays of m = lattice.n_elements rows (see ``ElementGeometry``).
    """
    xi, w = gauss_legendre(gauss_points)
    m, g = lattice.n_elements, gauss_points
    out = dict(
        length=np.empty(m),
        facet_length=np.empty(m),
        beta=np.empty(m),
        alpha=np.empty(m),
        r1=np.empty((m, g)),
        ecc=np.empty((m, g)),
        b_matrix=np.empty((m, g, 2, 6)),
        weight_factor=np.empty((m, g)),
    )
    # the dict's order is the kernel's order of outputs
    select(gauss_point_geometry, m)(
        lattice.nodes,
        lattice.elements,
        lattice.facets,
        xi,
        w,
        float(lattice.thickness),
        *out.values(),
    )
    return ElementGeometry(gauss_points=g, **out)


def element_stiffness(
    geometry: ElementGeometry,
    normal_modulus: float,
    shear_modulus: float,
    secant_ratio: np.ndarray | None = None,
    element_ids: np.ndarray | None = None,
    out: np.ndarray | None = None,
) -> np.ndarray:
    """Element stiffness matrices of eq. (18), (m, 6, 6) in N/mm, global dofs (u, v, theta) x 2.

    normal_modulus E_n, shear_modulus E_s [MPa]; secant_ratio (m, g) scales both moduli per
    Gauss point (fracture, eq. 23; None: undamaged); element_ids (k,) the elements to compute
    (None: all); out (m, 6, 6) float64 written only at those elements (None: a new zero array).
    Raises InputError for a wrong shape or an element id out of range.
    """
    m, g = geometry.r1.shape
    if out is None:
        out = np.zeros((m, 6, 6))
    elif out.shape != (m, 6, 6) or out.dtype != np.float64 or not out.flags.c_contiguous:
        raise InputError(f"out must be a C-contiguous float64 array of shape {(m, 6, 6)}, got {out.shape} {out.dtype}")
    ids = np.arange(m, dtype=np.int64) if element_ids is None else as_index_array("element_ids", element_ids, m)
    select(element_stiffness_kernel, len(ids))(
        geometry.b_matrix,
        geometry.weight_factor,
        float(normal_modulus),
        float(shear_modulus),
        _secant_ratio(secant_ratio, (m, g)),
        ids,
        out,
    )
    return out


def facet_jumps_and_stresses(
    geometry: ElementGeometry,
    lattice: Lattice,
    displacement: np.ndarray,
    normal_modulus: float,
    shear_modulus: float,
    secant_ratio: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-point relative displacements u_hat = B U (eq. 13) and tractions (eq. 15).

    displacement (3 n,) [mm, rad] global dofs; moduli [MPa]; secant_ratio (m, g) or None as in
    ``element_stiffness``. Returns jump (m, g, 2) [mm] and stress (m, g, 2) [MPa], component 0
    normal to the facet, 1 tangential. Raises InputError for a wrong shape.
    """
    m, g = geometry.r1.shape
    u = as_float_array("displacement", displacement, (3 * lattice.n_nodes,))
    if lattice.n_elements != m:
        raise InputError(f"lattice has {lattice.n_elements} elements, the geometry {m}")
    jump = np.empty((m, g, 2))
    stress = np.empty((m, g, 2))
    select(facet_jumps_and_stresses_kernel, m)(
        geometry.b_matrix,
        geometry.length,
        lattice.elements,
        u,
        float(normal_modulus),
        float(shear_modulus),
        _secant_ratio(secant_ratio, (m, g)),
        jump,
        stress,
    )
    return jump, stress


def facet_forces(
    geometry: ElementGeometry,
    lattice: Lattice,
    jump: np.ndarray,
    normal_modulus: float,
    shear_modulus: float,
    secant_ratio: np.ndarray | None = None,
) -> np.ndarray:
    """Nodal forces (3 n,) [N] of the facet springs at the Gauss-point jumps ``jump`` (m, g, 2)
    [mm] (``facet_jumps_and_stresses`` of some U): K U of eq. (18) without the matrix, with
    ``secant_ratio`` (m, g) or None as in ``element_stiffness``. Raises InputError for a wrong shape."""
    m, g = geometry.r1.shape
    if lattice.n_elements != m:
        raise InputError(f"lattice has {lattice.n_elements} elements, the geometry {m}")
    forces = np.zeros(3 * lattice.n_nodes)
    facet_forces_kernel(
        geometry.b_matrix,
        geometry.weight_factor,
        lattice.elements,
        as_float_array("jump", jump, (m, g, 2)),
        float(normal_modulus),
        float(shear_modulus),
        _secant_ratio(secant_ratio, (m, g)),
        forces,
    )
    return forces
