"""What a Rerun recording draws for the viewer, apart from the data: the blueprint, the run's
info text, the static outlines, members, facets, series styles and curve axes, and the array
helpers that build Rerun's line strips and colours without per-item Python work.

Used by ``latticefrac.record.writer`` only (split from it to keep files small); entity paths
come from ``latticefrac.record.schema``. Lengths are mm, loads N, stresses MPa.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import pyarrow as pa
import rerun as rr
import rerun.blueprint as rrb
from rerun.components import ColorBatch, LineStrip2DBatch

from latticefrac.record.schema import DEFAULT_CONTROL, ENTITY, TIMELINE_NM, TIMELINE_STEP

if TYPE_CHECKING:
    from latticefrac.fracture import FractureProblem
    from latticefrac.lattice import Lattice

GREY = 0x9A9A9AFF
CRACK = 0xE8202AFF
_STRIPS_TYPE = LineStrip2DBatch._ARROW_DATATYPE  # list<fixed_size_list<float32 not null, 2> not null>
# viridis at 0, 1/8, ..., 1
_VIRIDIS = np.array(
    [
        [int(h[i : i + 2], 16) for i in (0, 2, 4)]
        for h in "440154 472c7a 3b518b 2c718e 21908d 27ad81 5cc863 aadc32 fde725".split()
    ],
    dtype=float,
)
Bounds = tuple[float, float, float, float]


def strips(points: np.ndarray, offsets: Any) -> pa.Array:
    """Line strips as the exact Arrow type Rerun stores: points (p, 2) mm, strip i is
    points[offsets[i]:offsets[i + 1]]."""
    values = pa.array(np.ascontiguousarray(points, dtype=np.float32).reshape(-1))
    inner = pa.FixedSizeListArray.from_arrays(values, type=_STRIPS_TYPE.value_type)
    return pa.ListArray.from_arrays(pa.array(np.asarray(offsets, dtype=np.int32)), inner, type=_STRIPS_TYPE)


def segments(ends: np.ndarray) -> pa.Array:
    """(s, 2, 2) segment end points as s two-point strips."""
    ends = np.asarray(ends).reshape(-1, 2, 2)
    return strips(ends.reshape(-1, 2), np.arange(0, 2 * len(ends) + 1, 2))


def viridis(values: np.ndarray, lo: float, hi: float) -> pa.Array:
    """Viridis colours of ``values`` (k,) scaled from [lo, hi], packed 0xRRGGBBAA."""
    t = np.clip((np.asarray(values, float) - lo) / (hi - lo if hi > lo else 1.0), 0.0, 1.0)
    t = np.nan_to_num(t) * (len(_VIRIDIS) - 1)
    i = np.minimum(t.astype(np.int64), len(_VIRIDIS) - 2)
    f = (t - i)[:, None]
    rgb = np.rint(_VIRIDIS[i] * (1 - f) + _VIRIDIS[i + 1] * f).astype(np.uint32)
    packed = (rgb[:, 0] << 24) | (rgb[:, 1] << 16) | (rgb[:, 2] << 8) | np.uint32(0xFF)
    return pa.array(packed.astype(np.uint32), type=ColorBatch._ARROW_DATATYPE)


def closed_outlines(offsets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Gather index into the particle vertices and strip offsets (n + 1,) that close each
    particle polygon (its first vertex repeated), from the vertex offsets (n + 1,)."""
    offsets = np.asarray(offsets, dtype=np.int64)
    counts = np.diff(offsets)
    extra = (counts > 0).astype(np.int64)
    new_off = offsets + np.concatenate([[0], np.cumsum(extra)])
    index = np.empty(int(new_off[-1]), dtype=np.int64)
    closing = (new_off[1:] - 1)[counts > 0]
    keep = np.ones(len(index), dtype=bool)
    keep[closing] = False
    index[keep] = np.arange(int(offsets[-1]))
    index[closing] = offsets[:-1][counts > 0]
    return index, new_off


def make_blueprint(
    bounds: Bounds,
    color_by: str,
    deformed: bool,
    gauges: tuple[str, ...] = (),
    control: tuple[str, str] = DEFAULT_CONTROL[1:],
) -> rrb.Blueprint:
    """The stored layout: the specimen (bounds x0, y0, x1, y1 in mm) beside the load series, the
    series of the controlled quantity (control: its name and unit), the gauges' series (mm, if the
    problem has gauges), the normalised curve and tabs of log, info, summary, the load factor
    lambda (mm) and cracked Gauss points."""
    x0, y0, x1, y1 = bounds
    pad = (0.1 if deformed else 0.03) * max(x1 - x0, y1 - y0)
    hidden: dict[Any, Any] = {
        path: rrb.EntityBehavior(visible=False)
        for path in (ENTITY.nodes, ENTITY.members, ENTITY.facets, ENTITY.strength_layer)
    }
    if deformed:
        hidden[ENTITY.particles] = rrb.EntityBehavior(visible=False)
        hidden[ENTITY.cracks] = rrb.EntityBehavior(visible=False)
    specimen = rrb.Spatial2DView(
        name=f"specimen, coloured by {color_by}" + (" (deformed)" if deformed else ""),
        origin="/",
        contents=f"{ENTITY.specimen}/**",
        visual_bounds=rrb.VisualBounds2D(x_range=[x0 - pad, x1 + pad], y_range=[y0 - pad, y1 + pad]),
        overrides=hidden,
    )
    everything = rrb.TimeRange(start=rrb.TimeRangeBoundary.infinite(), end=rrb.TimeRangeBoundary.infinite())
    load = rrb.TimeSeriesView(
        name=f"load (N): x = step, or {TIMELINE_NM} on that timeline",
        origin=ENTITY.load,
        axis_x=rrb.TimeAxis(view_range=everything),
    )
    quantity, unit = control
    controlled = rrb.TimeSeriesView(
        name=f"controlled: {quantity} ({unit})", origin=ENTITY.control, axis_x=rrb.TimeAxis(view_range=everything)
    )
    load_factor = rrb.TimeSeriesView(
        name="load factor lambda (mm)", origin=ENTITY.load_factor, axis_x=rrb.TimeAxis(view_range=everything)
    )
    curve = rrb.Spatial2DView(
        name="load / peak against u / |u final| (snap-back safe)",
        origin="/",
        contents=f"{ENTITY.curve2d}/**",
        visual_bounds=rrb.VisualBounds2D(x_range=[-0.08, 1.08], y_range=[-0.08, 1.08]),
    )
    cracked = rrb.TimeSeriesView(
        name="cracked Gauss points", origin=ENTITY.stats, axis_x=rrb.TimeAxis(view_range=everything)
    )
    texts = rrb.Tabs(
        rrb.TextLogView(name="log", origin=ENTITY.log),
        rrb.TextDocumentView(name="run", origin=ENTITY.info),
        rrb.TextDocumentView(name="summary", origin=ENTITY.summary),
        load_factor,
        cracked,
    )
    plots: list[Any] = [load, controlled, curve, texts]
    if gauges:
        readings = rrb.TimeSeriesView(
            name=f"gauges (mm): {', '.join(gauges)}", origin=ENTITY.gauges, axis_x=rrb.TimeAxis(view_range=everything)
        )
        plots.insert(2, readings)
    return rrb.Blueprint(
        rrb.Horizontal(specimen, rrb.Vertical(*plots, row_shares=[2] * len(plots)), column_shares=[3, 2]),
        rrb.TimePanel(timeline=TIMELINE_STEP),
        collapse_panels=False,
    )


def info_markdown(
    problem: FractureProblem,
    *,
    scene: str,
    parameters: dict,
    solver: str,
    color_by: str,
    scale: tuple[float, float],
    exaggeration: float | None,
    fields: tuple[str, ...],
    every: int,
    crack_threshold: float = 0.0,
) -> str:
    """The run's description at ``/run/info``: sizes, the requested solver, units, timelines, the
    colour scale (scale: f_n in MPa and the largest imposed displacement in mm), the fields and
    the parameters. exaggeration: of the deformed outlines, None when they are not drawn."""
    lat = problem.lattice
    strength, u_max = scale
    scales = {
        "damage": "0 (intact) to 1 (fully damaged), max over the particle's facets",
        "max_stress": f"0 to f_n = {strength:.4g} MPa, max facet normal stress over the particle's "
        f"elements (compression shown as 0)",
        "displacement": f"0 to {u_max:.4g} mm (the largest imposed displacement), |(u, v)|",
    }
    rows = "\n".join(f"| {k} | {v} |" for k, v in parameters.items())
    return (
        f"# {scene or 'latticefrac run'}\n\n"
        f"{lat.n_nodes} particles, {lat.n_elements} elements, {problem.gauss_points} Gauss points per facet, "
        f"{len(problem.targets)} load steps requested; solver requested: `{solver or 'default'}` "
        f"(the one used is in `{ENTITY.steps}`).\n\n"
        f"Units: lengths mm, load N, stress MPa, rotation rad. Timelines: `{TIMELINE_STEP}` and "
        f"`{TIMELINE_NM}` (the imposed displacement in nm).\n\n"
        f"Particle colours (viridis, dark to yellow): {color_by}, {scales[color_by]}. "
        + (
            f"Red segments: open cracks (facets whose largest Gauss-point damage is >= {crack_threshold:g})."
            if crack_threshold > 0
            else "Red segments: cracked facets (a Gauss point with damage > 0)."
        )
        + (f" Deformed outlines exaggerated {exaggeration:.4g} x." if exaggeration is not None else "")
        + f"\n\nRaw fields (float32, entity `{ENTITY.fields}`): {', '.join(fields) or 'none'}, "
        f"every {every} step(s) and the last step.\n\n"
        + ("| parameter | value |\n|---|---|\n" + rows + "\n" if rows else "")
    )


def log_strength_layer(stream: rr.RecordingStream, lattice: Lattice, factor: np.ndarray) -> tuple[float, float]:
    """The f_n factor (m, g) as a colour layer at ENTITY.strength_layer, logged once (static): each
    facet coloured (viridis) by its mean factor over its Gauss points, from the least to the largest
    mean (hidden at first: the viewer shows it on demand). Returns that colour range."""
    mean = np.asarray(factor, float).mean(axis=1)
    lo, hi = (float(mean.min()), float(mean.max())) if len(mean) else (1.0, 1.0)
    colors = viridis(mean, lo, hi)
    layer = rr.LineStrips2D.from_fields(
        strips=segments(np.asarray(lattice.facets)), colors=colors, radii=-2.0, draw_order=22.0
    )
    stream.log(ENTITY.strength_layer, layer, static=True)
    return lo, hi


def log_static_drawing(
    stream: rr.RecordingStream,
    lattice: Lattice,
    outlines: pa.Array | None,
    bounds: Bounds,
    control: tuple[str, str] = DEFAULT_CONTROL[1:],
) -> None:
    """Log what is drawn once: the y flip of the specimen (2D views are y-down), the grey
    particle outlines (None: the lattice has none), nodes, members, facets, the series styles
    (control: the quantity the steps control and its unit) and the axes of the normalised curve."""
    s, lat = stream, lattice
    _, y0, _, y1 = bounds
    s.log(ENTITY.specimen, rr.Transform3D(translation=[0.0, y0 + y1, 0.0], scale=[1.0, -1.0, 1.0]), static=True)
    if outlines is not None:
        s.log(ENTITY.particles, rr.LineStrips2D(outlines, radii=-0.75, colors=GREY, draw_order=10.0), static=True)
    nodes = rr.Points2D(np.asarray(lat.nodes, np.float32), radii=-1.5, colors=0x303030FF, draw_order=30.0)
    s.log(ENTITY.nodes, nodes, static=True)
    if lat.n_elements:
        members = segments(np.asarray(lat.nodes)[lat.elements])
        s.log(ENTITY.members, rr.LineStrips2D(members, radii=-0.5, colors=0x4060C0FF, draw_order=20.0), static=True)
        facets = segments(np.asarray(lat.facets))
        s.log(ENTITY.facets, rr.LineStrips2D(facets, radii=-0.5, colors=0x606060FF, draw_order=21.0), static=True)
    s.log(ENTITY.load, rr.SeriesLines(colors=0x1F77B4FF, names="load (N)", widths=2.0), static=True)
    s.log(ENTITY.cracked, rr.SeriesLines(colors=CRACK, names="cracked Gauss points"), static=True)
    quantity, unit = control
    s.log(ENTITY.control, rr.SeriesLines(colors=0x2CA02CFF, names=f"{quantity} ({unit})", widths=2.0), static=True)
    s.log(ENTITY.load_factor, rr.SeriesLines(colors=0x9467BDFF, names="load factor (mm)", widths=2.0), static=True)
    s.log(ENTITY.curve2d, rr.Transform3D(translation=[0.0, 1.0, 0.0], scale=[1.0, -1.0, 1.0]), static=True)
    axes = rr.LineStrips2D(
        [[[0.0, 1.05], [0.0, 0.0], [1.05, 0.0]]],
        radii=-0.75,
        colors=0x808080FF,
        labels="load / peak so far  vs  u / |u final|",
        show_labels=False,
    )
    s.log(ENTITY.curve2d_axes, axes, static=True)


def log_curve2d(stream: rr.RecordingStream, curve: list[tuple[float, float]], u_max: float) -> None:
    """The load-displacement curve so far (imposed displacement mm, load N per step) as one
    strip from the origin, normalised by u_max and the peak so far, and its current point: a
    view along the displacement timeline would sort by it, which breaks snap-back."""
    c = np.array([(0.0, 0.0)] + list(curve))
    peak = float(np.abs(c[:, 1]).max())
    c[:, 0] /= max(u_max, 1e-300)
    c[:, 1] /= peak if peak > 0 else 1.0
    line = rr.LineStrips2D(strips(c, [0, len(c)]), radii=-1.5, colors=0x1F77B4FF, labels=f"peak so far {peak:.4g} N")
    stream.log(ENTITY.curve2d_curve, line)
    stream.log(ENTITY.curve2d_current, rr.Points2D(c[-1:], radii=-4.0, colors=CRACK))
