"""Pictures and movies of a recorded fracture run, drawn without a window.

The only input is a ``latticefrac.record.RecordedRun`` (read back from an ``.rrd`` file or built
in memory by ``recorded_run_from_steps``). Everything is drawn with matplotlib's Agg backend:

- ``render_step(run, "step.png", step=-1, field="damage")``: one step like the paper's Fig. 18,
  particles as filled polygons coloured by a field, optionally deformed, cracked facets drawn as
  dark segments, a colour bar, step / imposed displacement / load in the title;
- ``render_curve(run, "curve.png")``: the load-displacement curve (Figs. 15, 17);
- ``render_movie(run, "run.mp4")`` / ``"run.gif"``: every recorded step, the specimen beside the
  curve with a marker moving along it (one figure reused, only colours / outlines updated);
- ``render(run, out, ...)``: chooses one of these by the suffix of ``out``.

The pieces: ``viz.geometry`` (fields, steps, particle geometry; no matplotlib), ``viz.view``
(layout, the specimen view, title, curve), ``viz.movie`` (frames, encoders) and this module
(single images and the dispatch).

Fields (``latticefrac.record.schema.COLOR_BY``): ``damage`` (max damage over the particle's
elements and their Gauss points), ``max_stress`` (max facet normal stress of the particle's
elements, MPa; ``stress`` is accepted too) and ``displacement`` (magnitude of (u, v), mm).

Steps are indices into the recorded steps (0 the first, -1 the last), as in ``run.step[k]``.
A recording may keep the raw fields only every N-th step: a step without them is drawn with the
latest earlier step that has them, and the title says so.
"""

from __future__ import annotations

import inspect
import os
import time
from pathlib import Path
from typing import Any

from latticefrac.errors import InputError
from latticefrac.record import RecordedRun
from latticefrac.record.schema import CRACK_THRESHOLD
from viz.geometry import (
    FIELDS,
    SOURCE,
    Geometry,
    check_field,
    check_run,
    exaggeration_for,
    fields_at,
    missing_message,
    raw_field,
    record_every,
    step_index,
)
from viz.movie import MOVIE_SUFFIXES, find_ffmpeg, render_movie
from viz.view import (
    CURVE_X,
    Rendered,
    SpecimenView,
    axes_pixels,
    color_norm,
    curve_x,
    draw_curve,
    layout,
    pyplot,
    specimen_limits,
    title,
)

__all__ = ["FIELDS", "Geometry", "Rendered", "find_ffmpeg", "render", "render_curve", "render_movie", "render_step"]

SUFFIXES = (".png",) + MOVIE_SUFFIXES


def render_curve(
    run: RecordedRun, path: str | os.PathLike, marker_step: int | None = None, dpi: float = 120, x: str = CURVE_X
) -> Rendered:
    """The load-displacement curve (Figs. 15, 17) as a PNG: the load (N) against the imposed
    displacement (mm), or against ``x``: ``load_factor`` (lambda, mm), ``control`` (the
    controlled quantity, ``RecordedRun.control_value``) or a recorded gauge (mm, e.g. ``cmod``),
    from the origin through the steps in their order (a snap-back goes back), non-converged
    steps marked with red crosses; a circle at ``marker_step`` (a step index) if given."""
    check_run(run)
    curve_x(run, x)
    plt = pyplot()
    path = Path(path)
    fig = plt.figure(figsize=(5.5, 4.0), dpi=dpi)
    ax = fig.add_axes([0.14, 0.13, 0.82, 0.77])
    draw_curve(ax, run, marker_step, x)
    against = {CURVE_X: "displacement", "load_factor": "load factor", "control": run.control_quantity}.get(x, x)
    ax.set_title(f"{run.scene or 'fracture run'}: load-{against}, {run.n_steps} steps", fontsize=9)
    try:
        fig.savefig(path, dpi=dpi)
    finally:
        plt.close(fig)
    return Rendered(path, "curve", steps=tuple(range(run.n_steps)))


def _field_step(run: RecordedRun, need: list[str], k: int, cracks: bool) -> int:
    """The step index whose raw fields draw step index k: the latest <= k with ``need`` (and
    damage for the cracks, if some such step has it); InputError if none has them."""
    j = fields_at(run, need + (["damage"] if cracks else []), k)
    if j is None and cracks:
        j = fields_at(run, need, k)
    if j is None:
        if fields_at(run, need, run.n_steps - 1) is None:
            raise InputError(missing_message(run, need))
        raise InputError(
            f"no step up to index {k} has the {', '.join(need)} field(s); the first that does is "
            f"later: draw a later step"
        )
    return j


def render_step(
    run: RecordedRun,
    path: str | os.PathLike,
    step: int = -1,
    field: str = "damage",
    deformed: bool = False,
    exaggeration: float | None = None,
    cracks: bool = True,
    crack_threshold: float = CRACK_THRESHOLD,
    curve: bool = False,
    outlines: bool | None = None,
    cmap: str | None = None,
    clim: tuple[float, float] | None = None,
    dpi: float = 150,
) -> Rendered:
    """One step as a PNG (Fig. 18): particles coloured by ``field`` (damage / max_stress /
    displacement), optionally ``deformed`` (rigid particle motions times ``exaggeration``, by
    default the largest displacement drawn as 5 % of the specimen size), cracked facets (any
    damage >= ``crack_threshold``, by default open cracks; 0: any damage) as dark segments,
    colour bar, title with step, imposed displacement, load and the crack threshold. ``curve=True`` puts the load-displacement curve beside it. ``outlines``:
    thin particle outlines (default: up to 3000 particles); ``cmap``, ``clim`` (low, high).
    ``step`` indexes the recorded steps (-1: the last); if it has no raw fields, the latest
    earlier step that has them is drawn and the title says so."""
    check_run(run)
    name = check_field(field)
    k = step_index(run, step)
    geo = Geometry(run)
    need = [SOURCE[name]] + (["displacement"] if deformed else [])
    j = _field_step(run, need, k, cracks)
    notes = (
        () if j == k else (f"step index {k} has no raw {', '.join(need)} fields: drawn with those of step index {j}",)
    )
    scale = exaggeration_for(geo, run, [j], exaggeration) if deformed else 0.0
    limits = specimen_limits(geo, geo.deformed(raw_field(run, "displacement", j), scale) if deformed else None)
    values = geo.values(run, name, j)
    plt = pyplot()
    path = Path(path)
    fig, ax, cax, cv = layout(plt, limits, curve, dpi)
    try:
        norm = color_norm(name, [values], clim)
        view = SpecimenView(
            fig, ax, cax, run, geo, name, norm, cmap, deformed, scale, cracks, outlines, limits, crack_threshold
        )
        view.show(j)
        every = record_every(run, SOURCE[name])
        shown = crack_threshold if cracks else None
        fig.suptitle(title(run, k, j, name, deformed, scale, every, shown), fontsize=8, y=0.995, va="top")
        if cv is not None:
            draw_curve(cv, run, k)
        t0 = time.perf_counter()
        pixels = axes_pixels(fig, ax)
        fig.savefig(path, dpi=dpi)
        seconds = time.perf_counter() - t0
        size = (int(round(fig.bbox.width)), int(round(fig.bbox.height)))
    finally:
        plt.close(fig)
    return Rendered(
        path,
        "step",
        steps=(k,),
        field_steps=(j,),
        notes=notes,
        frames=1,
        exaggeration=scale if deformed else None,
        axes_pixels=pixels,
        limits=limits,
        image_size=size,
        draw_seconds=seconds,
    )


def render(run: RecordedRun, out: str | os.PathLike, step: int | None = None, **options: Any) -> Rendered:
    """By the suffix of ``out``: ``.png`` -> ``render_step`` (the last step, or ``step``),
    ``.mp4`` / ``.gif`` -> ``viz.movie.render_movie`` (up to ``step`` if given). ``options`` are
    the keyword arguments of that function (InputError naming those that do not apply)."""
    out = Path(out)
    suffix = out.suffix.lower()
    if suffix not in SUFFIXES:
        raise InputError(
            f"output file {str(out)!r}: suffix {out.suffix or '(none)'!r} is not one of {', '.join(SUFFIXES)}"
        )
    target = render_step if suffix == ".png" else render_movie
    allowed = set(inspect.signature(target).parameters) - {"run", "path", "step"}
    unknown = sorted(set(options) - allowed)
    if unknown:
        raise InputError(
            f"option(s) {', '.join(unknown)} do not apply to {suffix} output (allowed: {', '.join(sorted(allowed))})"
        )
    if suffix == ".png":
        return render_step(run, out, step=-1 if step is None else step, **options)
    return render_movie(run, out, step=step, **options)
