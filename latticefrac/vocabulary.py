"""The names a user types, defined once and parsed once at the boundary (CLI, TOML, Python).

``Choice`` is the base of every named option: ``SolverKind``, ``OpeningMeasure``,
``ShearCoupling``, ``LatticeModel``. Gauss-point orders are checked by ``check_gauss_points``. Importing this
module imports nothing heavy.
"""

from __future__ import annotations

import enum
import numbers
from typing import TypeVar

from latticefrac.errors import InputError

C = TypeVar("C", bound="Choice")


class Choice(enum.Enum):
    """A named option whose value is the name a user types."""

    @classmethod
    def parse(cls: type[C], value: object, field: str | None = None) -> C:
        """The member named ``value`` (a member passes through); ``InputError`` naming ``field``
        and the allowed names otherwise."""
        if isinstance(value, cls):
            return value
        try:
            return cls(str(value).strip().lower())
        except ValueError:
            names = ", ".join(str(member.value) for member in cls)
            raise InputError(f"{field or cls.field_name()} must be one of {names}, got {value!r}") from None

    @classmethod
    def field_name(cls) -> str:
        """The name a message gives the option (the parameter it is)."""
        return cls.__name__

    @classmethod
    def names(cls) -> tuple[str, ...]:
        """The allowed values, in declaration order."""
        return tuple(str(member.value) for member in cls)

    def __str__(self) -> str:
        return str(self.value)


class SolverKind(Choice):
    """The linear solver of each secant iteration (``latticefrac.solvers.make_solver``)."""

    AUTO = "auto"  # CHOLMOD up to AUTO_DIRECT_LIMIT unknowns when installed, AMG above
    DIRECT = "direct"  # CHOLMOD when installed, else SuperLU
    CHOLMOD = "cholmod"
    SUPERLU = "superlu"
    AMG = "amg"

    @classmethod
    def field_name(cls) -> str:
        """Named ``solver`` in messages."""
        return "solver"


class OpeningMeasure(Choice):
    """What the softening law's w is. TOTAL: the whole normal jump, as in the paper (eq. 22,
    w = u_hat); the traction then drops at onset from f_n to f_n exp(-f_n w0 / G_f).
    FROM_ONSET: the jump beyond the onset opening, w - w0; continuous at onset, and the area
    under the softening branch is exactly G_f."""

    TOTAL = "total"
    FROM_ONSET = "from-onset"

    @classmethod
    def field_name(cls) -> str:
        """Named ``opening`` in messages."""
        return "opening"


class ShearCoupling(Choice):
    """How the shear springs of a facet soften (``FractureProblem.shear_coupling``).

    PAPER (default, Section 4.1): the law is evaluated at kappa, the largest normal opening;
    the secant ratio r(kappa) multiplies E_n and E_s alike, so shear alone never cracks a facet
    and the energy the shear springs release as r drops (1/2 E_s w_s^2 (-dr) / L per area) comes
    on top of the law's: a facet that opens and slides dissipates more than the law's separation
    work, without bound as the slip grows.
    COUPLED (mixed mode): normal and shear degrade together through one effective opening
    w_eff = sqrt(<w_n>_+^2 + (E_s / E_n) w_s^2) (``softening.effective_opening``); kappa is the
    largest w_eff reached and the law is evaluated at it. A facet in tension stores
    1/2 r E_n w_eff^2 / L per area, so the law's ``dissipated(kappa)`` is all that normal and
    shear springs release together, at most its separation work (G_f plus the elastic part).
    Onset is then elliptical, sigma_n^2 + (E_n / E_s) tau^2 = f_n^2: shear alone cracks a facet at
    tau = f_n sqrt(E_s / E_n). What the law does not count is the normal spring's compression
    energy 1/2 E_n <-w_n>^2 (-dr) / L, released when a facet that is closed softens by slip; it
    is integrated along the step and added.

    Single-facet check (tests/test_softening.py: two particles 1 mm apart, facet 1 mm^2,
    E_n = 25 GPa, E_s = 20 GPa, f_n = 1 MPa, G_f = 0.003 N/mm, the total opening, the free
    particle moved by (1, 0.5) x lambda, free to rotate, to full separation): dissipated energy /
    (the law's separation work x area) = 1.128 (exponential), 1.151 (linear), 1.126 (bilinear),
    1.117 (fib2010) with PAPER, 1.0000 for every law with COUPLED; the energy balance error
    stays below 3e-3 in every case. On the double-edge-notched panel (100 mm, 10 mm notches,
    min_distance 2, 1670 particles, exponential law, run until the load is 2 % of the peak): peak
    73.3 N and 1.16 G_f x ligament area dissipated with COUPLED, 79.5 N and 1.65 with PAPER. Far
    in the tail (below about 2 % of the peak) COUPLED converges slowly: slip feeds the damage
    that frees more slip, and steps took 7-27 substeps and up to 2000 iterations there.
    """

    PAPER = "paper"
    COUPLED = "coupled"

    @classmethod
    def field_name(cls) -> str:
        """Named ``shear_coupling`` in messages."""
        return "shear_coupling"


class LatticeModel(Choice):
    """How the lattice gets its Poisson effect (``FractureProblem.model``).

    SPRINGS (default): the paper's springs, nu from E_s < E_n (Section 2.4); facet stresses
    scatter under a uniform strain and the first facet cracks early (about 0.6 f_n at nu = 0.2).
    HOMOGENEOUS: springs with E_n = E_s = E_0 = E / (1 + nu) plus auxiliary facet stresses from
    the particles' stress tensors (``latticefrac.homogeneous``, Asahina et al. 2017): a uniform
    strain gives the continuum's facet stresses, and the softening law acts on the total normal
    stress, so a uniform tension cracks the first facet at f_n.
    """

    SPRINGS = "springs"
    HOMOGENEOUS = "homogeneous"

    @classmethod
    def field_name(cls) -> str:
        """Named ``model`` in messages."""
        return "model"


class ControlMode(Choice):
    """How a fracture run advances: "displacement" (the imposed displacement, secant iterations;
    the default); "cmod" (indirect displacement control: a gauge's reading grows by equal
    increments, the load factor is an unknown of each step); "dissipation" (dissipation-based arc
    length: each step prescribes the energy the softening law dissipates, after an elastic
    phase under displacement control); "events" (event-by-event, sequentially linear analysis:
    each event scales the linear solution to the most critical Gauss point and lowers it one
    tooth of a saw-tooth law; no iterations). All but "displacement" follow snap-back.
    """

    DISPLACEMENT = "displacement"
    CMOD = "cmod"
    DISSIPATION = "dissipation"
    EVENTS = "events"

    @classmethod
    def field_name(cls) -> str:
        """Named ``control`` in messages."""
        return "control"


GAUSS_POINTS: tuple[int, ...] = (1, 2, 3)
"""Gauss points per facet the element supports (Gauss-Legendre orders)."""


def check_gauss_points(value: object, field: str = "gauss_points") -> int:
    """``value`` as a supported Gauss-point count, or ``InputError`` naming ``field``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or int(value) not in GAUSS_POINTS:
        raise InputError(f"{field} must be one of {', '.join(map(str, GAUSS_POINTS))}, got {value!r}")
    return int(value)
