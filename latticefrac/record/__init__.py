"""Observers of a run: they receive the problem once and every step as it completes.

``RecordedRun`` is what a recording holds, whether read back from an ``.rrd`` file
(``latticefrac.record.rerun_io.read_rrd``) or built in memory from step results
(``recorded_run_from_steps``); the headless viewer draws from it alone. The errors and the
warning of the recording modules are defined here, so that the writer and the reader share them.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Protocol

from latticefrac.errors import InputError, LatticeFracError
from latticefrac.record.schema import DEFAULT_CONTROL, FIELDS, UNITS

if TYPE_CHECKING:
    import numpy as np

    from latticefrac.fracture import FractureProblem, StepResult


class RecordingError(LatticeFracError):
    """A recording cannot be read or written, or ``rerun rrd verify`` rejects it."""


class NotARecordingError(RecordingError, InputError):
    """The file given as a recording is not one (empty, text, another program's ``.rrd``)."""


class RecordingWriteError(RecordingError):
    """Writing a recording failed (a full disk, a file-size limit); the steps written before stay
    readable. The message names the file and the cause."""


class TruncatedRecordingWarning(UserWarning):
    """A recording without its footer or cut short (a killed writer, a full disk, a partial copy)
    was read up to its last complete step; the message names the steps recovered."""


class Observer(Protocol):
    """What ``latticefrac.fracture.execute`` calls: ``start`` once, ``step`` per load step,
    ``finish`` always (also after an interruption or a failure)."""

    def start(self, problem: FractureProblem, info: dict) -> None:
        """Static data, once: the lattice, the scene name and parameters, units, the solver."""

    def step(self, result: StepResult) -> None:
        """One finished load step (a ``fracture.StepResult``)."""

    def finish(self, summary: dict) -> None:
        """The run's summary; also called (with what is known) after an interruption."""


def _empty() -> np.ndarray:
    import numpy as np

    return np.zeros(0)


@dataclass(frozen=True, eq=False)
class RecordedRun:
    """A fracture run as recorded. Shapes: n particles, m elements, g Gauss points, s steps.

    nodes (n, 2), elements (m, 2), facets (m, 2, 2), particle_vertices (k, 2) and
    particle_offsets (n + 1,) (outlines), all float64 / int64, mm. Per step: step (s,) int,
    imposed_displacement (s,) mm, load (s,) N, iterations (s,), converged (s,) bool,
    cracked (s,) cracked Gauss points, log (s,) one line each. Raw fields: fields[name][k] is
    the float32 array of step k, or None where it was not recorded (every N-th step, fewer
    fields): damage (m, g), stress (m, g, 2) MPa normal/tangential, displacement (n, 3) as
    u, v (mm) and theta (rad). solver: the linear solver the steps used (its name, e.g.
    ``cholmod``; the requested one, e.g. ``auto``, where no step names it). gauges: name ->
    (s,) readings of the problem's gauges (mm, ``FractureProblem.gauges``). strength_factor:
    the f_n factor (m, g) float64 per element and Gauss point (``schema.STRENGTH_FIELD``, a weak
    layer or a random field), None for a run of uniform strength (or a recording made before it).

    imposed_displacement is the load factor lambda, the load-point displacement (mm): under
    indirect control it goes back on a snap-back. control: the control mode (``displacement``,
    ``cmod``, ``dissipation``, ``events``), control_quantity and control_unit what
    control_value (s,) holds (``latticefrac.fracture.control.CURVE_QUANTITY``): the imposed
    displacement (mm), a gauge reading (mm), the softening law's dissipated energy (N mm) or the
    event's load factor (mm). Left empty (a recording made before the control modes),
    control_value is imposed_displacement and the control ``schema.DEFAULT_CONTROL``.
    """

    scene: str
    parameters: dict
    units: dict
    solver: str
    gauss_points: int
    nodes: np.ndarray
    elements: np.ndarray
    facets: np.ndarray
    particle_vertices: np.ndarray
    particle_offsets: np.ndarray
    step: np.ndarray
    imposed_displacement: np.ndarray
    load: np.ndarray
    iterations: np.ndarray
    converged: np.ndarray
    cracked: np.ndarray
    log: list
    fields: dict = field(default_factory=dict)
    gauges: dict = field(default_factory=dict)
    control_value: np.ndarray = field(default_factory=_empty)
    control: str = DEFAULT_CONTROL[0]
    control_quantity: str = DEFAULT_CONTROL[1]
    control_unit: str = DEFAULT_CONTROL[2]
    strength_factor: np.ndarray | None = None
    toughness_factor: np.ndarray | None = None

    def __post_init__(self) -> None:
        if len(self.control_value) == 0 and len(self.imposed_displacement):
            # displacement control: what the steps controlled is the imposed displacement
            object.__setattr__(self, "control_value", self.imposed_displacement.astype(float, copy=True))

    @property
    def n_steps(self) -> int:
        """The number of recorded steps s."""
        return int(len(self.step))

    def field_at(self, name: str, k: int) -> np.ndarray | None:
        """Raw field ``name`` of step index k (float32, shape as in the class docstring), or
        None where it was not recorded."""
        values = self.fields.get(name)
        return None if values is None else values[k]

    def last_step_with(self, name: str, k: int | None = None) -> int | None:
        """The latest step index <= k (the last by default) that has field ``name``."""
        values = self.fields.get(name) or []
        upto = len(values) - 1 if k is None else min(k, len(values) - 1)
        for i in range(upto, -1, -1):
            if values[i] is not None:
                return i
        return None


def control_of(mode: str) -> tuple[str, str, str]:
    """(mode, quantity, unit) of control mode ``mode``: what ``StepResult.control_value`` holds
    under it (``latticefrac.fracture.control.CURVE_QUANTITY``); InputError naming the modes."""
    from latticefrac.fracture.control import CURVE_QUANTITY

    if mode not in CURVE_QUANTITY:
        raise InputError(f"control: {mode!r} is not one of {', '.join(CURVE_QUANTITY)}")
    quantity, unit = CURVE_QUANTITY[mode]
    return mode, quantity, unit


def cracked_facets(damage: np.ndarray, threshold: float) -> np.ndarray:
    """Ids of the facets drawn as cracks: the largest damage over the facet's Gauss points (damage
    (m, g)) >= ``threshold`` (``schema.CRACK_THRESHOLD``: open cracks), or > 0 for threshold 0
    (every damaged facet)."""
    import numpy as np

    worst = np.asarray(damage).max(axis=1) if len(damage) else np.zeros(0)
    return np.flatnonzero(worst >= threshold if threshold > 0 else worst > 0)


def check_crack_threshold(value: object, name: str = "crack_threshold") -> float:
    """``value`` as a float in [0, 1]; InputError naming ``name`` otherwise."""
    try:
        t = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        t = float("nan")
    if isinstance(value, bool) or not 0.0 <= t <= 1.0:
        raise InputError(f"{name}: a damage in [0, 1] (0 draws every damaged facet), got {value!r}")
    return t


def step_log_line(result: StepResult) -> str:
    """The one-line log of a step (mm, N), as recorded at ``/log``."""
    return (
        f"step {result.step}: u = {result.imposed_displacement:.6g} mm, load = {result.load:.6g} N, "
        f"{result.iterations} iterations, {result.cracked_gauss_points} cracked Gauss points"
        + ("" if result.converged else f", NOT CONVERGED: {result.message}")
    )


def raw_field(result: StepResult, name: str) -> np.ndarray:
    """Raw field ``name`` of a step result in its recorded shape (``schema.field_shape``), not yet
    float32: damage (m, g), stress (m, g, 2) MPa, displacement (n, 3) mm/rad."""
    import numpy as np

    if name == "displacement":
        return np.asarray(result.displacement).reshape(-1, 3)
    return np.asarray({"damage": result.damage, "stress": result.stress}[name])


def strength_factor_of(problem: FractureProblem, name: str = "strength_factor") -> np.ndarray | None:
    """The problem's f_n factor (``name`` "toughness_factor": its G_f factor) as (m, g) float64
    (a per-element one repeated over the Gauss points), or None where it is uniform."""
    import numpy as np

    sf = getattr(problem, name)
    if sf is None:
        return None
    shape = (problem.lattice.n_elements, problem.gauss_points)
    return np.ascontiguousarray(np.broadcast_to(np.asarray(sf, float).reshape(shape[0], -1), shape))


def solver_name(result: StepResult) -> str:
    """The name of the linear solver a step used (``StepResult.solver["name"]``), or ""."""
    return str((result.solver or {}).get("name", ""))


def recorded_run_from_steps(
    problem: FractureProblem,
    steps: Sequence[StepResult],
    scene: str = "",
    parameters: dict | None = None,
    solver: str = "",
    fields: Iterable[str] = FIELDS,
    every: int = 1,
    control: str | None = None,
) -> RecordedRun:
    """What a recording of ``steps`` would hold, built in memory (for tests and notebooks).
    solver: "" takes the name the last step's solver statistics give; control: the control mode,
    None takes ``steps.control`` (a ``fracture.RunRecord``), else ``displacement``."""
    import numpy as np

    mode, quantity, unit = control_of(control or str(getattr(steps, "control", DEFAULT_CONTROL[0])))
    lat = problem.lattice
    particles = lat.particles
    verts = particles.vertices if particles is not None else np.zeros((0, 2))
    offsets = particles.offsets if particles is not None else np.zeros(lat.n_nodes + 1, np.int64)
    names = tuple(fields)
    raw: dict[str, list] = {name: [] for name in names}
    for k, s in enumerate(steps):
        keep = k % every == 0 or k == len(steps) - 1
        for name in names:
            raw[name].append(raw_field(s, name).astype(np.float32) if keep else None)
    return RecordedRun(
        scene,
        dict(parameters or {}),
        dict(UNITS),
        solver or (solver_name(steps[-1]) if len(steps) else ""),
        problem.gauss_points,
        lat.nodes,
        lat.elements,
        lat.facets,
        verts,
        offsets,
        np.array([s.step for s in steps], dtype=np.int64),
        np.array([s.imposed_displacement for s in steps]),
        np.array([s.load for s in steps]),
        np.array([s.iterations for s in steps], dtype=np.int64),
        np.array([s.converged for s in steps]),
        np.array([s.cracked_gauss_points for s in steps], dtype=np.int64),
        [step_log_line(s) for s in steps],
        raw,
        {name: np.array([s.gauges[name] for s in steps]) for name in (steps[0].gauges if len(steps) else {})},
        np.array([s.control_value for s in steps], dtype=float),
        mode,
        quantity,
        unit,
        strength_factor_of(problem),
        strength_factor_of(problem, "toughness_factor"),
    )
