"""Spatially correlated random fields of a material property (issue 14): a factor of mean 1
sampled at points (the facets' Gauss points), drawn with GSTools.

The field is X(x) = T(Z(x)): Z a stationary standard Gaussian field (``gstools.SRF``, randomisation
method on unstructured points, ``MODE_NO`` Fourier modes) with correlation rho(r) of ``model`` and
GSTools' ``len_scale`` = ``correlation_length`` exactly; T maps the standard normal to the
``marginal`` of mean 1 and coefficient of variation ``cov``. With GSTools' scalings:

- exponential: rho(r) = exp(-r / l); rho(l) = exp(-1) = 0.368, integral scale l;
- gaussian: rho(r) = exp(-(pi / 4) (r / l)^2); rho(l) = exp(-pi / 4) = 0.456, integral scale l;
- matern (smoothness nu = 1, GSTools' default): rho(l) = 0.602.

``correlation`` gives rho(r) of a field. The correlation length is that of Z: the marginal
transform bends the correlation of X slightly (lognormal: (exp(s^2 rho) - 1) / (exp(s^2) - 1),
s^2 = ln(1 + cov^2), within 0.01 of rho for cov <= 0.3). Z at a point depends only on the seed
and the point, not on which other points are sampled. Units: mm.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from latticefrac.errors import InputError

if TYPE_CHECKING:
    from latticefrac.lattice import Lattice

MARGINALS: tuple[str, ...] = ("lognormal", "gaussian", "weibull")
MODELS: tuple[str, ...] = ("gaussian", "exponential", "matern")
MODE_NO = 1000
"""Fourier modes of GSTools' randomisation method (its default): a field's spatial variance over a
domain much larger than the correlation length is off by about 1 / sqrt(MODE_NO) = 3 % relative."""
GAUSSIAN_FLOOR = 0.01
"""The gaussian marginal 1 + cov Z is clipped from below at this value (a factor must stay > 0)."""
GAUSSIAN_MAX_COV = 1.0 / 3.0
"""Largest cov of the gaussian marginal: the floor then lies 2.97 standard deviations below the mean,
so clipping touches < 0.15 % of the points and raises the mean by < 1.5e-4."""
WEIBULL_MAX_COV = 5.0
"""Largest cov of the weibull marginal (shape about 0.27)."""


def _model_class(name: str) -> type:
    import gstools as gs

    return {"gaussian": gs.Gaussian, "exponential": gs.Exponential, "matern": gs.Matern}[name]


@dataclass(frozen=True)
class RandomField:
    """A random field of a factor of mean 1: coefficient of variation cov (0: uniform, every value
    1), correlation_length (mm, GSTools' len_scale, > 0), seed (int >= 0), marginal
    ("lognormal", "gaussian" clipped at ``GAUSSIAN_FLOOR``, "weibull") and covariance model
    ("gaussian", "exponential", "matern"); see the module docstring for what the length means."""

    cov: float
    correlation_length: float
    seed: int
    marginal: str = "lognormal"
    model: str = "gaussian"

    def __post_init__(self) -> None:
        for name in ("cov", "correlation_length"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value):
                raise InputError(f"RandomField.{name} must be a finite number, got {value!r}")
            object.__setattr__(self, name, float(value))
        if self.cov < 0:
            raise InputError(f"RandomField.cov must be >= 0 (coefficient of variation), got {self.cov!r}")
        if self.correlation_length <= 0:
            raise InputError(f"RandomField.correlation_length must be > 0 mm, got {self.correlation_length!r}")
        seed = self.seed
        if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or seed < 0:
            raise InputError(f"RandomField.seed must be an integer >= 0, got {seed!r}")
        object.__setattr__(self, "seed", int(seed))
        if self.marginal not in MARGINALS:
            raise InputError(f"RandomField.marginal must be one of {', '.join(MARGINALS)}, got {self.marginal!r}")
        if self.model not in MODELS:
            raise InputError(f"RandomField.model must be one of {', '.join(MODELS)}, got {self.model!r}")
        limit = {"gaussian": GAUSSIAN_MAX_COV, "weibull": WEIBULL_MAX_COV}.get(self.marginal, math.inf)
        if self.cov > limit:
            raise InputError(
                f"RandomField.cov must be <= {limit:.4g} for the {self.marginal} marginal, got {self.cov!r}"
                + (" (use lognormal or weibull for wider scatter)" if self.marginal == "gaussian" else "")
            )

    def correlation(self, lag: np.ndarray | float) -> np.ndarray:
        """rho(r) of the underlying Gaussian field at lags r (mm), as GSTools defines the model."""
        model = _model_class(self.model)(dim=2, var=1.0, len_scale=self.correlation_length)
        return np.asarray(model.correlation(np.asarray(lag, float)), float)


def _points(points: np.ndarray) -> np.ndarray:
    pts = np.asarray(points)
    if pts.ndim != 2 or pts.shape[1] != 2 or not np.issubdtype(pts.dtype, np.number):
        raise InputError(f"points must be a numeric (n, 2) array of x, y in mm, got shape {pts.shape} of {pts.dtype}")
    pts = pts.astype(float)
    if not np.isfinite(pts).all():
        raise InputError("points must be finite (x, y in mm); got NaN or infinity")
    return pts


def standard_gaussian(field: RandomField, points: np.ndarray) -> np.ndarray:
    """The underlying standard Gaussian field Z (n,) at points (n, 2) mm: ``gstools.SRF`` of the
    field's model (variance 1, len_scale = correlation_length, seed, ``MODE_NO`` modes)."""
    import gstools as gs

    pts = _points(points)
    if len(pts) == 0:
        return np.zeros(0)
    model = _model_class(field.model)(dim=2, var=1.0, len_scale=field.correlation_length)
    srf = gs.SRF(model, mean=0.0, seed=field.seed, mode_no=MODE_NO)
    return np.asarray(srf((pts[:, 0], pts[:, 1])), float)


def weibull_shape(cov: float) -> float:
    """The Weibull shape k whose coefficient of variation is cov (0 < cov <= WEIBULL_MAX_COV):
    cov^2 = Gamma(1 + 2 / k) / Gamma(1 + 1 / k)^2 - 1, solved for k (about 1.2 / cov for small cov)."""
    from scipy.optimize import brentq

    def excess(log_k: float) -> float:
        k = math.exp(log_k)
        return math.exp(0.5 * (math.lgamma(1 + 2 / k) - 2 * math.lgamma(1 + 1 / k))) - math.sqrt(1 + cov**2)

    return math.exp(brentq(excess, math.log(0.1), math.log(1e4), xtol=1e-14))


def to_marginal(z: np.ndarray, cov: float, marginal: str) -> np.ndarray:
    """Standard normal values z mapped to the marginal of mean 1 and coefficient of variation cov:
    lognormal exp(s z - s^2 / 2), s^2 = ln(1 + cov^2); gaussian max(1 + cov z, GAUSSIAN_FLOOR);
    weibull lambda (-ln(1 - Phi(z)))^(1 / k), k = ``weibull_shape(cov)``, lambda = 1 / Gamma(1 + 1 / k)
    (Phi's tail taken as log Phi(-z), so large z stay finite)."""
    z = np.asarray(z, float)
    if cov == 0:
        return np.ones_like(z)
    if marginal == "lognormal":
        s = math.sqrt(math.log1p(cov**2))
        return np.exp(s * z - 0.5 * s * s)
    if marginal == "gaussian":
        return np.maximum(1.0 + cov * z, GAUSSIAN_FLOOR)
    from scipy.special import log_ndtr

    k = weibull_shape(cov)
    return (-log_ndtr(-z)) ** (1.0 / k) / math.gamma(1.0 + 1.0 / k)


def sample_field(field: RandomField, points: np.ndarray) -> np.ndarray:
    """The factor (n,) of mean 1 at points (n, 2) mm: ``to_marginal(standard_gaussian(...))``.
    The same field and points give the same values bit for bit; cov 0 gives ones."""
    if field.cov == 0:
        return np.ones(len(_points(points)))
    return to_marginal(standard_gaussian(field, points), field.cov, field.marginal)


def gauss_point_coordinates(lattice: Lattice, gauss_points: int) -> np.ndarray:
    """Where the Gauss points of every facet lie (m, g, 2), mm: the facet's midpoint plus
    xi_i / 2 times the facet (end 1 to end 2), xi the Gauss-Legendre abscissae as in the element
    kernel (``elements.gauss_legendre``, eq. 18)."""
    from latticefrac.elements import gauss_legendre

    xi, _ = gauss_legendre(gauss_points)
    facets = np.asarray(lattice.facets, float)
    p, q = facets[:, 0], facets[:, 1]
    return 0.5 * (p + q)[:, None, :] + 0.5 * xi[None, :, None] * (q - p)[:, None, :]


def sample_at_gauss_points(field: RandomField, lattice: Lattice, gauss_points: int) -> np.ndarray:
    """The factor (m, g) at the Gauss points of the lattice's facets."""
    xy = gauss_point_coordinates(lattice, gauss_points)
    return sample_field(field, xy.reshape(-1, 2)).reshape(xy.shape[:2])


def field_statistics(values: np.ndarray) -> dict[str, float]:
    """Sample mean, coefficient of variation (std / mean, ddof 0), min and max of a drawn field."""
    v = np.asarray(values, float).ravel()
    if len(v) == 0:
        return {"mean": float("nan"), "cov": float("nan"), "min": float("nan"), "max": float("nan")}
    mean = float(v.mean())
    return {"mean": mean, "cov": float(v.std() / mean), "min": float(v.min()), "max": float(v.max())}
