"""What the facets of a fracture run respond with (``SecantState.response``), and the check
that its numbers stay within double precision.

``SpringResponse``: the paper's springs, internal forces K u (from the Gauss-point jumps without
the matrix where possible). ``HomogeneousResponse``: E_n = E_s = E_0 plus the auxiliary stresses
of ``latticefrac.homogeneous``. ``make_response`` picks one after ``FractureProblem.model``.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from latticefrac import elastic, elements, homogeneous
from latticefrac.elements import ElementGeometry
from latticefrac.errors import InputError
from latticefrac.fracture.problem import FractureProblem
from latticefrac.homogeneous import Preconditioner
from latticefrac.vocabulary import LatticeModel

MAGNITUDE_LIMIT = 1e150
"""Forces and energies must stay below this (N, N mm) so that their squares (residual norms)
stay finite in double precision (1.8e308)."""


def check_magnitudes(problem: FractureProblem, geometry: ElementGeometry) -> None:
    """Refuse a run whose numbers would overflow double precision: the largest facet force
    E t h / L x max|target| (N) and energy (N mm) must stay below ``MAGNITUDE_LIMIT``."""
    mat = problem.material
    modulus = max(mat.normal_modulus, mat.shear_modulus)
    stiffness = modulus * float(np.max(geometry.weight_factor, initial=0.0)) * 2.0  # N/mm, per facet
    reach = float(np.max(np.abs(problem.targets), initial=0.0))
    with np.errstate(over="ignore"):
        force, energy = stiffness * reach, stiffness * reach**2 * problem.lattice.n_elements
    if not (np.isfinite(force) and np.isfinite(energy)) or max(force, energy) > MAGNITUDE_LIMIT:
        raise InputError(
            f"floating-point overflow: normal_modulus {mat.normal_modulus:g} MPa, shear_modulus "
            f"{mat.shear_modulus:g} MPa and imposed displacements up to {reach:g} mm give facet forces of "
            f"{force:.3g} N and energies of {energy:.3g} N mm, beyond what double precision squares safely "
            f"({MAGNITUDE_LIMIT:g}); check the units (mm, N, MPa)"
        )


class SpringResponse:
    """The paper's springs (``LatticeModel.SPRINGS``): internal forces K u, the paper's
    correction, and the softening law sees the facet jumps themselves."""

    def __init__(self, model: elastic.Model) -> None:
        self.model = model
        self.free = model.split.free
        # internal forces from the Gauss-point jumps, without the assembled matrix (``forces_at``);
        # platen ties condense the matrix, so a tied model keeps the matrix product
        self.matrix_free = model.tied is None

    def internal_forces(self, full: sp.csr_matrix, u: np.ndarray, ratio: np.ndarray) -> np.ndarray:
        """(3n,) N: K u with ``full`` the secant matrix of ``ratio`` (m, g)."""
        return full @ u

    def forces_at(self, jump: np.ndarray, ratio: np.ndarray) -> np.ndarray:
        """(3n,) N: the same K u from the jumps (m, g, 2) mm at u (``law_jumps``), without the
        matrix (``elements.facet_forces``); only with ``matrix_free``."""
        mat = self.model.problem.material
        return elements.facet_forces(
            self.model.geometry, self.model.problem.lattice, jump, mat.normal_modulus, mat.shear_modulus, ratio
        )

    def correct(
        self,
        linear: Preconditioner,
        full: sp.csr_matrix,
        u: np.ndarray,
        internal: np.ndarray,
        ratio: np.ndarray,
        scale: float,
    ) -> None:
        """u[free] += P^-1 (-r) in place (eq. 23), r = ``internal`` (3n,) N, P the factor ``linear``
        holds; ``scale`` (N), the force at the prescribed dofs, is the solver's reference norm."""
        u[self.free] += linear.solve(-internal[self.free], scale)

    def law_jumps(self, u: np.ndarray, ratio: np.ndarray) -> np.ndarray:
        """(m, g, 2) mm: the (normal, tangential) jumps the softening law sees at u (3n,)."""
        mat = self.model.problem.material
        jump, _ = elements.facet_jumps_and_stresses(
            self.model.geometry, self.model.problem.lattice, u, mat.normal_modulus, mat.shear_modulus
        )
        return jump

    def facet_state(self, u: np.ndarray, ratio: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        """Jumps (m, g, 2) mm, tractions (m, g, 2) MPa and the stored energy (N mm) at u and ratio:
        1/2 r (E_n w_n^2 + E_s w_s^2) / L per area."""
        mat, geometry = self.model.problem.material, self.model.geometry
        jump, stress = elements.facet_jumps_and_stresses(
            geometry, self.model.problem.lattice, u, mat.normal_modulus, mat.shear_modulus, ratio
        )
        wf = geometry.weight_factor
        stored = 0.5 * float(
            np.sum(wf * ratio * (mat.normal_modulus * jump[:, :, 0] ** 2 + mat.shear_modulus * jump[:, :, 1] ** 2))
        )
        return jump, stress, stored

    def commit(self, u: np.ndarray, ratio: np.ndarray) -> float:
        """Accept (u, ratio) as the committed state; returns the step's dissipation beyond the law
        and the path terms (N mm): none, the springs derive from a potential."""
        return 0.0


CORRECTION_TOLERANCE = 1e-8
"""Relative residual of each homogeneous correction's linear solve (GMRES, ``solve_combined``)."""


class HomogeneousResponse(SpringResponse):
    """``LatticeModel.HOMOGENEOUS``: springs E_n = E_s = E_0 plus the auxiliary normal stresses
    r p of ``latticefrac.homogeneous`` (p from the particles' stress tensors).

    Internal forces K u + f_aux(u); the correction solves K du + f_aux(du) = -r by GMRES
    preconditioned with the factor ``linear`` holds (an outdated one too: factor reuse keeps
    working); the law sees (w_eq, w_s) with w_eq = w + p L / E_0 (``equivalent_opening``), so the
    total normal traction r E_0 w_eq / L starts to soften at f_n and then follows the law.

    Energy. The auxiliary forces have no potential. With t the total traction, the work that
    reaches a Gauss point is the integral of t . dw over the path. Stored: 1/2 t . w per area,
    what unloading at frozen ratios gives back. In the variables (w_eq, w_s) the facet is the
    paper's spring, whose work splits into 1/2 t . (w_eq, w_s), the law's ``dissipated`` and the
    shear path term; the rest, -L / (2 E_0) x the integral of (t_n dp - p dt_n) per area, is the
    auxiliary dissipation, integrated exactly for t_n and p linear along each committed step. It
    vanishes while the state is loaded proportionally, is of the order of the elastic energy at
    onset (f_n^2 L / 2 E_0 per area, small against G_f) and may be negative: -0.4 % of the
    dissipated energy on the small notched panel of tests/test_homogeneous_fracture.py, whose
    balance error it brings from 1e-2 to 2.4e-3.
    """

    def __init__(self, model: elastic.Model, material: homogeneous.HomogeneousMaterial) -> None:
        super().__init__(model)
        self.matrix_free = False  # the auxiliary forces and the correction's GMRES need the matrix
        aux = homogeneous.auxiliary_geometry(model.problem.lattice, model.geometry)
        self.hm = homogeneous.HomogeneousModel(model, aux, material)
        self.committed = (np.zeros(aux.area.shape), np.zeros(aux.area.shape))  # L t_n / E_0 and p

    def internal_forces(self, full: sp.csr_matrix, u: np.ndarray, ratio: np.ndarray) -> np.ndarray:
        """(3n,) N: K u + f_aux(u) at ``ratio`` (m, g) (tied through the platens, if any)."""
        return full @ u + homogeneous.tied_auxiliary_forces(self.hm, u, ratio)

    def correct(
        self,
        linear: Preconditioner,
        full: sp.csr_matrix,
        u: np.ndarray,
        internal: np.ndarray,
        ratio: np.ndarray,
        scale: float,
    ) -> None:
        """u[free] solves K u + f_aux(u) = 0 at the free dofs, in place (``solve_combined``)."""
        homogeneous.solve_combined(self.hm, linear, full, u, np.zeros(len(u)), ratio, tolerance=CORRECTION_TOLERANCE)

    def law_jumps(self, u: np.ndarray, ratio: np.ndarray) -> np.ndarray:
        """(m, g, 2) mm: (w_eq, w_s), the normal jump replaced by ``equivalent_opening``."""
        response = homogeneous.facet_response(self.hm, u, ratio)
        jump = response.jump.copy()
        jump[..., 0] = homogeneous.equivalent_opening(self.hm, response)
        return jump

    def facet_state(self, u: np.ndarray, ratio: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        """Jumps (m, g, 2) mm, total tractions (m, g, 2) MPa and the stored energy 1/2 t . w per area (N mm)."""
        response = homogeneous.facet_response(self.hm, u, ratio)
        stored = 0.5 * float(np.sum(self.hm.aux.area * np.sum(response.total * response.jump, axis=-1)))
        return response.jump, response.total, stored

    def commit(self, u: np.ndarray, ratio: np.ndarray) -> float:
        """Accept (u, ratio) as the committed state; returns the auxiliary dissipation (N mm) of
        the step from the last committed state: -1/2 area (h0 p1 - h1 p0) summed, h = L t_n / E_0."""
        response = homogeneous.facet_response(self.hm, u, ratio)
        held, pressure = ratio * homogeneous.equivalent_opening(self.hm, response), response.pressure
        held0, pressure0 = self.committed
        self.committed = (held, pressure)
        return -0.5 * float(np.sum(self.hm.aux.area * (held0 * pressure - held * pressure0)))


def make_response(problem: FractureProblem, model: elastic.Model) -> SpringResponse:
    """The facets' response after ``problem.model``."""
    if problem.model is LatticeModel.HOMOGENEOUS:
        return HomogeneousResponse(model, problem.homogeneous_material())
    return SpringResponse(model)
