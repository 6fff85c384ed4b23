"""Rerun recordings of fracture runs: the writer (``RerunRecorder``, an Observer), the reader
(``read_rrd``, ``inspect_rrd``), ``verify_rrd`` and ``check_live_viewer``. Import them from here.

Every Rerun call of latticefrac lives in ``latticefrac.record`` (built on rerun-sdk 0.41; its API
changes between releases): the writer in ``writer`` (drawing helpers in ``drawing``), the reader
and the salvage of cut-short files in ``reader``, the file safety (lock, partial file renamed in
place, deferred signals, a full disk) in ``file_safety``; entity paths and names in ``schema``.
A recording is one ``.rrd`` file (or a live stream to a viewer) holding:

static (once, at ``start``)
    ``/run/meta``      AnyValues: format, version, scene, parameters (JSON), units (JSON), solver
                       (requested), gauss_points, n_nodes, n_elements, fields, every, color_by,
                       deformed, exaggeration, field_shapes_json (the shapes of the flat raw fields),
                       crack_threshold, gauges_json, control (the control mode: displacement,
                       cmod, dissipation, events), control_quantity and control_unit (what
                       ``control_value`` holds, ``fracture.control.CURVE_QUANTITY``); a recording
                       without control (older) reads as displacement control
    ``/run/lattice``   AnyValues: nodes, elements, facets, particle_vertices, particle_offsets,
                       flat, float64 / int64 (bit-exact; the drawn geometry below is float32)
    ``/run/info``      TextDocument (markdown): scene, parameters, units, solver, colour scale
    ``/specimen``      Transform3D flipping y (2D views are y-down) so the specimen shows y up
    ``/specimen/particles``  LineStrips2D, closed particle outlines (per-step colours below)
    ``/specimen/nodes``, ``/specimen/members``, ``/specimen/facets``  Points2D / LineStrips2D
                       (hidden in the stored blueprint; tick them on in the viewer)
    ``/curve/load``    SeriesLines style of the load series
    ``/curve/control``, ``/curve/load_factor``  SeriesLines styles (the controlled quantity, lambda)
    ``/curve2d``       flip transform and axes of the normalised load-displacement strip
    the blueprint      specimen view beside the load (time-series) view, the controlled quantity
                       (titled with its quantity and unit), the gauges, the normalised curve, and
                       tabs of the text log, info, summary, load factor and cracked Gauss points

per step (timelines ``step`` = sequence k and ``imposed_displacement_nm`` = round(lambda 1e6);
lambda, the load factor = the load-point displacement in mm, goes back on a snap-back under
indirect control, and so does that timeline: plot against ``step``)
    ``/specimen/particles``  colours only, by ``color_by`` (viridis; damage 0..1, max_stress
                       0..f_n, displacement 0..max|targets|)
    ``/specimen/cracks``     cracked facets (any Gauss point with damage > 0) as segments
    ``/specimen/deformed``, ``/specimen/deformed/cracks``  deformed outlines (``deformed=True``)
    ``/fields``        AnyValues damage (m*g), stress (m*g*2, MPa), displacement (n*3: u, v, theta),
                       flat float32, on the steps k with k % every == 0 and on the last step seen
                       (logged by ``finish``; see ``RerunRecorder``)
    ``/run/steps``     AnyValues imposed_displacement (lambda, mm, float64), control_value (what
                       the step controlled, in ``control_unit``), load (N), iterations,
                       converged, cracked_gauss_points, substeps, energies, solver (the name of
                       the linear solver used), gauge_NAME (mm)
    ``/curve/load``    Scalars: the load (N), along both timelines
    ``/curve/control`` Scalars: ``StepResult.control_value`` (imposed displacement mm, gauge
                       reading mm, the softening law's dissipated energy N mm, or load factor mm)
    ``/curve/load_factor``  Scalars: lambda (mm), the imposed displacement
    ``/gauges/NAME``   Scalars: the gauges' readings (mm)
    ``/curve2d/curve`` the curve so far as a line strip (u / |u_final|, load / peak so far): a
                       view along ``imposed_displacement_nm`` sorts by it, which breaks snap-back
    ``/stats/cracked_gauss_points``  Scalars
    ``/log``           TextLog, one line per step (``step_log_line``)

at ``finish``: ``/run/summary`` (AnyValues ``summary_json`` and a TextDocument), then the footer.

``run.rrd`` is written as ``run.partial.rrd`` until ``finish`` renames it; a killed run leaves
that file, which the reader reads to its last complete step (``TruncatedRecordingWarning``).
"""

from latticefrac.record import (
    NotARecordingError,
    RecordingError,
    RecordingWriteError,
    TruncatedRecordingWarning,
)
from latticefrac.record.file_safety import DEFAULT_VIEWER, LIVE_SCHEMES, check_live_viewer, partial_path
from latticefrac.record.reader import complete_messages, inspect_rrd, read_rrd, rerun_executable, verify_rrd
from latticefrac.record.schema import FORMAT, VERSION
from latticefrac.record.writer import RerunRecorder

__all__ = [
    "DEFAULT_VIEWER",
    "FORMAT",
    "LIVE_SCHEMES",
    "VERSION",
    "NotARecordingError",
    "RecordingError",
    "RecordingWriteError",
    "RerunRecorder",
    "TruncatedRecordingWarning",
    "check_live_viewer",
    "complete_messages",
    "inspect_rrd",
    "partial_path",
    "read_rrd",
    "rerun_executable",
    "verify_rrd",
]
