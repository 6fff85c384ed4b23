"""Structural-element kernels (Section 2 of the paper).

Shapes: m elements, g Gauss points per facet. All arrays float64 / int64, C-contiguous.
"""

from __future__ import annotations

import numpy as np
from numba import prange

from latticefrac.kernels.options import Array, njit_parallel, njit_serial


# fmt: off
@njit_parallel
def gauss_point_geometry(
    nodes: Array, elements: Array, facets: Array, xi: Array, weights: Array, thickness: float,
    length: Array, facet_length: Array, beta: Array, alpha: Array, r1: Array, ecc: Array, b_matrix: Array,
    weight_factor: Array,
) -> None:
    # fmt: on
    """Member and Gauss-point geometry and the B-matrix of eq. (14).

    Inputs: nodes (n, 2); elements (m, 2); facets (m, 2, 2) facet end points; xi, weights (g,)
    Gauss-Legendre points and weights on [-1, 1]; thickness (scalar, out of plane).
    Outputs (written in place): length L (m,), facet_length h (m,), beta (m,) member angle to
    global x, alpha (m,) facet-normal angle to the member axis (Fig. 4), r1 and ecc (m, g) the
    axial distance from node 1 and the offset e of each Gauss point (Fig. 3), b_matrix
    (m, g, 2, 6) = B_g^{alpha beta} of eq. (14), weight_factor (m, g) = t h w_i / (2 L), so that
    eq. (18) reads K = sum_i weight_factor_i B_i^T C B_i.
    """
    m = elements.shape[0]
    ng = xi.shape[0]
    for k in prange(m):
        i = elements[k, 0]
        j = elements[k, 1]
        dx = nodes[j, 0] - nodes[i, 0]
        dy = nodes[j, 1] - nodes[i, 1]
        L = np.sqrt(dx * dx + dy * dy)
        ex0 = dx / L
        ex1 = dy / L
        # local y axis: x axis turned +90 degrees
        ey0 = -ex1
        ey1 = ex0
        px = facets[k, 0, 0]
        py = facets[k, 0, 1]
        qx = facets[k, 1, 0]
        qy = facets[k, 1, 1]
        tx = qx - px
        ty = qy - py
        h = np.sqrt(tx * tx + ty * ty)
        # facet normal, oriented from particle 1 towards particle 2
        nx = ty / h
        ny = -tx / h
        if nx * ex0 + ny * ex1 < 0.0:
            nx = -nx
            ny = -ny
        ca = nx * ex0 + ny * ex1
        sa = nx * ey0 + ny * ey1
        a = np.arctan2(sa, ca)
        b = np.arctan2(ex1, ex0)
        length[k] = L
        facet_length[k] = h
        beta[k] = b
        alpha[k] = a
        cab = np.cos(a + b)
        sab = np.sin(a + b)
        cx = 0.5 * (px + qx)
        cy = 0.5 * (py + qy)
        for g in range(ng):
            gx = cx + 0.5 * xi[g] * tx - nodes[i, 0]
            gy = cy + 0.5 * xi[g] * ty - nodes[i, 1]
            rr1 = gx * ex0 + gy * ex1
            e = gx * ey0 + gy * ey1
            rr2 = L - rr1
            r1[k, g] = rr1
            ecc[k, g] = e
            weight_factor[k, g] = thickness * h * weights[g] / (2.0 * L)
            bm = b_matrix[k, g]
            bm[0, 0] = -cab
            bm[0, 1] = -sab
            bm[0, 2] = e * ca - rr1 * sa
            bm[0, 3] = cab
            bm[0, 4] = sab
            bm[0, 5] = -e * ca - rr2 * sa
            bm[1, 0] = sab
            bm[1, 1] = -cab
            bm[1, 2] = -e * sa - rr1 * ca
            bm[1, 3] = -sab
            bm[1, 4] = cab
            bm[1, 5] = e * sa - rr2 * ca


@njit_parallel
def element_stiffness(
    b_matrix: Array,
    weight_factor: Array,
    normal_modulus: float,
    shear_modulus: float,
    secant_ratio: Array,
    element_ids: Array,
    out: Array,
) -> None:
    """Element stiffness matrices, eq. (18): K = sum_i t h w_i / (2 L) B_i^T C B_i.

    b_matrix (m, g, 2, 6), weight_factor (m, g); normal_modulus E_n and shear_modulus E_s
    (scalars, MPa); secant_ratio (m, g) multiplies both moduli at each Gauss point (fracture,
    eq. 23), or has shape (0, 0) for an undamaged lattice; element_ids (k,) the elements to
    (re)compute; out (m, 6, 6) written only at those elements.
    """
    ng = b_matrix.shape[1]
    has_ratio = secant_ratio.shape[0] > 0
    for kk in prange(element_ids.shape[0]):
        k = element_ids[kk]
        ke = out[k]
        for a in range(6):
            for b in range(6):
                ke[a, b] = 0.0
        for g in range(ng):
            scale = weight_factor[k, g]
            if has_ratio:
                scale *= secant_ratio[k, g]
            cn = scale * normal_modulus
            cs = scale * shear_modulus
            bm = b_matrix[k, g]
            for a in range(6):
                na = cn * bm[0, a]
                sa = cs * bm[1, a]
                for b in range(a, 6):
                    ke[a, b] += na * bm[0, b] + sa * bm[1, b]
        for a in range(6):
            for b in range(a + 1, 6):
                ke[b, a] = ke[a, b]


@njit_parallel
def facet_jumps_and_stresses(
    b_matrix: Array,
    length: Array,
    elements: Array,
    displacement: Array,
    normal_modulus: float,
    shear_modulus: float,
    secant_ratio: Array,
    jump: Array,
    stress: Array,
) -> None:
    """Relative displacements u_hat_g = B_g U (eq. 13) and tractions (eq. 15) at Gauss points.

    displacement (3 n,) global dofs (u, v, theta per node); length (m,) L; secant_ratio (m, g)
    or (0, 0) as in ``element_stiffness``. Outputs jump (m, g, 2) [mm] as (normal, tangential)
    and stress (m, g, 2) [MPa] = C u_hat / L.
    """
    m = elements.shape[0]
    ng = b_matrix.shape[1]
    has_ratio = secant_ratio.shape[0] > 0
    for k in prange(m):
        i = elements[k, 0]
        j = elements[k, 1]
        # scalars, not a 6-vector: an array allocated per element tripled the serial kernel's time
        u0, u1, u2 = displacement[3 * i], displacement[3 * i + 1], displacement[3 * i + 2]
        u3, u4, u5 = displacement[3 * j], displacement[3 * j + 1], displacement[3 * j + 2]
        inv_l = 1.0 / length[k]
        for g in range(ng):
            bm = b_matrix[k, g]
            wn = bm[0, 0] * u0 + bm[0, 1] * u1 + bm[0, 2] * u2 + bm[0, 3] * u3 + bm[0, 4] * u4 + bm[0, 5] * u5
            ws = bm[1, 0] * u0 + bm[1, 1] * u1 + bm[1, 2] * u2 + bm[1, 3] * u3 + bm[1, 4] * u4 + bm[1, 5] * u5
            jump[k, g, 0] = wn
            jump[k, g, 1] = ws
            r = secant_ratio[k, g] if has_ratio else 1.0
            stress[k, g, 0] = r * normal_modulus * wn * inv_l
            stress[k, g, 1] = r * shear_modulus * ws * inv_l


@njit_serial
def facet_forces(
    b_matrix: Array,
    weight_factor: Array,
    elements: Array,
    jump: Array,
    normal_modulus: float,
    shear_modulus: float,
    secant_ratio: Array,
    forces: Array,
) -> None:
    """Nodal forces of the facet springs at given jumps: f = sum_e sum_g weight_factor_g
    B_g^T C_g u_hat_g (eq. 18 times U, without assembling K), C_g = r_g diag(E_n, E_s).

    jump (m, g, 2) [mm] = B U; secant_ratio (m, g) or (0, 0) as in ``element_stiffness``.
    Output: forces (3 n,) [N], added to (the caller zeroes it). Serial: elements that share a
    node would race in a parallel scatter, and one pass over the elements is cheap.
    """
    m = elements.shape[0]
    ng = b_matrix.shape[1]
    has_ratio = secant_ratio.shape[0] > 0
    for k in range(m):
        i = 3 * elements[k, 0]
        j = 3 * elements[k, 1]
        for g in range(ng):
            scale = weight_factor[k, g]
            if has_ratio:
                scale *= secant_ratio[k, g]
            fn = scale * normal_modulus * jump[k, g, 0]
            fs = scale * shear_modulus * jump[k, g, 1]
            bm = b_matrix[k, g]
            # unrolled; each Gauss point still adds to the nodes in turn: summing an element's
            # points first changed the round-off enough to tip a symmetric bar's uniform weak
            # layer into opening unevenly (tests/test_path_following.py)
            forces[i] += bm[0, 0] * fn + bm[1, 0] * fs
            forces[i + 1] += bm[0, 1] * fn + bm[1, 1] * fs
            forces[i + 2] += bm[0, 2] * fn + bm[1, 2] * fs
            forces[j] += bm[0, 3] * fn + bm[1, 3] * fs
            forces[j + 1] += bm[0, 4] * fn + bm[1, 4] * fs
            forces[j + 2] += bm[0, 5] * fn + bm[1, 5] * fs
