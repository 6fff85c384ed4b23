"""Reading Rerun recordings of fracture runs back: ``read_rrd``, ``inspect_rrd``, ``verify_rrd``.

The reader gathers all chunks of each entity (``latticefrac.record.schema.ENTITY``) and keeps
the last row per step. It reads what a writer can leave behind, not only finished files:

* no footer (a writer killed outright, a copy taken during a run): Rerun reads the messages;
* cut short inside a message (a full disk, a partial copy): Rerun refuses the whole file, so
  the reader copies the complete messages at its start into a temporary file and reads that
  (the salvage). It walks the framing that rerun-sdk 0.41 writes: a 12-byte stream header
  (``RRF2``, version, options), then messages of a 16-byte header (kind u64, payload length
  u64, little-endian) and the payload; kind 0 ends the stream and is followed by the footer.

Either way only complete steps are kept (the per-step values and log line, and the raw fields
where the writer logs them), and a ``TruncatedRecordingWarning`` names the steps recovered;
``inspect_rrd`` reports ``complete: False``. A file that is no recording at all (empty, text,
a folder, another program's ``.rrd``) is an ``InputError`` (``NotARecordingError``).
"""

from __future__ import annotations

import json
import os
import shutil
import struct
import subprocess
import sys
import tempfile
import warnings
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
from rerun.chunk import RrdReader

from latticefrac.errors import InputError
from latticefrac.record import NotARecordingError, RecordedRun, RecordingError, TruncatedRecordingWarning
from latticefrac.record.schema import (
    DEFAULT_CONTROL,
    ENTITY,
    FORMAT,
    GAUGE_PREFIX,
    META_KEYS,
    STRENGTH_FIELD,
    TIMELINE_STEP,
    TOUGHNESS_FIELD,
    field_shape,
)

RRD_MAGIC = b"RRF2"
_STREAM_HEADER = 12
_MESSAGE_HEADER = struct.Struct("<QQ")  # kind, payload length
_MESSAGE_KINDS = (1, 2, 3)  # store info, Arrow data, blueprint activation; 0 is the end
_ROW_ID = "rerun.controls.RowId"
_PER_STEP = (
    "imposed_displacement",
    "control_value",
    "load",
    "iterations",
    "converged",
    "cracked_gauss_points",
    "solver",
)


# ------------------------------------------------------------------------------------ opening
def _checked_file(path: Path) -> int:
    """The size of ``path`` if it can be a recording; InputError otherwise."""
    if path.is_dir():
        raise NotARecordingError(f"recording {str(path)!r} is a folder, not an .rrd file")
    if not path.is_file():
        raise InputError(f"recording {str(path)!r}: no such file")
    size = path.stat().st_size
    with open(path, "rb") as f:
        magic = f.read(len(RRD_MAGIC))
    if size == 0:
        raise NotARecordingError(f"recording {str(path)!r} is empty (0 bytes): not a Rerun recording")
    if magic != RRD_MAGIC:
        raise NotARecordingError(f"{str(path)!r} is not a Rerun recording (it does not start with {RRD_MAGIC!r})")
    return size


def complete_messages(path: str | os.PathLike) -> int:
    """Bytes at the start of an ``.rrd`` file made of whole messages (the stream header and
    every message before the end-of-stream one, an unknown kind or one running past the end)."""
    size = os.path.getsize(path)
    pos = _STREAM_HEADER
    with open(path, "rb") as f:
        while pos + _MESSAGE_HEADER.size <= size:
            f.seek(pos)
            kind, length = _MESSAGE_HEADER.unpack(f.read(_MESSAGE_HEADER.size))
            end = pos + _MESSAGE_HEADER.size + length
            if kind not in _MESSAGE_KINDS or end > size:
                break
            pos = end
    return min(pos, size)


def _load(path: Path) -> tuple[int, list, bool]:
    """(blueprints, chunks, footer) of a readable file; RuntimeError/ValueError/OSError if not."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        reader = RrdReader(path)
        blueprints = len(reader.blueprints())
        chunks = list(reader.stream())
    footer = not any("no footer" in str(w.message) for w in caught)
    for w in caught:
        if "no footer" not in str(w.message):
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    return blueprints, chunks, footer


def _salvage(path: Path, size: int, error: Exception) -> tuple[int, list, int]:
    """Read the complete messages of a file cut short: (blueprints, chunks, bytes dropped)."""
    keep = complete_messages(path)
    if keep <= _STREAM_HEADER or keep >= size:
        raise RecordingError(f"recording {str(path)!r} cannot be read: {error}") from error
    fd, name = tempfile.mkstemp(suffix=".rrd", prefix="latticefrac-salvage-")
    try:
        with os.fdopen(fd, "wb") as out, open(path, "rb") as src:
            left = keep
            while left:
                block = src.read(min(left, 1 << 22))
                out.write(block)
                left -= len(block)
        blueprints, chunks, _ = _load(Path(name))
    except (OSError, RuntimeError, ValueError) as exc:
        raise RecordingError(
            f"recording {str(path)!r} cannot be read ({error}), nor its first {keep} bytes: {exc}"
        ) from exc
    finally:
        os.unlink(name)
    return blueprints, chunks, size - keep


class _Entities:
    """All chunks of a recording, by entity, with last-row-per-step access. footer: the file
    has its footer; dropped: bytes of an incomplete message at its end left unread."""

    def __init__(self, path: Path) -> None:
        size = _checked_file(path)
        self.dropped = 0
        try:
            self.blueprints, chunks, self.footer = _load(path)
        except (RuntimeError, ValueError, OSError) as exc:  # the bindings raise any of these
            self.blueprints, chunks, self.dropped = _salvage(path, size, exc)
            self.footer = False
        self.batches: dict[str, list] = defaultdict(list)
        for chunk in chunks:
            self.batches[chunk.entity_path].append((chunk.is_static, chunk.to_record_batch()))
        self.path = path

    def rows(self, entity: str, component: str, static: bool = False) -> dict:
        """{step: value} (or {None: value} for static) of the last row logged per step,
        each value an Arrow list scalar."""
        best: dict = {}
        for is_static, rb in self.batches.get(entity, ()):
            if is_static != static or component not in rb.schema.names:
                continue
            col = rb.column(component)
            row_ids = rb.column(_ROW_ID)
            steps = None if static else rb.column(TIMELINE_STEP).to_numpy(zero_copy_only=False)
            for i in range(rb.num_rows):
                if not col[i].is_valid:
                    continue
                key = None if static or steps is None else int(steps[i])
                rid = row_ids[i].as_py()
                if key not in best or rid > best[key][0]:
                    best[key] = (rid, col, i)
        return {key: col[i] for key, (rid, col, i) in best.items()}

    def static(self, entity: str, component: str, default: Any = None) -> Any:
        """The static value of ``component`` at ``entity`` (an Arrow list scalar), or default."""
        value = self.rows(entity, component, static=True).get(None)
        return default if value is None else value

    def array(self, entity: str, component: str, dtype: Any, shape: tuple[int, ...]) -> np.ndarray:
        """A static flat array reshaped to ``shape`` (-1: any length; empty if not logged)."""
        value = self.static(entity, component)
        if value is None:
            return np.zeros([0 if s == -1 else s for s in shape], dtype)
        return _to_numpy(value, dtype).reshape(shape)


def _to_numpy(value: pa.Scalar, dtype: Any) -> np.ndarray:
    return np.array(value.values.to_numpy(zero_copy_only=False), dtype=dtype, copy=True)


def _scalar(value: pa.Scalar | None, default: Any = None) -> Any:
    if value is None:
        return default
    items = value.values.to_pylist()
    return items[0] if items else default


# ------------------------------------------------------------------------------------ reading
def _complete_steps(per_step: dict, logs: dict, fields: dict, every: int) -> list[int]:
    """The steps logged whole: per-step values, log line and, on the k-th step with
    k % every == 0, every raw field. Steps after the first incomplete one are dropped too."""
    steps = []
    for k, step in enumerate(sorted(per_step["load"])):
        whole = step in logs and all(step in rows for rows in per_step.values() if rows)
        if whole and k % every == 0:
            whole = all(step in rows for rows in fields.values())
        if not whole:
            break
        steps.append(step)
    return steps


def _read(path: str | os.PathLike, with_fields: bool = True) -> tuple[RecordedRun, dict]:
    path = Path(path)
    ent = _Entities(path)
    if ENTITY.meta not in ent.batches and (ent.dropped or not ent.footer):
        raise RecordingError(f"recording {str(path)!r} was cut short before its metadata: it holds no step")
    if ENTITY.meta not in ent.batches:
        raise NotARecordingError(f"{str(path)!r} is not a latticefrac recording (no {ENTITY.meta} entity)")
    meta = {name: _scalar(ent.static(ENTITY.meta, name)) for name in META_KEYS}
    if meta["format"] != FORMAT:
        raise NotARecordingError(f"{str(path)!r}: unknown format {meta['format']!r} (expected {FORMAT!r})")
    if ENTITY.lattice not in ent.batches:
        raise RecordingError(f"recording {str(path)!r} was cut short before its lattice: it holds no step")
    fields_value = ent.static(ENTITY.meta, "fields")
    field_names = [f for f in (fields_value.values.to_pylist() if fields_value is not None else []) if f]
    n, m, g = int(meta["n_nodes"]), int(meta["n_elements"]), int(meta["gauss_points"])
    per_step = {name: ent.rows(ENTITY.steps, name) for name in _PER_STEP}
    logs = ent.rows(ENTITY.log, "TextLog:text")
    field_rows = {name: ent.rows(ENTITY.fields, name) for name in field_names}
    steps = _complete_steps(per_step, logs, field_rows, max(int(meta["every"] or 1), 1))
    summary_text = _scalar(ent.static(ENTITY.summary, "summary_json"))
    complete = ent.footer and summary_text is not None and len(steps) == len(per_step["load"])

    def column(name: str, dtype: Any) -> np.ndarray:
        return np.array([_scalar(per_step[name].get(k), 0) for k in steps], dtype=dtype)

    raw = {}
    if with_fields:
        for name, rows in field_rows.items():
            shape = field_shape(name, n, m, g)
            raw[name] = [_to_numpy(rows[k], np.float32).reshape(shape) if k in rows else None for k in steps]
    used = [_scalar(per_step["solver"].get(k), "") for k in steps]
    gauge_names = json.loads(meta.get("gauges_json") or "[]")
    gauge_rows = {name: ent.rows(ENTITY.steps, GAUGE_PREFIX + name) for name in gauge_names}
    gauges = {name: np.array([_scalar(rows.get(k), np.nan) for k in steps], float) for name, rows in gauge_rows.items()}
    # a recording from before the control modes has neither: RecordedRun fills in displacement control
    control_value = column("control_value", float) if per_step["control_value"] else np.zeros(0)
    keys = ("control", "control_quantity", "control_unit")
    mode, quantity, unit = (str(meta[key] or default) for key, default in zip(keys, DEFAULT_CONTROL))
    run = RecordedRun(
        meta["scene"] or "",
        json.loads(meta["parameters_json"] or "{}"),
        json.loads(meta["units_json"] or "{}"),
        next((name for name in reversed(used) if name), meta["solver"] or ""),
        g,
        ent.array(ENTITY.lattice, "nodes", np.float64, (-1, 2)),
        ent.array(ENTITY.lattice, "elements", np.int64, (-1, 2)),
        ent.array(ENTITY.lattice, "facets", np.float64, (-1, 2, 2)),
        ent.array(ENTITY.lattice, "particle_vertices", np.float64, (-1, 2)),
        ent.array(ENTITY.lattice, "particle_offsets", np.int64, (-1,)),
        np.array(steps, dtype=np.int64),
        column("imposed_displacement", float),
        column("load", float),
        column("iterations", np.int64),
        column("converged", bool),
        column("cracked_gauss_points", np.int64),
        [_scalar(logs.get(k), "") for k in steps],
        raw,
        gauges,
        control_value,
        mode,
        quantity,
        unit,
        _strength(ent, m, g),
        _strength(ent, m, g, TOUGHNESS_FIELD),
    )
    extra = {
        "meta": meta,
        "fields": field_names,
        "field_counts": {name: sum(1 for k in steps if k in rows) for name, rows in field_rows.items()},
        "blueprints": ent.blueprints,
        "complete": complete,
        "note": "" if complete else _incomplete_note(ent, steps, summary_text is not None),
        "summary": json.loads(summary_text) if summary_text else None,
    }
    if not complete:
        warnings.warn(
            f"recording {str(path)!r} is incomplete: {extra['note']}", TruncatedRecordingWarning, stacklevel=3
        )
    return run, extra


def _strength(ent: _Entities, m: int, g: int, name: str = STRENGTH_FIELD) -> np.ndarray | None:
    """The static f_n factor (``name`` TOUGHNESS_FIELD: the G_f factor) (m, g) float64, None if
    the recording has none."""
    value = ent.static(ENTITY.strength, name)
    return None if value is None else _to_numpy(value, np.float64).reshape(m, g)


def _strength_stats(factor: np.ndarray) -> dict[str, float]:
    from latticefrac.fields import field_statistics

    return field_statistics(factor)


def _incomplete_note(ent: _Entities, steps: list[int], summary: bool) -> str:
    if ent.dropped:
        why = f"cut short: its last {ent.dropped} bytes (an incomplete message or footer) are not read"
    elif not ent.footer:
        why = "no footer (the writer was killed, or the file is a copy taken while it was written)"
    else:
        why = "no summary" if not summary else "a step was not logged whole"
    got = f"steps {steps[0]}..{steps[-1]}" if steps else "no step"
    return f"{why}; read {len(steps)} complete step(s): {got}"


def read_rrd(path: str | os.PathLike) -> RecordedRun:
    """A recording written by ``RerunRecorder`` as a ``RecordedRun``: the lattice bit-exact
    (float64), the per-step curve, and the raw fields bit-equal to what was logged (float32;
    None on steps where a field was not logged); ``solver`` is the linear solver used. A file
    without footer or cut short (a killed writer, a full disk, a partial copy) is read to its
    last complete step, with a ``TruncatedRecordingWarning`` naming the steps recovered."""
    return _read(path)[0]


def inspect_rrd(path: str | os.PathLike) -> dict:
    """A short description of a recording (for ``latticefrac inspect``): scene, sizes, steps,
    peak load (N) and its displacement (mm), the control mode and what it controls (quantity,
    unit), the solver used and the one requested, fields, strength_factor (the sample statistics
    of the f_n factor, None for uniform strength),
    ``complete`` (False for a file without footer or summary, or cut short; ``note`` says why
    and which steps were recovered) and ``interrupted`` (the run was stopped early)."""
    run, extra = _read(path, with_fields=False)
    loads = run.load
    peak = int(np.argmax(loads)) if run.n_steps else None
    meta = extra["meta"]
    summary = extra["summary"]
    return {
        "path": str(path),
        "file_bytes": os.path.getsize(path),
        "format": f"{meta['format']} v{meta['version']}",
        "scene": run.scene,
        "parameters": run.parameters,
        "units": run.units,
        "solver": run.solver,
        "solver_requested": meta["solver"] or "",
        "particles": int(len(run.nodes)),
        "elements": int(len(run.elements)),
        "gauss_points": run.gauss_points,
        "steps": run.n_steps,
        "first_step": int(run.step[0]) if run.n_steps else None,
        "last_step": int(run.step[-1]) if run.n_steps else None,
        "peak_load": float(loads[peak]) if peak is not None else None,
        "displacement_at_peak": float(run.imposed_displacement[peak]) if peak is not None else None,
        "peak_step": int(run.step[peak]) if peak is not None else None,
        "control": run.control,
        "control_quantity": run.control_quantity,
        "control_unit": run.control_unit,
        "final_cracked_gauss_points": int(run.cracked[-1]) if run.n_steps else None,
        "all_converged": bool(run.converged.all()) if run.n_steps else None,
        "fields": extra["field_counts"],
        "strength_factor": None if run.strength_factor is None else _strength_stats(run.strength_factor),
        "every": meta["every"],
        "color_by": meta["color_by"],
        "deformed": bool(meta["deformed"]),
        "blueprint": extra["blueprints"] > 0,
        "complete": extra["complete"],
        "note": extra["note"],
        "interrupted": None if summary is None else bool(summary.get("interrupted", False)),
    }


# ------------------------------------------------------------------------------------- verify
def rerun_executable() -> str:
    """The ``rerun`` command of this environment (next to the interpreter), else from PATH."""
    exe = Path(sys.executable).parent / ("rerun.exe" if os.name == "nt" else "rerun")
    if exe.is_file():
        return str(exe)
    found = shutil.which("rerun")
    if found is None:
        raise RecordingError(
            f"the rerun executable was found neither next to {sys.executable} nor on PATH "
            f"(install rerun-sdk into this environment)"
        )
    return found


def verify_rrd(path: str | os.PathLike, timeout: float = 300.0) -> str:
    """Run ``rerun rrd verify`` on ``path``; raise RecordingError unless it passes.
    Returns the tool's last line. A file without footer (a killed writer) fails here although
    ``read_rrd`` reads it."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"recording {str(path)!r}: no such file")
    cmd = [rerun_executable(), "rrd", "verify", str(path)]
    try:
        done = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired as exc:
        raise RecordingError(f"rerun rrd verify {path} did not finish in {timeout:g} s") from exc
    output = "\n".join(t for t in (done.stdout.strip(), done.stderr.strip()) if t)
    if done.returncode != 0:
        tail = "\n".join(output.splitlines()[-5:])
        raise RecordingError(f"rerun rrd verify {path} failed (exit {done.returncode}): {tail}")
    lines = [ln for ln in output.splitlines() if ln.strip()]
    return lines[-1] if lines else "verified"
