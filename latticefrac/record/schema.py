"""The vocabulary of recorded results, defined once: raw fields, what colours particles, units,
and the layout of a Rerun recording (entity paths, timelines, metadata and per-step names).

Everything that names a field or an entity (the CLI's choices, the recorders, the readers, the
viewer) derives from here. Importing this module imports nothing heavy (no numpy, numba, rerun
or matplotlib).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

# raw per-step fields: name -> (shape in words, unit)
RAW_FIELDS: dict[str, tuple[str, str]] = {
    "damage": ("(m, g): 1 - secant ratio per element and Gauss point", "1"),
    "stress": ("(m, g, 2): normal and tangential facet stress per element and Gauss point", "MPa"),
    "displacement": ("(n, 3): u, v (mm) and theta (rad) per particle", "mm, rad"),
}
FIELDS: tuple[str, ...] = tuple(RAW_FIELDS)

STRENGTH_FIELD = "strength_factor"
"""The static raw field of f_n factors (m, g) per element and Gauss point (1: the law's f_n), float64,
at ENTITY.strength: written once (it does not change over a run) when the problem has a strength
factor (a weak layer, a random field); drawn as the colour layer ENTITY.strength_layer."""
TOUGHNESS_FIELD = "toughness_factor"
"""The static raw field of G_f factors (m, g), float64, beside STRENGTH_FIELD at ENTITY.strength,
written when the problem has a toughness factor."""

# what colours the particles: name -> (the raw field it is derived from, colour-bar label)
COLOR_FIELDS: dict[str, tuple[str, str]] = {
    "damage": ("damage", "damage"),
    "max_stress": ("stress", "max normal stress"),
    "displacement": ("displacement", "|(u, v)|"),
}
COLOR_BY: tuple[str, ...] = tuple(COLOR_FIELDS)

CRACK_THRESHOLD = 0.5
"""Damage (largest over a facet's Gauss points) from which a facet is drawn as an open crack
and enters the crack path; below it, diffuse microcracking is not drawn as a crack."""

UNITS: dict[str, str] = {"length": "mm", "load": "N", "stress": "MPa", "rotation": "rad", "energy": "N mm"}

# --------------------------------------------------------------------------- Rerun recordings
FORMAT = "latticefrac-rrd"
VERSION = 1

# integer timelines: the step number, and the imposed displacement in nm (round(lambda 1e6))
TIMELINE_STEP = "step"
TIMELINE_NM = "imposed_displacement_nm"


@dataclass(frozen=True)
class RecordingEntities:
    """The entity paths of a recording (absolute Rerun paths); ``ENTITY`` is the one instance."""

    meta: str = "/run/meta"
    lattice: str = "/run/lattice"
    info: str = "/run/info"
    summary: str = "/run/summary"
    strength: str = "/run/strength"
    steps: str = "/run/steps"
    fields: str = "/fields"
    specimen: str = "/specimen"
    particles: str = "/specimen/particles"
    nodes: str = "/specimen/nodes"
    members: str = "/specimen/members"
    facets: str = "/specimen/facets"
    strength_layer: str = "/specimen/strength"
    cracks: str = "/specimen/cracks"
    deformed: str = "/specimen/deformed"
    deformed_cracks: str = "/specimen/deformed/cracks"
    curve: str = "/curve"
    load: str = "/curve/load"
    control: str = "/curve/control"
    load_factor: str = "/curve/load_factor"
    curve2d: str = "/curve2d"
    curve2d_axes: str = "/curve2d/axes"
    curve2d_curve: str = "/curve2d/curve"
    curve2d_current: str = "/curve2d/current"
    gauges: str = "/gauges"
    stats: str = "/stats"
    cracked: str = "/stats/cracked_gauss_points"
    log: str = "/log"


ENTITY = RecordingEntities()

# static metadata at ENTITY.meta (AnyValues), besides ``fields`` (a list) and ``field_shapes_json``
META_KEYS: tuple[str, ...] = (
    "format",
    "version",
    "scene",
    "parameters_json",
    "units_json",
    "solver",
    "gauss_points",
    "n_nodes",
    "n_elements",
    "every",
    "color_by",
    "deformed",
    "exaggeration",
    "crack_threshold",
    "gauges_json",
    "control",
    "control_quantity",
    "control_unit",
)

DEFAULT_CONTROL: tuple[str, str, str] = ("displacement", "imposed displacement", "mm")
"""(mode, quantity, unit) of a recording without ``control`` in its metadata (written before
the control modes): displacement control, its controlled quantity the imposed displacement."""

# per-step values at ENTITY.steps (AnyValues): name -> unit; ``solver`` is the linear solver's name;
# ``imposed_displacement`` is the load factor lambda (the load-point displacement, mm; it goes back
# on a snap-back), ``control_value`` what the steps control, in the unit ``control_unit`` of the
# metadata (``latticefrac.fracture.control.CURVE_QUANTITY``)
STEP_VALUES: dict[str, str] = {
    "imposed_displacement": "mm",
    "control_value": "control",
    "load": "N",
    "iterations": "1",
    "converged": "bool",
    "cracked_gauss_points": "1",
    "substeps": "1",
    "detached_particles": "1",
    "dissipated_energy": "N mm",
    "external_work": "N mm",
    "stored_energy": "N mm",
    "seconds": "s",
    "solver": "name",
}


GAUGE_PREFIX = "gauge_"
"""A gauge's reading (mm) at ENTITY.steps is the value ``GAUGE_PREFIX + name``; its series is
``gauge_path(name)``."""


def gauge_path(name: str) -> str:
    """The entity of gauge ``name``'s series (Scalars, mm), under ``ENTITY.gauges``."""
    return f"{ENTITY.gauges}/{name}"


def control_meta(mode: str, quantity: str, unit: str) -> dict[str, str]:
    """The control keys of the metadata at ENTITY.meta: the control mode, what the per-step
    ``control_value`` holds and its unit."""
    return {"control": mode, "control_quantity": quantity, "control_unit": unit}


def field_shape(name: str, n: int, m: int, g: int) -> tuple[int, ...]:
    """The array shape of raw field ``name`` for n particles, m elements, g Gauss points."""
    return {"damage": (m, g), "stress": (m, g, 2), "displacement": (n, 3)}[name]


def parse_fields(text: str | Iterable[str] | None, option: str = "--record-fields") -> tuple[str, ...]:
    """Raw field names from a comma-separated list or an iterable of names (None: all of them),
    without repeats; refuses an empty or unknown name, naming ``option``. An empty iterable
    means no fields."""
    if text is None:
        return FIELDS
    if isinstance(text, str):
        names = tuple(name.strip() for name in text.split(","))
        if not any(names) or not all(names):
            raise _input_error(f"{option}: {text!r} names no field (known: {', '.join(FIELDS)})")
    else:
        try:
            names = tuple(text)
        except TypeError:
            raise _input_error(f"{option}: {text!r} is not a list of field names ({', '.join(FIELDS)})") from None
    unknown = [name for name in names if name not in RAW_FIELDS]
    if unknown:
        raise _input_error(f"{option}: unknown field {unknown[0]!r}; known fields: {', '.join(FIELDS)}")
    return tuple(dict.fromkeys(names))


def _input_error(message: str) -> Exception:
    from latticefrac.errors import InputError

    return InputError(message)
