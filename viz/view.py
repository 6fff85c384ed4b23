"""The matplotlib side of the viewer, shared by step images (``viz.render``) and movies
(``viz.movie``): the figure layout, the specimen view (particles as a PolyCollection coloured by
a field, cracks as a LineCollection, a colour bar), the title and the load-displacement curve.
Agg backend only: nothing opens a window.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import numpy as np

from latticefrac.errors import InputError
from latticefrac.record import RecordedRun, check_crack_threshold
from latticefrac.record.schema import CRACK_THRESHOLD
from viz.geometry import BAR_LABELS, BAR_UNITS, CMAPS, LABELS, Geometry, has_field, raw_field, step_index, unit

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.colors import Normalize
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D

OUTLINE_LIMIT = 3000  # particle outlines drawn by default up to this many particles
Limits = tuple[float, float, float, float]  # xmin, xmax, ymin, ymax (mm)


@dataclass(frozen=True)
class Rendered:
    """What was written. ``steps``: the recorded step indices drawn (for a movie, one per frame);
    ``field_steps``: the steps whose raw fields were used; ``notes``: substitutions made.
    For a single step, ``axes_pixels`` = (left, top, right, bottom) of the specimen axes in image
    pixels (row 0 at the top) and ``limits`` = (xmin, xmax, ymin, ymax) its data limits (mm).
    Movies: ``draw_seconds`` (wall) and ``draw_cpu_seconds`` (this process's CPU) of all frames
    together, ``encode_seconds`` of the GIF / MP4 encoding."""

    path: Path
    kind: str  # "step", "curve" or "movie"
    steps: tuple[int, ...] = ()
    field_steps: tuple[int, ...] = ()
    notes: tuple[str, ...] = ()
    frames: int = 0
    exaggeration: float | None = None
    axes_pixels: tuple[float, float, float, float] | None = None
    limits: Limits | None = None
    image_size: tuple[int, int] | None = None
    draw_seconds: float = 0.0
    draw_cpu_seconds: float = 0.0
    encode_seconds: float = 0.0


def pyplot() -> Any:
    """matplotlib.pyplot on the Agg backend (imported on first use: matplotlib is slow to import)."""
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def _ordinal(k: int) -> str:
    # 1st, 2nd, 3rd, 4th, ..., 11th, 12th, 13th, ..., 21st
    return f"{k}{'th' if 10 <= k % 100 <= 20 else {1: 'st', 2: 'nd', 3: 'rd'}.get(k % 10, 'th')}"


def color_norm(name: str, values_list: list[np.ndarray], clim: tuple[float, float] | None) -> Normalize:
    """The colour limits of field ``name``: ``clim`` (low, high) if given (InputError unless
    high > low), damage 0..1, max_stress symmetric about 0, displacement from 0, the others
    from the largest magnitude in ``values_list``."""
    import matplotlib.colors as mcolors

    if clim is not None:
        lo, hi = (float(c) for c in clim)
        if not hi > lo:
            raise InputError(f"clim must be (low, high) with high > low, got {clim!r}")
        return mcolors.Normalize(lo, hi)
    if name == "damage":
        return mcolors.Normalize(0.0, 1.0)
    top = max((float(np.abs(v).max()) for v in values_list if len(v)), default=0.0) or 1.0
    if name == "max_stress":
        return mcolors.Normalize(-top, top)
    return mcolors.Normalize(0.0, top)


class SpecimenView:
    """One axes with the particle PolyCollection, the crack LineCollection and a colour bar;
    ``show(k)`` updates colours (and outlines when deformed) for step k without new artists."""

    def __init__(
        self,
        fig: Figure,
        ax: Axes,
        cax: Axes,
        run: RecordedRun,
        geo: Geometry,
        name: str,
        norm: Normalize,
        cmap: str | None = None,
        deformed: bool = False,
        scale: float = 1.0,
        cracks: bool = True,
        outlines: bool | None = None,
        limits: Limits | None = None,
        crack_threshold: float = CRACK_THRESHOLD,
    ) -> None:
        from matplotlib.collections import LineCollection, PolyCollection

        self.run, self.geo, self.name = run, geo, name
        self.crack_threshold = check_crack_threshold(crack_threshold)
        self.deformed, self.scale, self.cracks = deformed, scale, cracks
        outlines = geo.n <= OUTLINE_LIMIT if outlines is None else bool(outlines)
        style: dict[str, Any]
        if outlines:
            style = {"edgecolors": (0, 0, 0, 0.3), "linewidths": 0.3}
        else:  # fill only, not antialiased: adjacent particles tile without hairline seams, and
            # no stroking of 10k outlines (about half the Agg time of a frame)
            style = {"edgecolors": "none", "linewidths": 0.0, "antialiaseds": False}
        limits = specimen_limits(geo) if limits is None else limits
        # matplotlib's stubs want sequences; the (n, kmax, 2) array is what its fast path takes
        self.coll = PolyCollection(cast(Any, geo.poly), closed=True, cmap=cmap or CMAPS[name], norm=norm, **style)
        self.coll.set_array(np.zeros(geo.n))
        self._buffer = self._shared_paths() if deformed else None
        ax.add_collection(self.coll)
        particle_px = ax.get_position().width * fig.get_figwidth() * fig.dpi / max(geo.n, 1) ** 0.5
        lw = float(np.clip(0.25 * particle_px * 72.0 / fig.dpi, 0.4, 1.6))  # points
        self.lines = LineCollection(cast(Any, np.zeros((0, 2, 2))), colors="0.05", linewidths=lw, capstyle="round")
        ax.add_collection(self.lines)
        ax.set_aspect("equal")
        ax.set_xlim(limits[0], limits[1])
        ax.set_ylim(limits[2], limits[3])
        ax.tick_params(labelsize=7)
        ax.set_xlabel(f"x ({unit(run, 'length')})", fontsize=7)
        ax.set_ylabel(f"y ({unit(run, 'length')})", fontsize=7, labelpad=1)
        key = BAR_UNITS[name]
        self.colorbar = fig.colorbar(self.coll, cax=cax)
        self.colorbar.set_label(BAR_LABELS[name] + (f" ({unit(run, key)})" if key else ""), fontsize=7)
        self.colorbar.ax.tick_params(labelsize=7)
        self.ax = ax

    def _shared_paths(self) -> np.ndarray | None:
        """The (n, kmax + 1, 2) array that the collection's Paths are views of, so that a deformed
        frame writes the moved outlines in place instead of building 10k new Paths (set_verts,
        about 30 ms at 10k particles). PolyCollection's fast path for an (n, kmax, 2) array pads
        it to one closed array and makes each Path a view of one row; None if it did not."""
        paths = self.coll.get_paths()
        if not len(paths):
            return None
        buffer = cast(np.ndarray, paths[0].vertices).base
        n, kmax = self.geo.poly.shape[:2]
        if not isinstance(buffer, np.ndarray) or buffer.shape != (n, kmax + 1, 2) or len(paths) != n:
            return None

        def address(a: np.ndarray) -> int:
            return a.__array_interface__["data"][0]

        for i in (0, n // 2, n - 1):
            vertices = cast(np.ndarray, paths[i].vertices)
            if address(vertices) != address(buffer[i]) or vertices.shape != (kmax + 1, 2):
                return None
        return buffer

    def show(self, field_step: int) -> None:
        """Colours, outlines (deformed) and cracks of the raw fields of step index ``field_step``."""
        geo, run = self.geo, self.run
        self.coll.set_array(geo.values(run, self.name, field_step))
        disp = raw_field(run, "displacement", field_step) if self.deformed else None
        if disp is not None:
            moved = geo.deformed(disp, self.scale)
            if self._buffer is not None:
                self._buffer[:, :-1] = moved
                self._buffer[:, -1] = moved[:, 0]
                self.coll.stale = True
            else:
                self.coll.set_verts(cast(Any, moved))
        if self.cracks and has_field(run, "damage", field_step):
            segments = geo.crack_segments(geo.cracked(run, field_step, self.crack_threshold), disp, self.scale)
            self.lines.set_segments(cast(Any, segments))
        else:
            self.lines.set_segments(cast(Any, np.zeros((0, 2, 2))))


def title(
    run: RecordedRun,
    k: int,
    field_step: int,
    name: str,
    deformed: bool,
    scale: float,
    every: int | None,
    crack_threshold: float | None = None,
) -> str:
    """Two lines: step index ``k`` with its imposed displacement, load and (under another control
    than displacement) the controlled quantity (and NOT CONVERGED);
    the field, the exaggeration, the damage from which facets are drawn as cracks (None: no
    cracks drawn), and which step's fields were drawn if not k's own (``every``: the
    recording's usual gap between steps with raw fields)."""
    top = (
        f"step {int(run.step[k])} (steps {int(run.step[0])}-{int(run.step[-1])}): imposed displacement "
        f"{run.imposed_displacement[k]:.4g} {unit(run, 'length')}, load {run.load[k]:.4g} {unit(run, 'load')}"
    )
    if run.control != "displacement":
        top += f", {run.control} {run.control_value[k]:.4g} {run.control_unit}"
    if not bool(run.converged[k]):
        top += "  NOT CONVERGED"
    bottom = LABELS[name] + (f", deformed x{scale:.3g}" if deformed else "")
    if crack_threshold is not None:
        bottom += f"; cracks: damage >= {crack_threshold:g}" if crack_threshold > 0 else "; cracks: any damage"
    if field_step != k:
        bottom += f"; fields of step {int(run.step[field_step])}" + (
            f" (recorded every {_ordinal(every)} step)" if every and every > 1 else " (latest recorded)"
        )
    return top + "\n" + bottom


def specimen_limits(geo: Geometry, polys: np.ndarray | None = None, pad_extra: float = 0.0) -> Limits:
    """Data limits (mm) around the undeformed outlines and ``polys`` (deformed, (n, k, 2)) or
    ``pad_extra`` beyond the outlines, plus 2 %."""
    if polys is None:
        lo, hi = geo.lo - pad_extra, geo.hi + pad_extra
    else:
        flat = polys.reshape(-1, 2)
        lo, hi = np.minimum(flat.min(axis=0), geo.lo), np.maximum(flat.max(axis=0), geo.hi)
    pad = 0.02 * float(max(hi - lo))
    return (float(lo[0] - pad), float(hi[0] + pad), float(lo[1] - pad), float(hi[1] + pad))


def _specimen_box(limits: Limits, long_side: float) -> tuple[float, float]:
    """Axes width and height in inches for the data limits at equal aspect."""
    dx, dy = limits[1] - limits[0], limits[3] - limits[2]
    if dy >= dx:
        return max(long_side * dx / dy, 0.3 * long_side), long_side
    return long_side, max(long_side * dy / dx, 0.3 * long_side)


def layout(
    plt: Any, limits: Limits, curve: bool, dpi: float, height: float | None = None
) -> tuple[Figure, Axes, Axes, Axes | None]:
    """A figure (whole, even pixel sizes) with the specimen axes, its colour bar and (curve=True)
    the curve axes on the right, placed by hand (no tight or constrained layout: one draw per
    frame): (figure, specimen axes, colour-bar axes, curve axes or None). ``height``: inches of
    the specimen's long side."""
    long_side = height or (4.6 if curve else 5.5)
    w, h = _specimen_box(limits, long_side)
    left, bottom, top = 0.6, 0.45, 0.5
    gap, cbw, cbr = 0.12, 0.14, 0.65
    curve_w = 4.2 if curve else 0.0
    fig_w = left + w + gap + cbw + cbr + (curve_w + 0.5 if curve else 0.0)
    fig_h = bottom + max(h, 2.5 if curve else 0.0) + top
    # whole pixels, even for video encoders
    fig_w = 2 * np.ceil(fig_w * dpi / 2) / dpi
    fig_h = 2 * np.ceil(fig_h * dpi / 2) / dpi
    fig = plt.figure(figsize=(fig_w, fig_h), dpi=dpi)
    y0 = bottom + 0.5 * (fig_h - bottom - top - h)
    ax = fig.add_axes([left / fig_w, y0 / fig_h, w / fig_w, h / fig_h])
    cax = fig.add_axes([(left + w + gap) / fig_w, y0 / fig_h, cbw / fig_w, h / fig_h])
    cv = None
    if curve:
        x = left + w + gap + cbw + cbr + 0.45
        ch = min(max(h, 2.5), 3.6)
        cv = fig.add_axes(
            [x / fig_w, (bottom + 0.5 * (fig_h - bottom - top - ch)) / fig_h, (curve_w - 0.2) / fig_w, ch / fig_h]
        )
    return fig, ax, cax, cv


def axes_pixels(fig: Figure, ax: Axes) -> tuple[float, float, float, float]:
    """(left, top, right, bottom) of ``ax`` in image pixels, row 0 at the top (draws the figure)."""
    fig.canvas.draw()
    bb = ax.get_window_extent()
    H = fig.bbox.height
    return (float(bb.x0), float(H - bb.y1), float(bb.x1), float(H - bb.y0))


CURVE_X = "imposed_displacement"
CURVE_X_BUILTIN = (CURVE_X, "load_factor", "control")
"""The abscissae of the load curve besides the gauges: the imposed displacement and the load
factor lambda (the same values: the load-point displacement, mm) and the controlled quantity."""


def curve_x(run: RecordedRun, x: str = CURVE_X) -> np.ndarray:
    """The abscissa (s,) of the load curve in step order: the imposed displacement or the load
    factor lambda (both mm; they go back on a snap-back), the controlled quantity
    (``RecordedRun.control_value``, in ``control_unit``) or the readings of the recorded gauge
    ``x`` (``RecordedRun.gauges``, mm); InputError naming the choices otherwise."""
    if x in (CURVE_X, "load_factor"):
        return np.asarray(run.imposed_displacement, dtype=np.float64)
    if x == "control":
        return np.asarray(run.control_value, dtype=np.float64)
    if x not in run.gauges:
        choices = ", ".join([*CURVE_X_BUILTIN, *run.gauges])
        raise InputError(f"--x: {x!r} is neither a quantity of every run nor a recorded gauge; choices: {choices}")
    return np.asarray(run.gauges[x], dtype=np.float64)


def curve_label(run: RecordedRun, x: str = CURVE_X) -> str:
    """The axis label of abscissa ``x`` (see ``curve_x``), with its unit."""
    u = unit(run, "length")
    if x == "control":
        return f"{run.control_quantity} ({run.control_unit})"
    name = {CURVE_X: "imposed displacement", "load_factor": "load factor lambda"}.get(x, x)
    return f"{name} ({u})"


def draw_curve(ax: Axes, run: RecordedRun, marker_step: int | None = None, x_name: str = CURVE_X) -> Line2D:
    """The load (N) against the imposed displacement (or another abscissa ``x_name``, see
    ``curve_x``) from the origin into ``ax``, one line through the steps in their order (a
    snap-back shows as the abscissa going back), non-converged steps as red crosses; returns the
    circle marker, placed at step index ``marker_step`` if given."""
    along = curve_x(run, x_name)
    x = np.concatenate([[0.0], along])
    y = np.concatenate([[0.0], np.asarray(run.load, dtype=np.float64)])
    ax.plot(x, y, "-", color="C0", lw=1.2, marker="." if run.n_steps <= 200 else None, ms=3, label="load")
    bad = ~np.asarray(run.converged, dtype=bool)
    if bad.any():
        ax.plot(
            along[bad],
            run.load[bad],
            "x",
            color="C3",
            ms=7,
            mew=1.5,
            label=f"not converged ({int(bad.sum())})",
        )
    ax.set_xlabel(curve_label(run, x_name), fontsize=8)
    ax.set_ylabel(f"load ({unit(run, 'load')})", fontsize=8)
    ax.tick_params(labelsize=7)
    ax.grid(True, lw=0.6, color="0.88")
    ax.set_xlim(left=0)
    (marker,) = ax.plot([], [], "o", ms=7, mfc="none", mec="k", mew=1.5, zorder=5)
    if marker_step is not None:
        k = step_index(run, marker_step)
        marker.set_data([along[k]], [run.load[k]])
        marker.set_label(f"step {int(run.step[k])}")
    ax.legend(fontsize=7, loc="best")
    return marker
