"""Softening laws of the facet normal traction (Section 4.1), as frozen dataclasses.

A law gives the envelope traction sigma(w) for openings w beyond the onset opening w0 (the
opening at which the elastic traction E_n w / L reaches the strength, eq. 21), and the
energy per facet area dissipated when the largest opening reached is kappa. Damage is of the
secant type (eq. 23): unloading and reloading follow the secant to the origin. To add a law,
subclass ``SofteningLaw``, give ``envelope``, ``work_to`` (the integral of the envelope) and
``critical_opening``, and register it in ``LAWS`` (and its name in ``scenes.params.LAW_NAMES``).

The laws (f = f_n, G = G_f; x is the law's opening measure, ``OpeningMeasure``):

==============  ====================================================  ===============================
name            sigma(x) / f                                          knee; x at zero traction
==============  ====================================================  ===============================
exponential     exp(-f x / G), eq. (22), the paper's                  none; never zero
linear          1 - x / w_c                                           none; w_c = 2 G / f
bilinear        Petersson (1981): from 1 to 1/3 at w1, then to 0      w1 = 0.8 G / f; w_c = 3.6 G / f
fib2010         fib Model Code 2010: from 1 to 0.2 at w1, then to 0   w1 = G / f; w_c = 5 G / f
==============  ====================================================  ===============================

Each has area G under sigma(x) from x = 0 to infinity. With ``opening="from-onset"`` (x = w - w0)
the branch starts at f and its area is exactly G_f; with the paper's ``opening="total"`` (x = w,
the whole normal jump) the branch starts at w0 = f L / E_n, so the traction drops at onset from f
to sigma(w0) and the branch's area is G_f minus the part of the law below w0 (what
``work_to(inf, w0)`` returns); a facet that separates fully then dissipates
``separation_work(w0)`` = f w0 / 2 + ``work_to(inf, w0)``, the elastic energy at onset plus the
branch. That is the single-facet energy check (tests/test_softening.py): two particles 1 mm
apart sharing a 1 mm^2 facet (E_n = 25 GPa, f_n = 1 MPa, G_f = 0.003 N/mm, w0 = 4e-5 mm) pulled
apart to full separation, 40 steps up to 2 w0 and 400 beyond. The dissipated energy equals
separation_work x area to 5e-7 for every law; the external work (the trapezoid of the load
curve) and the largest energy balance error of any step:

=============  =====================  =====================
law            total                  from-onset
=============  =====================  =====================
exponential    +1.4e-4, 6.6e-4        +1.5e-4, 1.5e-4
linear         -8e-7, 3.3e-4          +1.4e-6, 1.2e-6
bilinear       +4.8e-6, 5.6e-4        +8.7e-6, 1.5e-5
fib2010        +1.3e-5, 5.3e-4        +1.5e-5, 2.4e-5
=============  =====================  =====================

(each cell: external work / (separation work x area) - 1, then the balance error, which peaks
at the onset step of the total opening, where the traction drops.)

How shear enters (``vocabulary.ShearCoupling``, ``FractureProblem.shear_coupling``) is not part
of the law: "paper" evaluates the law at the normal opening and lets the shear springs release
energy besides; "coupled" evaluates it at ``effective_opening`` and bounds the whole release.

Units: strength MPa, fracture energy N/mm, openings mm.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from latticefrac.errors import InputError
from latticefrac.vocabulary import OpeningMeasure


def _check_positive(name: str, value: object) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value) or value <= 0:
        raise InputError(f"{name} must be a positive number, got {value!r}")


@dataclass(frozen=True)
class SofteningLaw:
    """The base of every law: f_n (MPa), G_f (N/mm) and the opening measure of the law's w.
    Openings w, w0 and kappa are in mm and broadcast against each other; ``strength`` (MPa,
    broadcast against w) replaces f_n where elements are weaker or stronger, ``toughness``
    (N/mm, broadcast likewise) replaces G_f (a random field of both: ``latticefrac.fields``)."""

    tensile_strength: float  # f_n, MPa
    fracture_energy: float  # G_f, N/mm
    opening: OpeningMeasure = OpeningMeasure.TOTAL

    def __post_init__(self) -> None:
        _check_positive("tensile_strength", self.tensile_strength)
        _check_positive("fracture_energy", self.fracture_energy)
        object.__setattr__(self, "opening", OpeningMeasure.parse(self.opening))

    def _measure(self, w: Any, w0: Any) -> Any:
        return w - w0 if self.opening is OpeningMeasure.FROM_ONSET else w

    def _shift(self, w0: ArrayLike) -> Any:
        """Where the law's x = 0 lies on the jump axis (mm)."""
        return w0 if self.opening is OpeningMeasure.FROM_ONSET else 0.0

    def envelope(
        self, w: ArrayLike, w0: ArrayLike, strength: ArrayLike | None = None, toughness: ArrayLike | None = None
    ) -> np.ndarray:
        """Traction (MPa) on the softening branch at opening w >= w0."""
        raise NotImplementedError

    def work_to(
        self, w: ArrayLike, w0: ArrayLike, strength: ArrayLike | None = None, toughness: ArrayLike | None = None
    ) -> np.ndarray:
        """Integral of the envelope from w0 to w (N/mm)."""
        raise NotImplementedError

    def _strength(self, strength: ArrayLike | None) -> Any:
        return self.tensile_strength if strength is None else strength

    def _toughness(self, toughness: ArrayLike | None) -> Any:
        return self.fracture_energy if toughness is None else toughness

    def dissipated(
        self, kappa: ArrayLike, w0: ArrayLike, strength: ArrayLike | None = None, toughness: ArrayLike | None = None
    ) -> np.ndarray:
        """Energy per facet area (N/mm) dissipated in the normal spring when the largest opening
        reached is kappa: the work along the envelope minus what the secant still stores."""
        kappa = np.asarray(kappa, dtype=float)
        cracked = kappa > w0
        k = np.where(cracked, kappa, w0)
        work = 0.5 * self._strength(strength) * w0 + self.work_to(k, w0, strength, toughness)
        stored = 0.5 * self.envelope(k, w0, strength, toughness) * k
        return np.where(cracked, work - stored, 0.0)

    def separation_work(
        self, w0: ArrayLike, strength: ArrayLike | None = None, toughness: ArrayLike | None = None
    ) -> np.ndarray:
        """Work per area (N/mm) to open a facet fully: the elastic branch plus the whole
        softening branch."""
        return 0.5 * self._strength(strength) * w0 + self.work_to(np.inf, w0, strength, toughness)

    def critical_opening(self, w0: ArrayLike, fraction: float = 1e-6) -> Any:
        """Opening (mm) at which the traction has fallen to ``fraction`` of the strength f_n."""
        raise NotImplementedError


@dataclass(frozen=True)
class ExponentialSoftening(SofteningLaw):
    """sigma(w) = f_n exp(-f_n w / G_f), eq. (22)."""

    def envelope(
        self, w: ArrayLike, w0: ArrayLike, strength: ArrayLike | None = None, toughness: ArrayLike | None = None
    ) -> np.ndarray:
        """Traction (MPa) at opening w >= w0, eq. (22)."""
        f, g = self._strength(strength), self._toughness(toughness)
        return f * np.exp(-f * self._measure(np.asarray(w, dtype=float), w0) / g)

    def work_to(
        self, w: ArrayLike, w0: ArrayLike, strength: ArrayLike | None = None, toughness: ArrayLike | None = None
    ) -> np.ndarray:
        """Integral of the envelope from w0 to w (N/mm)."""
        f, g = self._strength(strength), self._toughness(toughness)
        a = np.exp(-f * self._measure(w0, w0) / g)
        b = np.exp(-f * self._measure(np.asarray(w, dtype=float), w0) / g)
        return g * (a - b)

    def critical_opening(self, w0: ArrayLike, fraction: float = 1e-6) -> Any:
        """Opening (mm) at which exp(-f_n x / G_f) = ``fraction``."""
        return self._shift(w0) - self.fracture_energy / self.tensile_strength * np.log(fraction)


@dataclass(frozen=True)
class LinearSoftening(SofteningLaw):
    """sigma(w) = f_n (1 - w / w_c), w_c = 2 G_f / f_n, zero beyond w_c."""

    def envelope(
        self, w: ArrayLike, w0: ArrayLike, strength: ArrayLike | None = None, toughness: ArrayLike | None = None
    ) -> np.ndarray:
        """Traction (MPa) at opening w >= w0."""
        f = self._strength(strength)
        wc = 2.0 * self._toughness(toughness) / f
        return f * np.clip(1.0 - self._measure(np.asarray(w, dtype=float), w0) / wc, 0.0, None)

    def work_to(
        self, w: ArrayLike, w0: ArrayLike, strength: ArrayLike | None = None, toughness: ArrayLike | None = None
    ) -> np.ndarray:
        """Integral of the envelope from w0 to w (N/mm)."""
        f = self._strength(strength)
        wc = 2.0 * self._toughness(toughness) / f

        def primitive(x: np.ndarray) -> np.ndarray:
            x = np.clip(self._measure(x, w0), None, wc)
            return f * (x - 0.5 * x * x / wc)

        return primitive(np.asarray(w, dtype=float)) - primitive(np.asarray(w0, dtype=float))

    def critical_opening(self, w0: ArrayLike, fraction: float = 1e-6) -> Any:
        """Opening (mm) at which the traction is zero (below any ``fraction``)."""
        return self._shift(w0) + 2.0 * self.fracture_energy / self.tensile_strength


@dataclass(frozen=True)
class BilinearSoftening(SofteningLaw):
    """Two straight branches: sigma falls from f_n at x = 0 to the knee (knee_stress f_n at
    x = w1 = knee_opening G_f / f_n), then to zero at w_c, chosen so that the area under the
    whole law is G_f exactly: w_c = w1 + (2 G_f / f_n - w1 (1 + knee_stress)) / knee_stress.

    knee_stress: the traction at the knee as a fraction of f_n, in (0, 1); knee_opening: w1 in
    units of G_f / f_n, > 0 and below 2 / (1 + knee_stress) (else the first branch alone holds
    more than G_f). Both are relative so that a weaker element (``strength``) keeps the shape and
    G_f. The defaults are Petersson's (1981): knee at f_n / 3 and 0.8 G_f / f_n, w_c = 3.6 G_f / f_n;
    ``LAWS["fib2010"]`` is the fib Model Code 2010 shape (0.2 f_n at G_f / f_n, w_c = 5 G_f / f_n).
    """

    knee_stress: float = 1.0 / 3.0
    knee_opening: float = 0.8

    def __post_init__(self) -> None:
        super().__post_init__()
        _check_positive("knee_stress", self.knee_stress)
        _check_positive("knee_opening", self.knee_opening)
        if self.knee_stress >= 1.0:
            raise InputError(f"knee_stress must lie in (0, 1) (a fraction of f_n), got {self.knee_stress!r}")
        if self.knee_opening * (1.0 + self.knee_stress) >= 2.0:
            raise InputError(
                f"knee_opening must be below 2 / (1 + knee_stress) = {2.0 / (1.0 + self.knee_stress):.4g} "
                f"(units of G_f / f_n; else the first branch holds more than G_f), got {self.knee_opening!r}"
            )

    @property
    def critical_ratio(self) -> float:
        """w_c in units of G_f / f_n."""
        s, k = self.knee_stress, self.knee_opening
        return k + (2.0 - k * (1.0 + s)) / s

    def _branches(self, f: Any, g: Any = None) -> tuple[Any, Any]:
        """w1 and w_c (mm) for strength f (and toughness g, N/mm; None: G_f)."""
        unit = self._toughness(g) / f
        return self.knee_opening * unit, self.critical_ratio * unit

    def envelope(
        self, w: ArrayLike, w0: ArrayLike, strength: ArrayLike | None = None, toughness: ArrayLike | None = None
    ) -> np.ndarray:
        """Traction (MPa) at opening w >= w0."""
        f = self._strength(strength)
        w1, wc = self._branches(f, toughness)
        x = self._measure(np.asarray(w, dtype=float), w0)
        s = self.knee_stress
        first = 1.0 - (1.0 - s) * x / w1
        second = s * np.clip((wc - x) / (wc - w1), 0.0, None)
        return f * np.where(x < w1, first, second)

    def work_to(
        self, w: ArrayLike, w0: ArrayLike, strength: ArrayLike | None = None, toughness: ArrayLike | None = None
    ) -> np.ndarray:
        """Integral of the envelope from w0 to w (N/mm)."""
        f = self._strength(strength)
        w1, wc = self._branches(f, toughness)
        s = self.knee_stress

        def primitive(w_: np.ndarray) -> np.ndarray:
            x = self._measure(w_, w0)
            a = np.clip(x, None, w1)  # along the first branch
            b = np.clip(x, w1, wc) - w1  # along the second
            return f * (a - 0.5 * (1.0 - s) * a * a / w1 + s * (b - 0.5 * b * b / (wc - w1)))

        return primitive(np.asarray(w, dtype=float)) - primitive(np.asarray(w0, dtype=float))

    def critical_opening(self, w0: ArrayLike, fraction: float = 1e-6) -> Any:
        """Opening (mm) at which the traction is zero (below any ``fraction``)."""
        return self._shift(w0) + self._branches(self.tensile_strength)[1]


def _fib2010(
    tensile_strength: float, fracture_energy: float, opening: OpeningMeasure | str = OpeningMeasure.TOTAL
) -> BilinearSoftening:
    return BilinearSoftening(tensile_strength, fracture_energy, OpeningMeasure.parse(opening), 0.2, 1.0)


LAWS: dict[str, Callable[..., SofteningLaw]] = {
    "exponential": ExponentialSoftening,
    "linear": LinearSoftening,
    "bilinear": BilinearSoftening,
    "fib2010": _fib2010,
}
"""Law name -> constructor (tensile_strength, fracture_energy, opening)."""


def make_law(
    name: str, tensile_strength: float, fracture_energy: float, opening: OpeningMeasure | str = "total"
) -> SofteningLaw:
    """The law registered as ``name`` in ``LAWS`` (f_n MPa, G_f N/mm, opening measure)."""
    if name not in LAWS:
        raise InputError(f"softening law must be one of {', '.join(LAWS)}, got {name!r}")
    return LAWS[name](tensile_strength, fracture_energy, OpeningMeasure.parse(opening))


def effective_opening(jump: np.ndarray, shear_ratio: float) -> np.ndarray:
    """The opening of ``ShearCoupling.COUPLED``: w_eff = sqrt(<w_n>_+^2 + (E_s / E_n) w_s^2) (mm)
    of the jumps (..., 2), normal and tangential (mm); ``shear_ratio`` = E_s / E_n. Energy
    equivalent: a facet in tension stores 1/2 r E_n w_eff^2 / L per area, its normal and shear
    springs together."""
    normal = np.maximum(jump[..., 0], 0.0)
    return np.sqrt(normal * normal + shear_ratio * jump[..., 1] * jump[..., 1])
