"""Output files that are never mixed, lost or left half-way without a trace, for the observers
that write files (``RerunRecorder`` of ``latticefrac.record.writer``), the live-viewer check and
the check of the recorder's options (``check_recorder_options``).

How a recording is written:

* The recorder writes ``run.partial.rrd`` next to the requested ``run.rrd`` (``partial_path``)
  and renames it onto ``run.rrd`` in ``finish``, so ``run.rrd`` is never a half-written file
  and an older ``run.rrd`` stays until the new run has finished or been interrupted.
* The partial file is locked (``fcntl.flock``, exclusive) from the constructor on, before any
  computation: a second run recording to the same path is refused with an ``InputError``. The
  lock goes with the file's inode, and the recorder checks after locking that the name still
  refers to the inode it locked (a finishing run may just have renamed it away).
* Every step is flushed to the file as it completes, and logged with SIGINT/SIGTERM deferred
  to its end, so a file ends on a complete step. Ctrl-C and SIGTERM unwind into ``finish``
  (``latticefrac.fracture.execute``), which writes the footer and renames: the file verifies.
  A process killed outright (SIGKILL, a crash) leaves ``run.partial.rrd`` without footer;
  ``read_rrd`` and ``inspect_rrd`` read it to its last complete step, with a warning. The next
  run to the same path replaces such a left-over partial file (and warns).
* A filling disk ends the run before the step that would not fit (``check_free_space`` before
  each step) with a ``RecordingWriteError`` naming the file and "no space left on device";
  ``finish`` then completes the file (summary, footer) without that step. A write that fails
  anyway (a sudden full disk, a file-size limit) raises ``RecordingWriteError`` too, and the
  steps flushed before stay readable. Flushes wait in slices (``flush``) and give up on a
  writer that stopped responding, which Rerun 0.41 can leave blocked for ever.
* Live streaming is checked first (``check_live_viewer``): no viewer listening is an
  ``InputError`` within a second or two, before the run.

Locking needs ``fcntl`` (POSIX); elsewhere the recorder writes without a lock. flock is
advisory and may not work on network file systems.
"""

from __future__ import annotations

import errno
import math
import os
import signal
import socket
import threading
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

import numpy as np

from latticefrac.errors import InputError
from latticefrac.record import RecordingError, RecordingWriteError
from latticefrac.record.schema import COLOR_BY

try:
    import fcntl
except ImportError:  # not POSIX: outputs are not locked
    fcntl = None  # type: ignore[assignment]

LIVE_SCHEMES = ("rerun://", "rerun+http://", "rerun+https://")
DEFAULT_VIEWER = "rerun+http://127.0.0.1:9876/proxy"
# below this much free space a failed write is reported as a full disk (the Rerun writer thread
# only says it stopped; a write that hit ENOSPC has used the space up to the last block)
FULL_BELOW_BYTES = 1 << 20
# a flush waits in slices, for as long as the file grows, and gives up after this long without
# growth (Rerun 0.41 blocks forever when its file writer died at the wrong moment)
FLUSH_WAIT_SECONDS = 2.0
FLUSH_STALL_SECONDS = 30.0


def partial_path(path: str | os.PathLike) -> Path:
    """Where a recording to ``path`` is written until ``finish``: ``run.rrd`` -> ``run.partial.rrd``."""
    path = Path(path)
    return path.with_name(f"{path.stem}.partial{path.suffix or '.rrd'}")


def lock_output(path: Path, partial: Path) -> int:
    """An open descriptor of ``partial`` (created if missing, not truncated) holding its exclusive
    ``flock``; InputError naming ``path`` if another run holds it, a warning if ``partial`` holds
    data (left by a killed run: the new run replaces it). Without fcntl: no lock."""
    for _ in range(20):
        try:
            fd = os.open(partial, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as exc:
            raise InputError(f"path: cannot write a recording next to {str(path)!r}: {exc.strerror}") from None
        if fcntl is None:
            return fd
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            os.close(fd)
            if exc.errno not in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                raise InputError(f"path: cannot lock {str(partial)!r}: {exc.strerror}") from None
            raise InputError(
                f"path: another run is writing the recording {str(path)!r} (it holds the lock on "
                f"{str(partial)!r}); wait for it or record to another file"
            ) from None
        try:
            here = os.stat(partial)
        except FileNotFoundError:
            here = None
        mine = os.fstat(fd)
        if here is not None and (here.st_ino, here.st_dev) == (mine.st_ino, mine.st_dev):
            if mine.st_size > 0:
                warnings.warn(
                    f"{str(partial)!r}, the recording of a run that was killed, will be replaced "
                    f"(rename it to keep it)",
                    UserWarning,
                    stacklevel=3,
                )
            return fd
        os.close(fd)  # renamed away by a run that just finished: lock the new file instead
    raise InputError(f"path: could not lock {str(partial)!r} (it keeps being replaced)")


def settle_output(fd: int, partial: Path, path: Path, keep: bool) -> None:
    """Rename ``partial`` onto ``path`` (keep) or remove it if it is empty (a recorder that never
    wrote), then close ``fd`` (its lock): the rename happens while the lock is still held."""
    try:
        if keep:
            os.replace(partial, path)
        elif os.fstat(fd).st_size == 0:
            partial.unlink(missing_ok=True)
    finally:
        os.close(fd)


@contextmanager
def signals_deferred(redeliver: bool = True) -> Iterator[None]:
    """SIGINT and SIGTERM wait until the block has ended (then their handlers run, unless
    ``redeliver`` is False), so a step or the footer is written whole. Main thread only."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    pending: list[int] = []
    sigs = (signal.SIGINT, signal.SIGTERM)
    previous: dict[int, Any] = {sig: signal.signal(sig, lambda s, frame: pending.append(s)) for sig in sigs}
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler if handler is not None else signal.SIG_DFL)
        if pending and redeliver:
            handler = previous[pending[0]]
            if callable(handler):
                handler(pending[0], None)
            elif handler == signal.SIG_DFL:
                signal.raise_signal(pending[0])


def free_bytes(folder: Path) -> int:
    """Bytes available to this user in the file system of ``folder`` (huge if unknown)."""
    try:
        st = os.statvfs(folder)
    except (OSError, AttributeError):
        return 1 << 62
    return st.f_bavail * st.f_frsize


def write_failure(path: Path, exc: BaseException, what: str, kept: str) -> RecordingWriteError:
    """The error of a failed write to ``path``: "no space left on device" when the OS said so or
    the disk is (nearly) full, else the writer's message; ``what``: where it failed, ``kept``:
    what stays readable."""
    text = str(exc)
    if "os error 28" in text or free_bytes(path.parent) < FULL_BELOW_BYTES:
        reason = f"no space left on device ({errno.errorcode[errno.ENOSPC]})"
    else:
        reason = f"the Rerun file writer failed: {text} (its own message, if any, is above)"
    return RecordingWriteError(f"recording {str(path)!r}: {reason} {what}; {kept}")


def check_free_space(path: Path, need: int, before: str) -> None:
    """RecordingWriteError if the folder of ``path`` has less than ``need`` bytes free. Asked
    before each step, so that a filling disk ends the run while the file can still be finished
    (summary, footer) instead of failing inside a write."""
    free = free_bytes(path.parent)
    if free < need:
        raise RecordingWriteError(
            f"recording {str(path)!r}: no space left on device ({free / 2**20:.1f} MiB free, the next step "
            f"and the footer need about {need / 2**20:.1f} MiB) {before}; the steps before it are kept"
        )


def flush(stream: Any, path: Path | None, partial: Path | None, what: str, kept: str) -> None:
    """Flush a Rerun stream to its sinks (``path``: the recording named in messages, ``partial``:
    the file being written; both None for a viewer only), waiting as long as the file grows. A
    failed write, or a writer that stops responding (FLUSH_STALL_SECONDS without growth, at once
    on a full disk), raises RecordingWriteError (RecordingError for a viewer) with ``stuck`` True
    for the latter: then the stream must not be closed (Rerun 0.41 would block for ever)."""
    waited, size = 0.0, file_size(partial)
    while True:
        try:
            stream.flush(timeout_sec=FLUSH_WAIT_SECONDS)
            return
        except RuntimeError as exc:
            stuck = "timed out" in str(exc)
            if stuck:
                grown = file_size(partial)
                waited, size = (0.0 if grown > size else waited + FLUSH_WAIT_SECONDS), grown
                full = partial is not None and free_bytes(partial.parent) < FULL_BELOW_BYTES
                if waited < FLUSH_STALL_SECONDS and not full:
                    continue
            if path is None:
                error: RecordingError = RecordingError(f"live: streaming to the Rerun viewer failed {what}: {exc}")
            else:
                error = write_failure(path, exc, what, kept)
            error.stuck = stuck  # type: ignore[attr-defined]
            raise error from exc


def file_size(path: Path | None) -> int:
    """The size of ``path`` in bytes, 0 if it is None or cannot be read."""
    try:
        return 0 if path is None else os.path.getsize(path)
    except OSError:
        return 0


def check_live_viewer(url: str | None = None, timeout: float = 2.0) -> str:
    """Raise InputError unless a server accepts connections at the Rerun viewer ``url`` (None:
    ``rerun+http://127.0.0.1:9876/proxy``) within ``timeout`` seconds; returns the URL. Without
    this, Rerun buffers the run in memory and fails only when flushing, long after the start."""
    url = DEFAULT_VIEWER if url is None else url
    parts = urlsplit(url)
    try:
        host, port = parts.hostname, parts.port
    except ValueError:
        host, port = None, None
    if not host:
        raise InputError(f"live: {url!r} names no host (e.g. {DEFAULT_VIEWER})")
    if port is None:
        port = 443 if url.startswith("rerun+https://") else 9876
    try:
        with socket.create_connection((host, port), timeout=timeout):
            pass
    except OSError as exc:
        raise InputError(
            f"live: no Rerun viewer is listening at {url} ({exc.strerror or exc}); start one with "
            f"'rerun' (it listens on {DEFAULT_VIEWER}), or record to a file with --record and drop --live"
        ) from None
    return url


def check_recorder_options(
    path: Any, live: Any, every: Any, color_by: Any, exaggeration: Any, application_id: Any
) -> None:
    """The options of ``RerunRecorder`` (see there); InputError naming the option and its value."""
    if path is None and live is False:
        raise InputError(
            "RerunRecorder needs a path (an .rrd file) or live=True / a viewer URL / 'spawn', got path=None, live=False"
        )
    if path is not None:
        if Path(path).is_dir():
            raise InputError(f"path: {str(path)!r} is a folder; give an .rrd file name")
        if not Path(path).parent.exists():
            raise InputError(f"path: the folder of {str(path)!r} does not exist")
    if not (
        live is False or live is True or (isinstance(live, str) and (live == "spawn" or live.startswith(LIVE_SCHEMES)))
    ):
        raise InputError(
            f"live: {live!r} is not True, False, 'spawn' or a viewer URL starting with "
            f"{', '.join(LIVE_SCHEMES)} (e.g. {DEFAULT_VIEWER})"
        )
    if isinstance(every, bool) or not isinstance(every, (int, np.integer)) or every < 1:
        raise InputError(f"every: must be an integer >= 1, got {every!r}")
    if color_by not in COLOR_BY:
        raise InputError(f"color_by: {color_by!r} is not one of {', '.join(COLOR_BY)}")
    if exaggeration is not None:
        try:
            ok = math.isfinite(float(exaggeration)) and float(exaggeration) > 0
        except (TypeError, ValueError):
            ok = False
        if not ok:
            raise InputError(f"exaggeration: must be a positive number or None (automatic), got {exaggeration!r}")
    if not isinstance(application_id, str) or not application_id:
        raise InputError(f"application_id: must be a non-empty string, got {application_id!r}")
