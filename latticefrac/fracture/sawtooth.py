"""The energy-equivalent saw-tooth of a softening law, for event-by-event analysis
(``fracture.events``; Rots et al. 2008, "Sequentially linear analysis"; Eliáš 2016).

Each Gauss point is linear elastic with a secant ratio r (multiplying E_n and E_s, as in eq.
23) until its normal stress reaches the peak of its current tooth; it then drops to the next
ratio. A tooth is a pair of states of the true secant-damage law: the Gauss point goes from the
law's state at opening kappa_{j-1} (ratio r_{j-1} = sigma(kappa_{j-1}) L / (E_n kappa_{j-1}),
dissipated energy D(kappa_{j-1}) per area, ``SofteningLaw.dissipated``) to its state at
kappa_j. It breaks at the opening w_j where the energy the drop releases at fixed opening,
1/2 (r_{j-1} - r_j) E_n w_j^2 / L per area, is exactly D(kappa_j) - D(kappa_{j-1}):

    w_j^2 = 2 L (D(kappa_j) - D(kappa_{j-1})) / (E_n (r_{j-1} - r_j)),

which lies in [kappa_{j-1}, kappa_j] (dD = -1/2 E_n kappa^2 / L dr along the law, so w_j^2 is a
mean of kappa^2), its peak stress r_{j-1} E_n w_j / L lying above the envelope. After every
event the Gauss point is in a state of the true law: same secant, same dissipated energy, so
the fracture energy is kept exactly tooth by tooth (state 0 is the undamaged r = 1, D = 0;
state N is the floor ratio with the whole ``separation_work``, the law's G_f plus, with the
total opening measure, the elastic energy at onset).

Where the teeth lie: the peak of tooth j, r_{j-1} E_n w_j / L = sigma(kappa_{j-1}) w_j /
kappa_{j-1}, exceeds the envelope at its break opening by at most about
sigma (kappa_j - kappa_{j-1}) / kappa_{j-1} + |sigma(kappa_j) - sigma(kappa_{j-1})|, i.e. by
(s_j - s_{j-1}) f_n with s(kappa) = the integral from w0 to kappa of (sigma / f_n) d ln(kappa) +
|d sigma| / f_n (an "equal ripple" rule: the first term is the secant's rise over the tooth,
the second the envelope's fall). The states kappa_j are spaced evenly in s, so that every tooth
strays from the envelope by about ``ripple`` = s_total / N times f_n or less; s_total is 1 plus
about ln(l_ch / L) for the exponential law (l_ch = G_f E_n / f_n^2): small elements need many
teeth (a 1 % ripple takes about 100 teeth per unit of s_total).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from latticefrac.errors import InputError
from latticefrac.softening import SofteningLaw

GRID = 400  # points of the s(kappa) integral per Gauss point
TAIL = 1e-4  # the last tooth starts where the envelope is below this fraction of its start
CHUNK = 2048  # Gauss points per vectorised block (GRID x CHUNK floats)


@dataclass(frozen=True, eq=False)
class SawTooth:
    """The teeth of p Gauss points (N = teeth): ratio (p, N + 1) the secant ratio of each state
    (1 first, the floor last); break_opening (p, N) the normal opening w_j (mm) at which tooth j
    breaks; peak_stress (p, N) its normal stress there, r_{j-1} E_n w_j / L (MPa);
    dissipated (p, N + 1) the law's dissipated energy per facet area in each state (N/mm);
    ripple (p,) s_total / N, about the largest gap between a tooth's peak and the envelope, in units of f_n."""

    ratio: np.ndarray
    break_opening: np.ndarray
    peak_stress: np.ndarray
    dissipated: np.ndarray
    ripple: np.ndarray

    @property
    def teeth(self) -> int:
        """N, the number of teeth."""
        return self.break_opening.shape[1]


def check_teeth(teeth: object) -> int:
    """``teeth`` as an int from 1 to 100000; InputError naming it otherwise."""
    if isinstance(teeth, bool) or not isinstance(teeth, (int, np.integer)) or not 1 <= teeth <= 100_000:
        raise InputError(f"teeth must be an integer from 1 to 100000 (teeth of the saw-tooth law), got {teeth!r}")
    return int(teeth)


def _tail_opening(
    law: SofteningLaw, w0: np.ndarray, strength: np.ndarray, start: np.ndarray, toughness: np.ndarray | None
) -> np.ndarray:
    """An opening (p,) mm beyond which the envelope is below TAIL x its value at onset."""
    w = w0 + (law.fracture_energy if toughness is None else toughness) / strength
    for _ in range(200):
        high = law.envelope(w, w0, strength, toughness) > TAIL * start
        if not high.any():
            return w
        w = np.where(high, w0 + 2.0 * (w - w0), w)
    raise InputError("the softening law's envelope does not fall to zero: no saw-tooth for it")


def _states(
    law: SofteningLaw,
    w0: np.ndarray,
    strength: np.ndarray,
    length: np.ndarray,
    modulus: float,
    teeth: int,
    toughness: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Law states kappa_1 .. kappa_{N-1} (p, N - 1), mm, spaced evenly in s (module docstring),
    and s_total (p,)."""
    start = law.envelope(w0, w0, strength, toughness)
    end = _tail_opening(law, w0, strength, start, toughness)
    # log-spaced: the secant ratio falls fastest just after onset
    grid = w0[:, None] * (end / w0)[:, None] ** np.linspace(0.0, 1.0, GRID)[None, :]
    stress = law.envelope(grid, w0[:, None], strength[:, None], None if toughness is None else toughness[:, None])
    ratio = stress * length[:, None] / (modulus * grid)
    step = 0.5 * (ratio[:, 1:] + ratio[:, :-1]) * np.diff(grid, axis=1) / w0[:, None]
    step += np.abs(np.diff(stress, axis=1)) / strength[:, None]
    s = np.zeros(grid.shape)
    s[:, 1:] = np.cumsum(step, axis=1)
    total = s[:, -1]
    levels = total[:, None] * np.arange(1, teeth)[None, :] / teeth
    kappa = np.empty((len(w0), teeth - 1))
    for i in range(len(w0)):
        kappa[i] = np.interp(levels[i], s[i], grid[i])
    return kappa, total


def sawtooth(
    law: SofteningLaw,
    w0: np.ndarray,
    strength: np.ndarray,
    length: np.ndarray,
    normal_modulus: float,
    teeth: int,
    floor: float,
    toughness: np.ndarray | None = None,
) -> SawTooth:
    """The energy-equivalent saw-tooth (module docstring) of p Gauss points with onset openings
    w0 (p,) mm, strengths f_n (p,) MPa and member lengths L (p,) mm, E_n in MPa, ``teeth`` N >= 1,
    the last state's ratio ``floor`` (``SecantOptions.residual_ratio``) and the fracture energies
    ``toughness`` (p,) N/mm (None: the law's G_f)."""
    teeth = check_teeth(teeth)
    w0, strength, length = (np.asarray(a, dtype=float).ravel() for a in (w0, strength, length))
    if toughness is not None:
        toughness = np.asarray(toughness, dtype=float).ravel()
    p = len(w0)
    ratio = np.empty((p, teeth + 1))
    dissipated = np.empty((p, teeth + 1))
    ripple = np.empty(p)
    ratio[:, 0], dissipated[:, 0] = 1.0, 0.0
    ratio[:, -1], dissipated[:, -1] = floor, law.separation_work(w0, strength, toughness)
    for lo in range(0, p, CHUNK):
        part = slice(lo, min(lo + CHUNK, p))
        tough = None if toughness is None else toughness[part]
        kappa, total = _states(law, w0[part], strength[part], length[part], normal_modulus, teeth, tough)
        ripple[part] = total / teeth
        if teeth > 1:
            column = None if tough is None else tough[:, None]
            env = law.envelope(kappa, w0[part, None], strength[part, None], column)
            ratio[part, 1:-1] = np.maximum(env * length[part, None] / (normal_modulus * kappa), floor)
            dissipated[part, 1:-1] = law.dissipated(kappa, w0[part, None], strength[part, None], column)
    drop = ratio[:, :-1] - ratio[:, 1:]
    gain = np.diff(dissipated, axis=1)
    if not ((drop > 0).all() and (gain >= 0).all()):
        raise InputError(
            f"teeth={teeth}: the saw-tooth's states do not soften monotonically (too many teeth for the "
            f"law's tail above the floor ratio {floor:g}); use fewer teeth"
        )
    opening = np.sqrt(2.0 * length[:, None] * gain / (normal_modulus * drop))
    opening = np.maximum(opening, w0[:, None])  # round-off: the first tooth never breaks before onset
    peak = ratio[:, :-1] * normal_modulus * opening / length[:, None]
    return SawTooth(ratio, opening, peak, dissipated, ripple)
