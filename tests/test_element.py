"""The structural element (eqs. 1-19) and the assembled stiffness against ``tests/reference.py``,
plus the paper's Table 1 and invariance checks."""

from __future__ import annotations

import re

import numpy as np
import pytest
import reference as ref

from latticefrac import assembly, elements, generate
from latticefrac.errors import InputError
from latticefrac.kernels.element import element_stiffness as element_stiffness_kernel
from latticefrac.kernels.options import DEFAULT_POLICY, current_policy, parallel_policy, select
from latticefrac.lattice import Lattice
from latticefrac.problem import ElasticMaterial

GAUSS = (1, 2, 3)
RTOL = 1e-12


# ----------------------------------------------------------------------------- helpers


def make_lattice(nodes, elems, facets, thickness=1.0) -> Lattice:
    return Lattice(
        np.ascontiguousarray(nodes, dtype=np.float64),
        np.ascontiguousarray(elems, dtype=np.int64),
        np.ascontiguousarray(facets, dtype=np.float64),
        float(thickness),
    )


def random_facet_lattice(seed: int, thickness: float = 1.7) -> Lattice:
    """Voronoi topology with the facets replaced by random ones: centre anywhere between 25 % and
    75 % of the member with a random offset from the axis, direction up to ~63 degrees away from
    perpendicular (never parallel), random length and random p/q order; half the elements have
    their end nodes swapped."""
    rng = np.random.default_rng(seed)
    base = generate.voronoi_lattice(generate.rectangle(5.0, 4.0), min_distance=0.7, seed=seed)
    nodes = base.nodes + rng.uniform(-0.1, 0.1, base.nodes.shape)
    elems = base.elements.copy()
    swap = rng.random(len(elems)) < 0.5
    elems[swap] = elems[swap][:, ::-1]
    x1, x2 = nodes[elems[:, 0]], nodes[elems[:, 1]]
    d = x2 - x1
    L = np.linalg.norm(d, axis=1)
    ex = d / L[:, None]
    ey = np.column_stack([-ex[:, 1], ex[:, 0]])
    m = len(elems)
    centre = x1 + rng.uniform(0.25, 0.75, m)[:, None] * d + rng.uniform(-0.3, 0.3, m)[:, None] * L[:, None] * ey
    tilt = rng.uniform(-1.1, 1.1, m)  # facet direction vs the perpendicular, rad
    s = np.cos(tilt)[:, None] * ey + np.sin(tilt)[:, None] * ex
    h = rng.uniform(0.3, 1.2, m) * L
    shift = rng.uniform(-0.3, 0.3, m) * h  # the facet centre need not be on the member
    p = centre + (shift - 0.5 * h)[:, None] * s
    q = centre + (shift + 0.5 * h)[:, None] * s
    flip = rng.random(m) < 0.5
    p[flip], q[flip] = q[flip].copy(), p[flip].copy()
    facets = np.stack([p, q], axis=1)
    return make_lattice(nodes, elems, facets, thickness)


def assembled(lat: Lattice, ke: np.ndarray) -> np.ndarray:
    pat = assembly.build_sparsity(lat)
    data = np.zeros(pat.nnz)
    assembly.refill(pat, lat.elements, ke, data)
    return pat.matrix(data).toarray()


def global_k(lat: Lattice, gp: int, En: float = 1.0, Es: float = 1.0) -> np.ndarray:
    geo = elements.build_element_geometry(lat, gp)
    return assembled(lat, elements.element_stiffness(geo, En, Es))


def rotate(lat: Lattice, phi: float, centre=(0.3, -0.2)) -> Lattice:
    c, s = np.cos(phi), np.sin(phi)
    R = np.array([[c, -s], [s, c]])
    o = np.asarray(centre)
    return make_lattice((lat.nodes - o) @ R.T + o, lat.elements, (lat.facets - o) @ R.T + o, lat.thickness)


def assert_close(actual, desired, scale=None, rtol=RTOL):
    """Elementwise closeness relative to the largest entry (entries that cancel to ~0 are
    compared on the scale of the matrix, not on their own)."""
    actual, desired = np.asarray(actual), np.asarray(desired)
    scale = np.abs(desired).max() if scale is None else scale
    np.testing.assert_allclose(actual, desired, rtol=rtol, atol=rtol * scale)


# ----------------------------------------------------------------------------- 1. stiffness


@pytest.mark.parametrize("gp", GAUSS)
@pytest.mark.parametrize("seed", [1, 2])
def test_element_and_global_stiffness_match_reference(gp, seed):
    rng = np.random.default_rng(100 + seed)
    En, Es = rng.uniform(0.5, 30.0), rng.uniform(0.5, 30.0)
    lat = random_facet_lattice(seed, thickness=rng.uniform(0.3, 3.0))
    geo = elements.build_element_geometry(lat, gp)
    ke = elements.element_stiffness(geo, En, Es)
    ke_ref = np.array(
        [
            ref.element_stiffness_ref(
                lat.nodes[a], lat.nodes[b], lat.facets[k, 0], lat.facets[k, 1], En, Es, gp, lat.thickness
            )
            for k, (a, b) in enumerate(lat.elements)
        ]
    )
    assert ke.shape == (lat.n_elements, 6, 6)
    for k in range(lat.n_elements):
        assert_close(ke[k], ke_ref[k])
    K = assembled(lat, ke)
    K_ref = ref.global_stiffness_ref(lat.nodes, lat.elements, lat.facets, En, Es, gp, lat.thickness)
    assert_close(K, K_ref)


def test_stiffness_scales_with_thickness_and_moduli():
    """K is linear in t, and E_n / E_s enter only through their own terms (eq. 18)."""
    lat = random_facet_lattice(3, thickness=1.0)
    geo1 = elements.build_element_geometry(lat, 2)
    lat2 = make_lattice(lat.nodes, lat.elements, lat.facets, 2.5)
    geo2 = elements.build_element_geometry(lat2, 2)
    k_n = elements.element_stiffness(geo1, 1.0, 0.0)
    k_s = elements.element_stiffness(geo1, 0.0, 1.0)
    assert_close(elements.element_stiffness(geo2, 3.0, 7.0), 2.5 * (3.0 * k_n + 7.0 * k_s))


# ----------------------------------------------------------------------------- 2. B matrix


@pytest.mark.parametrize("gp", GAUSS)
def test_b_matrix_is_eq14_and_reference_global_b(gp):
    lat = random_facet_lattice(4)
    geo = elements.build_element_geometry(lat, gp)
    m = lat.n_elements
    assert geo.b_matrix.shape == (m, gp, 2, 6)
    # eq. (14) from the kernel's own alpha, beta, e, r1, r2
    b14 = ref.b_matrix_eq14(geo.alpha[:, None], geo.beta[:, None], geo.ecc, geo.r1, geo.r2)
    assert_close(geo.b_matrix, b14, scale=np.abs(b14).max())
    for k, (a, b) in enumerate(lat.elements):
        x1, x2, p, q = lat.nodes[a], lat.nodes[b], lat.facets[k, 0], lat.facets[k, 1]
        loc = ref.local_quantities_ref(x1, x2, p, q, gp)
        # the local quantities themselves
        assert_close(geo.length[k], loc["L"], scale=loc["L"])
        assert_close(geo.facet_length[k], loc["h"], scale=loc["h"])
        # beta is an angle: compare modulo 2 pi
        assert abs(np.angle(np.exp(1j * (geo.beta[k] - loc["beta"])))) < 1e-12
        assert_close(geo.alpha[k], loc["alpha"], scale=1.0)
        assert_close(geo.r1[k], loc["r1"], scale=loc["L"])
        assert_close(geo.r2[k], loc["r2"], scale=loc["L"])
        assert_close(geo.ecc[k], loc["e"], scale=loc["L"])
        w = loc["weights"]
        assert_close(geo.weight_factor[k], lat.thickness * loc["h"] * w / (2.0 * loc["L"]), scale=1.0)
        # the direct global-frame B of the reference (rigid-body kinematics, no alpha/beta)
        assert_close(geo.b_matrix[k], ref.element_b_matrices_ref(x1, x2, p, q, gp), scale=loc["L"])


def test_reference_formulations_agree():
    """Guards the reference itself: eq. (14) = T_alpha B_bar T_beta (eqs. 5, 7, 11) = direct
    global kinematics, including tilted facets and offsets."""
    lat = random_facet_lattice(5)
    for k, (a, b) in enumerate(lat.elements[:30]):
        x1, x2, p, q = lat.nodes[a], lat.nodes[b], lat.facets[k, 0], lat.facets[k, 1]
        loc = ref.local_quantities_ref(x1, x2, p, q, 3)
        direct = ref.element_b_matrices_ref(x1, x2, p, q, 3)
        for i in range(3):
            args = (loc["alpha"], loc["beta"], loc["e"][i], loc["r1"][i], loc["r2"][i])
            np.testing.assert_allclose(ref.b_matrix_eq14(*args), direct[i], atol=1e-13)
            np.testing.assert_allclose(ref.b_matrix_local_product(*args), direct[i], atol=1e-13)


# ----------------------------------------------------------------------------- 3. symmetry


@pytest.mark.parametrize("gp", GAUSS)
def test_global_stiffness_symmetric(gp):
    lat = random_facet_lattice(6)
    geo = elements.build_element_geometry(lat, gp)
    ke = elements.element_stiffness(geo, 3.0, 1.3)
    for k in range(lat.n_elements):
        assert_close(ke[k], ke[k].T)
    K = assembled(lat, ke)
    assert_close(K, K.T)


# ----------------------------------------------------------------------------- 4. rigid modes


def rigid_body_modes(nodes: np.ndarray) -> np.ndarray:
    n = len(nodes)
    modes = np.zeros((3, 3 * n))
    modes[0, 0::3] = 1.0
    modes[1, 1::3] = 1.0
    modes[2, 0::3] = -nodes[:, 1]
    modes[2, 1::3] = nodes[:, 0]
    modes[2, 2::3] = 1.0
    return modes


@pytest.mark.parametrize("gp", GAUSS)
def test_rigid_body_modes_in_null_space(gp):
    lat = random_facet_lattice(7)
    K = global_k(lat, gp, 2.0, 0.7)
    norm_k = np.linalg.norm(K, 2)
    for mode in rigid_body_modes(lat.nodes):
        r = np.linalg.norm(K @ mode) / (norm_k * np.linalg.norm(mode))
        assert r < 1e-13, r
    # and a non-rigid displacement is not (the check can fail)
    strain = np.zeros(lat.n_dofs)
    strain[0::3] = lat.nodes[:, 0]
    assert np.linalg.norm(K @ strain) / (norm_k * np.linalg.norm(strain)) > 1e-3


# ----------------------------------------------------------------------------- 5. rotation


@pytest.mark.parametrize("gp", GAUSS)
def test_rotation_invariance(gp):
    rng = np.random.default_rng(8)
    phi = rng.uniform(0.3, 2 * np.pi - 0.3)
    lat = random_facet_lattice(8)
    rot = rotate(lat, phi)
    K, K_rot = global_k(lat, gp, 2.0, 0.7), global_k(rot, gp, 2.0, 0.7)
    ev, ev_rot = np.linalg.eigvalsh(K), np.linalg.eigvalsh(K_rot)
    assert_close(ev_rot, ev, rtol=1e-11)
    # the displacement field rotates with the lattice (theta unchanged); jumps do not change
    U = rng.normal(size=lat.n_dofs)
    c, s = np.cos(phi), np.sin(phi)
    U_rot = U.copy()
    U_rot[0::3] = c * U[0::3] - s * U[1::3]
    U_rot[1::3] = s * U[0::3] + c * U[1::3]
    j, _ = elements.facet_jumps_and_stresses(elements.build_element_geometry(lat, gp), lat, U, 2.0, 0.7)
    j_rot, _ = elements.facet_jumps_and_stresses(elements.build_element_geometry(rot, gp), rot, U_rot, 2.0, 0.7)
    assert_close(j_rot, j, rtol=1e-11)


# ----------------------------------------------------------------------------- 6. Table 1


def perpendicular_facet(x1, x2, h=1.0):
    x1, x2 = np.asarray(x1, float), np.asarray(x2, float)
    mid = 0.5 * (x1 + x2)
    d = (x2 - x1) / np.linalg.norm(x2 - x1)
    s = np.array([-d[1], d[0]])
    return np.array([mid - 0.5 * h * s, mid + 0.5 * h * s])


def fig7_model(name: str) -> Lattice:
    """Fig. 7: E_n = E_s = 1, r1 = r2 = h = 1, e = 0 (members of length 2, facets of length 1
    perpendicular at the member midpoints)."""
    if name == "1elm":
        nodes = [(0.0, 0.0), (2.0, 0.0)]
        elems = [(0, 1)]
    elif name == "2elm":
        nodes = [(0.0, 0.0), (2.0, 0.0), (4.0, 0.0)]
        elems = [(0, 1), (1, 2)]
    elif name == "3elm":
        nodes = [(0.0, 0.0), (2.0, 0.0), (1.0, np.sqrt(3.0))]
        elems = [(0, 1), (1, 2), (2, 0)]
    elif name == "4elm":
        nodes = [(0.0, 0.0), (2.0, 0.0), (2.0, 2.0), (0.0, 2.0)]
        elems = [(0, 1), (1, 2), (2, 3), (3, 0)]
    else:
        raise ValueError(name)
    nodes = np.array(nodes)
    facets = np.array([perpendicular_facet(nodes[a], nodes[b]) for a, b in elems])
    return make_lattice(nodes, elems, facets, 1.0)


TABLE1 = {1: {"1elm": 4, "2elm": 5, "3elm": 3, "4elm": 4}, 2: {"1elm": 3, "2elm": 3, "3elm": 3, "4elm": 3}}


def zero_eigenvalues(K: np.ndarray) -> int:
    ev = np.linalg.eigvalsh(K)
    return int(np.sum(np.abs(ev) < 1e-9 * np.abs(ev).max()))


@pytest.mark.parametrize("gp", [1, 2])
@pytest.mark.parametrize("model", ["1elm", "2elm", "3elm", "4elm"])
def test_table1_zero_eigenvalues(model, gp):
    lat = fig7_model(model)
    geo = elements.build_element_geometry(lat, gp)
    np.testing.assert_allclose(geo.length, 2.0)
    np.testing.assert_allclose(geo.facet_length, 1.0)
    np.testing.assert_allclose(geo.r1, 1.0)
    np.testing.assert_allclose(geo.r2, 1.0)
    np.testing.assert_allclose(np.mean(geo.ecc, axis=1), 0.0, atol=1e-15)
    K = global_k(lat, gp, 1.0, 1.0)
    assert zero_eigenvalues(K) == TABLE1[gp][model]
    K_ref = ref.global_stiffness_ref(lat.nodes, lat.elements, lat.facets, 1.0, 1.0, gp, 1.0)
    assert zero_eigenvalues(K_ref) == TABLE1[gp][model]


# ----------------------------------------------------------------------------- 7. jumps, stresses


@pytest.mark.parametrize("gp", GAUSS)
def test_facet_jumps_and_stresses_match_reference(gp):
    rng = np.random.default_rng(9)
    En, Es = rng.uniform(0.5, 30.0), rng.uniform(0.5, 30.0)
    lat = random_facet_lattice(9)
    U = rng.normal(size=lat.n_dofs)
    geo = elements.build_element_geometry(lat, gp)
    jump, stress = elements.facet_jumps_and_stresses(geo, lat, U, En, Es)
    assert jump.shape == stress.shape == (lat.n_elements, gp, 2)
    j_ref = ref.facet_jumps_ref(lat.nodes, lat.elements, lat.facets, U, gp)
    s_ref = ref.facet_stresses_ref(lat.nodes, lat.elements, lat.facets, U, En, Es, gp)
    assert_close(jump, j_ref, rtol=1e-11)
    assert_close(stress, s_ref, rtol=1e-11)
    # energy consistency: U^T K U = t h/2 sum w sigma . jump (eqs. 15 and 18)
    K = assembled(lat, elements.element_stiffness(geo, En, Es))
    _, w = ref.gauss_legendre(gp)
    energy = lat.thickness * np.sum(0.5 * geo.facet_length[:, None] * w[None, :] * np.sum(stress * jump, axis=2))
    np.testing.assert_allclose(U @ K @ U, energy, rtol=1e-11)


# ----------------------------------------------------------------------------- 8. threads


def test_thread_count_does_not_change_results():
    numba = pytest.importorskip("numba")
    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("numba has a single thread")
    lat = random_facet_lattice(10)
    old = numba.get_num_threads()
    results = {}
    try:
        for threads in (1, 2):
            numba.set_num_threads(threads)
            with parallel_policy(min_work=0):  # the parallel variants, small as the lattice is
                geo = elements.build_element_geometry(lat, 2)
                ke = elements.element_stiffness(geo, 2.0, 0.7)
                jump, stress = elements.facet_jumps_and_stresses(geo, lat, np.linspace(-1, 1, lat.n_dofs), 2.0, 0.7)
            results[threads] = (geo.b_matrix.copy(), ke.copy(), jump, stress)
    finally:
        numba.set_num_threads(old)
    for a, b in zip(results[1], results[2]):
        np.testing.assert_array_equal(a, b)


# ----------------------------------------------------------------------------- secant ratio


def test_secant_ratio_scales_both_moduli_per_gauss_point():
    """secant_ratio (m, g) multiplies E_n and E_s at each Gauss point (eq. 23); element_ids
    recomputes only the listed elements."""
    rng = np.random.default_rng(11)
    lat = random_facet_lattice(11)
    gp = 2
    geo = elements.build_element_geometry(lat, gp)
    ratio = rng.uniform(0.01, 1.0, (lat.n_elements, gp))
    ke = elements.element_stiffness(geo, 2.0, 0.7, secant_ratio=ratio)
    K_ref = ref.global_stiffness_ref(lat.nodes, lat.elements, lat.facets, 2.0 * ratio, 0.7 * ratio, gp, lat.thickness)
    assert_close(assembled(lat, ke), K_ref)
    U = rng.normal(size=lat.n_dofs)
    _, stress = elements.facet_jumps_and_stresses(geo, lat, U, 2.0, 0.7, secant_ratio=ratio)
    s_ref = ref.facet_stresses_ref(lat.nodes, lat.elements, lat.facets, U, 2.0 * ratio, 0.7 * ratio, gp)
    assert_close(stress, s_ref, rtol=1e-11)
    # partial update: only the listed elements change
    out = elements.element_stiffness(geo, 2.0, 0.7)
    ids = np.array([0, 5, 7], dtype=np.int64)
    elements.element_stiffness(geo, 2.0, 0.7, secant_ratio=ratio, element_ids=ids, out=out)
    untouched = np.setdiff1d(np.arange(lat.n_elements), ids)
    np.testing.assert_array_equal(out[ids], ke[ids])
    np.testing.assert_array_equal(out[untouched], elements.element_stiffness(geo, 2.0, 0.7)[untouched])


@pytest.mark.parametrize("gp", GAUSS)
def test_facet_forces_are_the_dense_reference_stiffness_times_u(gp):
    """elements.facet_forces (K U from the Gauss-point jumps, no matrix) against the dense
    reference stiffness of the same per-Gauss-point secant moduli times U, and without ratios."""
    rng = np.random.default_rng(12 + gp)
    lat = random_facet_lattice(12)
    geo = elements.build_element_geometry(lat, gp)
    ratio = rng.uniform(0.01, 1.0, (lat.n_elements, gp))
    U = rng.normal(size=lat.n_dofs)
    jump, _ = elements.facet_jumps_and_stresses(geo, lat, U, 2.0, 0.7)
    for r in (ratio, None):
        scale = np.ones_like(ratio) if r is None else r
        K_ref = ref.global_stiffness_ref(
            lat.nodes, lat.elements, lat.facets, 2.0 * scale, 0.7 * scale, gp, lat.thickness
        )
        forces = elements.facet_forces(geo, lat, jump, 2.0, 0.7, r)
        np.testing.assert_allclose(forces, K_ref @ U, rtol=0, atol=1e-11 * np.abs(K_ref @ U).max())
    with pytest.raises(InputError, match="jump"):
        elements.facet_forces(geo, lat, jump[:-1], 2.0, 0.7)


# ----------------------------------------------------------------------------- kernel variants


def test_policy_picks_the_variant_and_is_restored_after_the_block():
    import numba

    chosen = []
    with parallel_policy(min_work=10, on_select=lambda name, variant: chosen.append((name, variant))):
        assert current_policy().min_work == 10
        assert select(element_stiffness_kernel, 9) is element_stiffness_kernel.serial
        big = select(element_stiffness_kernel, 10)
        with parallel_policy(min_work=100):  # nested: only min_work changes, the hook stays
            assert select(element_stiffness_kernel, 10) is element_stiffness_kernel.serial
        assert current_policy().min_work == 10
    assert current_policy() is DEFAULT_POLICY
    many = numba.get_num_threads() > 1
    assert big is (element_stiffness_kernel.parallel if many else element_stiffness_kernel.serial)
    expected = "parallel" if many else "serial"
    assert chosen == [("element_stiffness", "serial"), ("element_stiffness", expected), ("element_stiffness", "serial")]
    with pytest.raises(ValueError, match="min_work"):
        with parallel_policy(min_work=-1):
            pass


def test_policy_is_per_thread():
    import threading

    seen = []
    with parallel_policy(min_work=0):
        worker = threading.Thread(target=lambda: seen.append(current_policy()))
        worker.start()
        worker.join()
    assert seen == [DEFAULT_POLICY]


def test_bad_arrays_are_refused_with_the_argument_named():
    lat = random_facet_lattice(12)
    m, n = lat.n_elements, lat.n_nodes
    geo = elements.build_element_geometry(lat, 2)
    with pytest.raises(InputError, match=re.escape(f"element_ids must lie in [0, {m}), got {m}")):
        elements.element_stiffness(geo, 1.0, 1.0, element_ids=np.array([0, m]))
    with pytest.raises(InputError, match="element_ids must be a 1-D integer array"):
        elements.element_stiffness(geo, 1.0, 1.0, element_ids=np.array([0.0, 1.0]))
    with pytest.raises(InputError, match=re.escape(f"secant_ratio must have shape ({m}, 2), got ({m}, 1)")):
        elements.element_stiffness(geo, 1.0, 1.0, secant_ratio=np.ones((m, 1)))
    with pytest.raises(InputError, match="out must be"):
        elements.element_stiffness(geo, 1.0, 1.0, out=np.zeros((m, 6, 6), dtype=np.float32))
    with pytest.raises(InputError, match="displacement must have shape"):
        elements.facet_jumps_and_stresses(geo, lat, np.zeros(2 * n), 1.0, 1.0)
    with pytest.raises(InputError, match="gauss_points must be one of"):
        elements.build_element_geometry(lat, 4)
    sparsity = assembly.build_sparsity(lat)
    ke = elements.element_stiffness(geo, 1.0, 1.0)
    with pytest.raises(InputError, match=re.escape(f"node_ids must lie in [0, {n}), got -1")):
        assembly.refill(sparsity, lat.elements, ke, np.zeros(sparsity.nnz), np.array([3, -1]))
    with pytest.raises(InputError, match="data must be a float64 array"):
        assembly.refill(sparsity, lat.elements, ke, np.zeros(sparsity.nnz - 1))
    with pytest.raises(InputError, match="element_matrices must have shapes"):
        assembly.refill(sparsity, lat.elements, ke[:-1], np.zeros(sparsity.nnz))
    with pytest.raises(InputError, match=re.escape(f"prescribed must lie in [0, {3 * n}), got {3 * n}")):
        assembly.partition(sparsity, np.array([0, 3 * n]))


def test_global_stiffness_dense_is_the_refilled_sparse_matrix():
    lat = random_facet_lattice(13)
    material = ElasticMaterial(3.0, 1.5)
    dense = assembly.global_stiffness_dense(lat, material, 3)
    assert dense.shape == (lat.n_dofs, lat.n_dofs)
    assert_close(dense, global_k(lat, 3, 3.0, 1.5))
    K_ref = ref.global_stiffness_ref(lat.nodes, lat.elements, lat.facets, 3.0, 1.5, 3, lat.thickness)
    assert_close(dense, K_ref)
