"""The Rerun writer of fracture runs: ``RerunRecorder``, an Observer.

The layout of a recording (entity paths, timelines, names) is in ``latticefrac.record.schema``;
what is logged where is described in ``latticefrac.record.rerun_io``; how the file is kept safe
(the lock, the partial file renamed in place, signals, a full disk, the viewer check, the
options) in ``latticefrac.record.file_safety``; what is drawn for the viewer in
``latticefrac.record.drawing``.
"""

from __future__ import annotations

import json
import os
import uuid
import warnings
import weakref
from collections.abc import Iterable
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
import pyarrow as pa
import rerun as rr
import rerun.blueprint as rrb

from latticefrac.jsonio import dumps
from latticefrac.particles import facet_motion, incidence, move_points, particle_max
from latticefrac.record import (
    RecordingError,
    RecordingWriteError,
    check_crack_threshold,
    control_of,
    cracked_facets,
    raw_field,
    solver_name,
    step_log_line,
    strength_factor_of,
)
from latticefrac.record.drawing import (
    CRACK,
    closed_outlines,
    info_markdown,
    log_curve2d,
    log_static_drawing,
    log_strength_layer,
    make_blueprint,
    segments,
    strips,
    viridis,
)
from latticefrac.record.file_safety import (
    FULL_BELOW_BYTES,
    check_free_space,
    check_live_viewer,
    check_recorder_options,
    file_size,
    flush,
    lock_output,
    partial_path,
    settle_output,
    signals_deferred,
    write_failure,
)
from latticefrac.record.schema import (
    CRACK_THRESHOLD,
    DEFAULT_CONTROL,
    ENTITY,
    FIELDS,
    FORMAT,
    GAUGE_PREFIX,
    STEP_VALUES,
    STRENGTH_FIELD,
    TIMELINE_NM,
    TIMELINE_STEP,
    TOUGHNESS_FIELD,
    UNITS,
    VERSION,
    control_meta,
    field_shape,
    gauge_path,
    parse_fields,
)

if TYPE_CHECKING:
    from latticefrac.fracture import FractureProblem, StepResult

# per-step values (schema.STEP_VALUES) as plain Python numbers, by unit
_CAST = {"control": float, "mm": float, "N": float, "N mm": float, "s": float, "1": int, "bool": bool}


def _nm(value_mm: float) -> int:
    return int(round(float(value_mm) * 1e6))


# ------------------------------------------------------------------------------------- writer
class RerunRecorder:
    """An Observer that records a fracture run into an ``.rrd`` file and/or a live viewer.

    path: the ``.rrd`` file (its folder must exist; written as ``partial_path(path)`` and renamed
    onto ``path`` by ``finish``, see ``latticefrac.record.file_safety``; the constructor takes the
    lock and raises InputError if another run records to ``path``); live: False, True (connect to a
    running viewer at ``rerun+http://127.0.0.1:9876/proxy``), a ``rerun+http://host:port/proxy``
    URL (both checked by ``check_live_viewer`` here, before the run), or ``"spawn"`` (start a
    viewer; not for tests or headless machines); path and live together write the file and
    stream (a tee). fields: raw fields stored as float32, any of damage, stress, displacement;
    every: raw fields are logged on the steps k (counted from 0 in the order seen) with
    k % every == 0, and ``finish`` logs the last step seen if it was not one of them, so a
    finished (or interrupted but finished()) recording matches
    ``recorded_run_from_steps(..., every=every)``; a process killed before ``finish`` lacks the
    last step's fields (and the file footer). color_by: what colours the particles: damage (max
    over the particle's facets), max_stress (max facet normal stress over the particle's
    elements, Fig. 18) or displacement (magnitude). deformed: also log the deformed outlines
    (rigid motion of each particle, scaled by ``exaggeration``; default 5 % of the specimen size
    over the largest imposed displacement). crack_threshold: the damage from which a facet is
    drawn as a crack (``schema.CRACK_THRESHOLD``, open cracks; 0: every damaged facet), stated in
    the run's info. The problem's gauges (``FractureProblem.gauges``) are recorded per step (mm)
    with their own plot. Every step is flushed, so an interrupted run keeps every finished step.
    Each step records the linear solver it used (its name), what it controlled
    (``StepResult.control_value``) and the load factor lambda (``imposed_displacement``, mm); the
    control mode is ``info["control"]``, else ``info["parameters"]["control"]`` (the scenes'),
    else ``displacement``.
    """

    def __init__(
        self,
        path: str | os.PathLike | None = None,
        *,
        live: bool | str = False,
        fields: str | Iterable[str] = FIELDS,
        every: int = 1,
        color_by: str = "damage",
        deformed: bool = False,
        exaggeration: float | None = None,
        application_id: str = "latticefrac",
        viewer_timeout: float = 2.0,
        crack_threshold: float = CRACK_THRESHOLD,
    ) -> None:
        check_recorder_options(path, live, every, color_by, exaggeration, application_id)
        self.crack_threshold = check_crack_threshold(crack_threshold)
        self.fields = parse_fields(fields, "fields")
        if live is True or (isinstance(live, str) and live != "spawn"):
            check_live_viewer(None if live is True else live, viewer_timeout)
        self.path: Path | None = None if path is None else Path(path)
        self.partial_path: Path | None = None if path is None else partial_path(path)
        self.live, self.every, self.color_by = live, int(every), color_by
        self.deformed = bool(deformed)
        self.exaggeration = None if exaggeration is None else float(exaggeration)
        self.application_id = application_id
        self.stream: rr.RecordingStream | None = None
        self.blueprint: rrb.Blueprint | None = None
        self.steps_logged = 0
        self._finished = self._failed = self._stuck = False
        self._step_bytes = 0  # what the last flush wrote
        self._last: tuple[int, StepResult] | None = None  # (k, result) of the last step seen
        self._last_fields_k: int | None = None
        self._lock_fd: int | None = None
        if self.path is not None and self.partial_path is not None:
            self._lock_fd = lock_output(self.path, self.partial_path)
            # a recorder dropped unused (the CLI refusing the run) removes its empty file and unlocks
            self._unlock = weakref.finalize(self, settle_output, self._lock_fd, self.partial_path, self.path, False)

    def close(self) -> None:
        """Release the lock of a recorder that will not record (never started); removes its empty file."""
        if self.stream is None:
            self._finished = True
            self._settle(keep=False)

    def _settle(self, keep: bool) -> None:
        """Rename the partial file onto ``path`` (keep) or remove it if empty; release the lock."""
        if self._lock_fd is not None and self.path is not None and self.partial_path is not None:
            fd, self._lock_fd = self._lock_fd, None
            self._unlock.detach()
            settle_output(fd, self.partial_path, self.path, keep)

    # -------------------------------------------------------------------------------- start
    def start(self, problem: FractureProblem, info: dict) -> None:
        """Open the file / the viewer and log the static data: metadata, lattice, outlines,
        blueprint. info: ``scene``, ``parameters``, ``solver`` (the requested one) and ``control``
        (the control mode; default: ``parameters["control"]``, else displacement)."""
        if self.stream is not None or self._finished:
            raise RecordingError("RerunRecorder.start called twice: use one recorder per run")
        info = dict(info or {})
        self.problem = problem
        self.scene = str(info.get("scene", ""))
        self.parameters = dict(info.get("parameters") or {})
        self.solver = str(info.get("solver", self.parameters.get("solver", "")))
        self.control = control_of(str(info.get("control") or self.parameters.get("control") or DEFAULT_CONTROL[0]))
        self._prepare(problem)
        self.gauges = tuple(problem.gauges)
        self.blueprint = make_blueprint(self._bounds, self.color_by, self.deformed, self.gauges, self.control[1:])
        stream = rr.RecordingStream(self.application_id, recording_id=str(uuid.uuid4()))
        self.stream = stream
        try:
            self._open_sinks(stream)
            stream.set_log_time_enabled(False)
            stream.set_log_tick_enabled(False)
            if self.scene:
                stream.send_recording_name(self.scene)
            self._log_static()
            self._flush("while writing the static data", "nothing was recorded")
        except BaseException:
            self._finished = True
            try:
                if not self._stuck:
                    stream.disconnect()
            finally:
                if self.partial_path is not None and self._lock_fd is not None:
                    os.ftruncate(self._lock_fd, 0)  # nothing usable was written: leave no file
                self._settle(keep=False)
            raise

    def _prepare(self, problem: FractureProblem) -> None:
        """Geometry of the drawing: outlines, bounds, colour scales, particle <- element incidence."""
        lat = problem.lattice
        particles = lat.particles
        self._has_particles = particles is not None and lat.n_nodes > 0 and len(particles.vertices) > 0
        if particles is not None and self._has_particles:
            verts = np.asarray(particles.vertices, float)
            offsets = np.asarray(particles.offsets, np.int64)
        else:
            verts, offsets = np.zeros((0, 2)), np.zeros(lat.n_nodes + 1, np.int64)
        self._verts, self._offsets = verts, offsets
        pts = np.concatenate([lat.nodes, verts]) if len(verts) else np.asarray(lat.nodes, float)
        (x0, y0), (x1, y1) = pts.min(axis=0), pts.max(axis=0)
        self._bounds = (float(x0), float(y0), float(x1), float(y1))
        size = max(x1 - x0, y1 - y0, 1e-300)
        targets = np.abs(np.asarray(problem.targets, float))
        self._u_max = float(targets.max()) if len(targets) else 1.0
        self._exaggeration = (
            self.exaggeration if self.exaggeration is not None else 0.05 * size / max(self._u_max, 1e-300)
        )
        factor = 1.0 if problem.strength_factor is None else np.max(problem.strength_factor)
        self._strength = float(problem.law.tensile_strength * factor)
        self._incidence = incidence(lat.elements, lat.n_nodes)
        if self._has_particles:
            self._outline_index, self._outline_offsets = closed_outlines(offsets)
            self._vertex_particle = np.repeat(np.arange(lat.n_nodes), np.diff(offsets))
        self._outlines = strips(verts[self._outline_index], self._outline_offsets) if self._has_particles else None
        self._curve: list[tuple[float, float]] = []

    def _particle_values(self, result: StepResult) -> tuple[np.ndarray, float, float]:
        if self.color_by == "damage":
            return particle_max(self._incidence, np.asarray(result.damage).max(axis=1)), 0.0, 1.0
        if self.color_by == "max_stress":
            return particle_max(self._incidence, np.asarray(result.stress)[:, :, 0].max(axis=1)), 0.0, self._strength
        d = np.asarray(result.displacement).reshape(-1, 3)
        return np.hypot(d[:, 0], d[:, 1]), 0.0, self._u_max

    def _open_sinks(self, stream: rr.RecordingStream) -> None:
        bp, live, target = self.blueprint, self.live, self.partial_path
        try:
            if target is not None and live is False:
                stream.save(target, default_blueprint=bp)
            elif target is None:
                if live == "spawn":
                    stream.spawn(default_blueprint=bp)
                else:
                    stream.connect_grpc(None if live is True else str(live), default_blueprint=bp)
            else:  # file and viewer
                if live == "spawn":
                    stream.spawn(connect=False)
                url = None if live is True or live == "spawn" else str(live)
                stream.set_sinks(rr.FileSink(str(target)), rr.GrpcSink(url), default_blueprint=bp)
        except RuntimeError as exc:
            if self.path is None:
                raise RecordingError(f"live: cannot stream to the Rerun viewer: {exc}") from exc
            raise write_failure(self.path, exc, "when opening it", "nothing was recorded") from exc

    def _flush(self, what: str, kept: str) -> None:
        """Flush to the sinks (``outputs.flush``); remembers the bytes the step took and a failure."""
        assert self.stream is not None
        before = file_size(self.partial_path)
        try:
            flush(self.stream, self.path, self.partial_path, what, kept)
        except RecordingError as exc:
            self._failed = True
            self._stuck = bool(getattr(exc, "stuck", False))
            raise
        self._step_bytes = max(file_size(self.partial_path) - before, 0)

    def _log_static(self) -> None:
        s, problem, lat = self.stream, self.problem, self.problem.lattice
        assert s is not None
        n, m, g = lat.n_nodes, lat.n_elements, problem.gauss_points
        meta: dict[str, Any] = dict(
            format=FORMAT,
            version=VERSION,
            scene=self.scene,
            parameters_json=dumps(self.parameters),
            units_json=dumps(UNITS),
            solver=self.solver,
            gauss_points=int(g),
            n_nodes=int(n),
            n_elements=int(m),
            fields=list(self.fields) or [""],
            every=int(self.every),
            color_by=self.color_by,
            deformed=bool(self.deformed),
            exaggeration=float(self._exaggeration),
            field_shapes_json=dumps({name: field_shape(name, n, m, g) for name in FIELDS}),
            crack_threshold=float(self.crack_threshold),
            gauges_json=dumps(list(self.gauges)),
            **control_meta(*self.control),
        )
        s.log(ENTITY.meta, rr.AnyValues(**meta), static=True)
        flat = {
            "nodes": (lat.nodes, np.float64),
            "elements": (lat.elements, np.int64),
            "facets": (lat.facets, np.float64),
            "particle_vertices": (self._verts, np.float64),
            "particle_offsets": (self._offsets, np.int64),
        }
        arrays = {k: pa.array(np.ascontiguousarray(v, t).reshape(-1)) for k, (v, t) in flat.items()}
        s.log(ENTITY.lattice, rr.AnyValues(**arrays), static=True)
        info = info_markdown(
            problem,
            scene=self.scene,
            parameters=self.parameters,
            solver=self.solver,
            color_by=self.color_by,
            scale=(self._strength, self._u_max),
            exaggeration=self._exaggeration if self.deformed else None,
            fields=self.fields,
            every=self.every,
            crack_threshold=self.crack_threshold,
        )
        toughness = strength_factor_of(problem, "toughness_factor")
        if toughness is not None:
            s.log(ENTITY.strength, rr.AnyValues(**{TOUGHNESS_FIELD: pa.array(toughness.reshape(-1))}), static=True)
            info += f"\n\nG_f factor per Gauss point: `{TOUGHNESS_FIELD}` at `{ENTITY.strength}`.\n"
        factor = strength_factor_of(problem)
        if factor is not None:
            s.log(ENTITY.strength, rr.AnyValues(**{STRENGTH_FIELD: pa.array(factor.reshape(-1))}), static=True)
            lo, hi = log_strength_layer(s, lat, factor)
            info += (
                f"\n\nStrength layer `{ENTITY.strength_layer}` (hidden at first): facets coloured by their mean "
                f"f_n factor, {lo:.4g} (dark) to {hi:.4g} (yellow); the factor per Gauss point is "
                f"`{STRENGTH_FIELD}` at `{ENTITY.strength}`.\n"
            )
        s.log(ENTITY.info, rr.TextDocument(info, media_type="text/markdown"), static=True)
        s.log(ENTITY.summary, rr.TextDocument("*running...*", media_type="text/markdown"), static=True)
        log_static_drawing(s, lat, self._outlines, self._bounds, self.control[1:])
        for name in self.gauges:
            s.log(gauge_path(name), rr.SeriesLines(names=f"{name} (mm)", widths=2.0), static=True)

    def _log_control(self, result: StepResult) -> None:
        """What the step controlled and the load factor lambda (mm), Scalars along the timelines."""
        assert self.stream is not None
        self.stream.log(ENTITY.control, rr.Scalars(float(result.control_value)))
        self.stream.log(ENTITY.load_factor, rr.Scalars(float(result.imposed_displacement)))

    # --------------------------------------------------------------------------------- step
    def step(self, result: StepResult) -> None:
        """Log one finished step (see ``rerun_io``) and flush it to the file; SIGINT/SIGTERM
        wait until it is written. RecordingWriteError if the write fails (a full disk)."""
        if self.stream is None:
            raise RecordingError("RerunRecorder.step called before start")
        if self._finished:
            raise RecordingError("RerunRecorder.step called after finish")
        if self._failed:
            raise RecordingError("RerunRecorder.step called after a failed write")
        k = self.steps_logged
        if self.path is not None:
            # room for two steps like the last one and a footer (~2 % of the file), before writing
            need = 2 * self._step_bytes + file_size(self.partial_path) // 20 + FULL_BELOW_BYTES
            check_free_space(self.path, need, f"before step {result.step}")
        with signals_deferred():
            self.stream.set_time(TIMELINE_STEP, sequence=int(result.step))
            self.stream.set_time(TIMELINE_NM, sequence=_nm(result.imposed_displacement))
            self._log_specimen(result)
            if self.fields and k % self.every == 0:
                self._log_fields(result, k)
            self._log_curve(result)
            self._flush(f"while writing step {result.step}", f"the {k} steps before it stay readable")
            self._last = (k, result)
            self.steps_logged = k + 1

    def _log_specimen(self, result: StepResult) -> None:
        s, lat = self.stream, self.problem.lattice
        assert s is not None
        values, lo, hi = self._particle_values(result)
        colors = viridis(values, lo, hi)
        cracked = cracked_facets(result.damage, self.crack_threshold)
        facets = np.asarray(lat.facets)
        if self._has_particles:
            s.log(ENTITY.particles, rr.LineStrips2D.from_fields(colors=colors))
        else:
            s.log(ENTITY.nodes, rr.Points2D.from_fields(colors=colors))
        s.log(ENTITY.cracks, rr.LineStrips2D(segments(facets[cracked]), radii=-2.0, colors=CRACK, draw_order=40.0))
        if not self.deformed:
            return
        d = np.asarray(result.displacement, float).reshape(-1, 3)
        if self._has_particles:
            owner = self._vertex_particle
            moved = move_points(self._verts, lat.nodes[owner], d[owner], self._exaggeration)
            outlines = strips(moved[self._outline_index], self._outline_offsets)
            s.log(ENTITY.deformed, rr.LineStrips2D(outlines, radii=-0.75, colors=colors, draw_order=11.0))
        ends = facets[cracked]
        moved_ends = ends + self._exaggeration * facet_motion(ends, lat.elements[cracked], lat.nodes, d)
        cracks = rr.LineStrips2D(segments(moved_ends), radii=-2.0, colors=CRACK, draw_order=41.0)
        s.log(ENTITY.deformed_cracks, cracks)

    def _log_curve(self, result: StepResult) -> None:
        """The per-step values, the load series, the normalised curve so far and the log line."""
        s = self.stream
        assert s is not None
        values: dict[str, Any] = {
            name: _CAST[unit](getattr(result, name)) for name, unit in STEP_VALUES.items() if unit in _CAST
        }
        values["solver"] = solver_name(result)
        for name in self.gauges:
            values[GAUGE_PREFIX + name] = float(result.gauges[name])
            s.log(gauge_path(name), rr.Scalars(float(result.gauges[name])))
        s.log(ENTITY.steps, rr.AnyValues(**values))
        s.log(ENTITY.load, rr.Scalars(float(result.load)))
        self._log_control(result)
        s.log(ENTITY.cracked, rr.Scalars(float(result.cracked_gauss_points)))
        self._curve.append((float(result.imposed_displacement), float(result.load)))
        log_curve2d(s, self._curve, self._u_max)
        level = rr.TextLogLevel.INFO if result.converged else rr.TextLogLevel.WARN
        s.log(ENTITY.log, rr.TextLog(step_log_line(result), level=level))

    def _log_fields(self, result: StepResult, k: int) -> None:
        assert self.stream is not None
        raw = {
            name: pa.array(np.ascontiguousarray(raw_field(result, name), dtype=np.float32).reshape(-1))
            for name in self.fields
        }
        self.stream.log(ENTITY.fields, rr.AnyValues(**raw))
        self._last_fields_k = k

    # ------------------------------------------------------------------------------- finish
    def finish(self, summary: dict) -> None:
        """Log the summary, the last step's fields (if ``every`` skipped it), write the footer,
        close and rename the file onto ``path``; SIGINT/SIGTERM wait until that is done. Safe to
        call after an exception, before ``start`` (nothing to close: see ``close``) and more
        than once; errors
        while closing an interrupted run are turned into warnings so they do not hide the
        interruption, except RecordingWriteError."""
        if self._finished or self.stream is None:
            return
        self._finished = True
        summary = dict(summary or {})
        interrupted = bool(summary.get("interrupted"))
        with signals_deferred(redeliver=not interrupted):
            try:
                self._close_stream(summary)
            except RecordingWriteError:
                raise
            except Exception as exc:
                if not interrupted:
                    raise
                warnings.warn(
                    f"closing the Rerun recording after an interruption failed: {exc!r}", RuntimeWarning, stacklevel=2
                )
            finally:
                self._settle(keep=True)

    def _close_stream(self, summary: dict) -> None:
        s = self.stream
        assert s is not None
        try:
            if self._failed:
                return
            if self._last is not None and self.fields and self._last_fields_k != self._last[0]:
                k, result = self._last
                s.set_time(TIMELINE_STEP, sequence=int(result.step))
                s.set_time(TIMELINE_NM, sequence=_nm(result.imposed_displacement))
                self._log_fields(result, k)
            text = dumps(summary)
            s.log(ENTITY.summary, rr.AnyValues(summary_json=text), static=True)
            pretty = "```json\n" + json.dumps(json.loads(text), indent=2) + "\n```"
            s.log(ENTITY.summary, rr.TextDocument(pretty, media_type="text/markdown"), static=True)
            kept = f"the {self.steps_logged} steps recorded stay readable (the file has no footer)"
            self._flush("while writing the summary", kept)
        finally:
            if not self._stuck:
                s.disconnect()

    # context-manager use outside ``latticefrac.fracture.execute``
    def __enter__(self) -> RerunRecorder:
        return self

    def __exit__(self, exc_type: Any, exc: Any, tb: Any) -> Literal[False]:
        self.finish({"steps": self.steps_logged, "interrupted": exc_type is not None})
        return False
