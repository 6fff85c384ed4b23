"""The ``latticefrac`` command line. Strings become typed objects here and only here."""

from __future__ import annotations

import argparse
import os
import platform
import signal
import sys
import threading
import time
import tomllib
import warnings
from pathlib import Path
from typing import Any

from latticefrac.errors import InputError, LatticeFracError
from latticefrac.jsonio import dumps
from latticefrac.outputs import Output, check_outputs
from latticefrac.record.schema import COLOR_BY, CRACK_THRESHOLD


def _versions() -> dict:
    from importlib.metadata import PackageNotFoundError, version

    out: dict[str, str | None] = {"python": platform.python_version()}
    for name in ("latticefrac", "numpy", "scipy", "numba", "pyamg", "scikit-sparse"):
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = None
    return out


def load_scene_file(path: Path) -> tuple[str, dict]:
    """A TOML scene file: ``scene = "name"``, the parameters as top-level keys, and optional
    ``[selectors.NAME]`` tables naming node sets (``latticefrac.selectors.select``)."""
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise InputError(f"scene file not found: {path}") from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"scene file {path}: {exc}") from None
    if "scene" not in data:
        raise InputError(f"scene file {path} has no 'scene = \"...\"' key naming a built-in scene")
    name = data.pop("scene")
    if "selectors" in data:
        # the [selectors.NAME] tables travel as one JSON parameter (MeshParams.selectors)
        data["selectors"] = dumps(data["selectors"])
    # file paths in a scene file are relative to the file
    for key in ("mesh",):
        if isinstance(data.get(key), str) and not Path(data[key]).is_absolute():
            data[key] = str(path.parent / data[key])
    return str(name), data


def cmd_scenes(args: argparse.Namespace) -> int:
    """``latticefrac scenes``: one line per built-in scene (``-v``: with its parameters)."""
    from latticefrac import scenes

    listed = scenes.registry().values()
    width = max(len(scene.name) for scene in listed)
    for scene in listed:
        print(f"{scene.name:<{width}}  {scene.description}")
        if args.verbose:
            from latticefrac.params import describe

            for line in describe(scene.params):
                print(f"    {line}")
    return 0


def _observers(args: argparse.Namespace) -> list[Any]:
    observers: list[Any] = []
    if args.record or args.live:
        from latticefrac.record.rerun_io import RerunRecorder
        from latticefrac.record.schema import parse_fields

        fields = parse_fields(args.record_fields)
        observers.append(
            RerunRecorder(
                args.record,
                live=args.live,
                fields=fields,
                every=args.record_every,
                color_by=args.color_by,
                deformed=args.deformed,
                crack_threshold=args.crack_threshold,
            )
        )
    if args.vtu:
        from latticefrac.record.vtu import VtuWriter

        observers.append(VtuWriter(args.vtu, every=args.vtu_every))
    return observers


def _step_count(params: Any) -> int | None:
    """The steps a scene's run will take, where known in advance: its ``steps`` under
    displacement control; None for the controls whose steps follow the path (cmod adds the
    onset step, dissipation and events end where the path does)."""
    control = getattr(params, "control", None)
    if control is not None and str(control) != "displacement":
        return None
    return getattr(params, "steps", None)


class _Progress:
    """A progress bar on standard error for load steps (``bar``; ``total`` None: steps counted
    without a known end); plain lines for other messages."""

    def __init__(self, enabled: bool, total: int | None, bar: bool = True):
        self.enabled = enabled
        self.total = total
        self.show_bar = bar
        self._bar: Any = None

    def __enter__(self):
        if self.enabled and self.show_bar:
            from rich.console import Console
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

            self._bar = Progress(
                TextColumn("{task.description}"),
                BarColumn(),
                MofNCompleteColumn(),
                TimeElapsedColumn(),
                TextColumn("{task.fields[status]}"),
                console=Console(stderr=True),
                transient=False,
            )
            self._bar.start()
            self._task = self._bar.add_task("steps", total=self.total, status="")
        return self

    def __call__(self, message) -> None:
        if not self.enabled:
            return
        if isinstance(message, str):
            (self._bar.console.print if self._bar else lambda m: print(m, file=sys.stderr, flush=True))(message)
            return
        status = (
            f"u {message.imposed_displacement:.4g} mm  load {message.load:.4g} N  "
            f"it {message.iterations}  cracked {message.cracked_gauss_points}"
        )
        if self._bar:
            self._bar.update(self._task, completed=message.step + 1, status=status)
        else:
            print(f"step {message.step}: {status}", file=sys.stderr, flush=True)
        if not message.converged:
            self("step failed: " + message.message)

    def __exit__(self, *exc):
        if self._bar:
            self._bar.stop()


EXIT_OK, EXIT_INPUT, EXIT_NOT_CONVERGED, EXIT_INTERRUPTED, EXIT_TERMINATED = 0, 2, 3, 130, 143


def _run_outputs(args: argparse.Namespace) -> list[Output]:
    outputs = []
    if args.json and args.json != "-":
        outputs.append(Output("--json", args.json, "file", (".json",)))
    if args.plot:
        outputs.append(Output("--plot", args.plot, "file", (".png", ".pdf", ".svg")))
    if args.record:
        outputs.append(Output("--record", args.record, "file", (".rrd",)))
    if args.vtu:
        outputs.append(Output("--vtu", args.vtu, "dir"))
    return outputs


def _write_text(path: Path, text: str) -> None:
    """Write through a temporary file in the same folder, so that a failure never leaves half a file."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        tmp.write_text(text)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def _scene_and_params(args: argparse.Namespace) -> tuple[Any, Any]:
    from latticefrac import scenes
    from latticefrac.params import parse_assignments, resolve

    target = args.scene
    overrides: dict = {}
    if target.endswith(".toml"):
        target, overrides = load_scene_file(Path(target))
    overrides.update(parse_assignments(args.set))
    scene = scenes.get(target)
    return scene, resolve(scene.params, overrides)


def cmd_run(args: argparse.Namespace) -> int:
    """``latticefrac run``: check everything that can be checked, run the scene, write the outputs."""
    from latticefrac.params import as_dict
    from latticefrac.resources import check_size

    scene, params = _scene_and_params(args)
    if (args.record or args.live or args.vtu) and not scene.records:
        raise InputError(
            f"scene {scene.name!r} has no load steps to record (--record, --live and --vtu apply to the fracture scenes)"
        )
    if args.plot and scene.figure is None:
        raise InputError(f"scene {scene.name!r} has no --plot figure (fracture runs: latticefrac render RUN.rrd)")
    for option, value in (("--record-every", args.record_every), ("--vtu-every", args.vtu_every)):
        if value < 1:
            raise InputError(f"{option} must be an integer >= 1, got {value}")
    check_outputs(_run_outputs(args))
    if args.plot:
        from latticefrac.viewers import viewer

        draw_figure = viewer(scene.figure)  # refused now, not after the run, when no viewer is installed
    estimate = getattr(params, "estimated_particles", None)
    size_line = check_size(estimate() if estimate else None, scene.name, args.allow_large)
    threads = _set_threads(args.threads)
    observers = _observers(args)
    t0 = time.perf_counter()
    with _Progress(not args.quiet, _step_count(params), bar=scene.records) as progress:
        if size_line:
            progress(size_line)
        result = scene.run(params, progress=progress, observers=observers)
        wall = time.perf_counter() - t0
        summary = {
            "scene": scene.name,
            "parameters": as_dict(params),
            **result.summary,
            "wall_seconds": wall,
            "threads": threads,
            "versions": _versions(),
        }
        text = dumps(summary, indent=2, note_key="undefined_values")
        if args.json == "-":
            print(text)
        elif args.json:
            _write_text(Path(args.json), text + "\n")
            progress(f"wrote {args.json}")
        if args.record:
            progress(f"wrote {args.record} (open it with: rerun {args.record})")
        if args.vtu:
            progress(f"wrote {Path(args.vtu)}{os.sep} (ParaView: open the .pvd)")
        if args.plot:
            draw_figure(result, Path(args.plot))
            progress(f"wrote {args.plot}")
        for warning in summary.get("warnings", ()):
            progress(f"warning: {warning}")
        if not args.json and not args.plot:
            progress(f"{scene.name} done in {wall:.2f} s (use --json FILE|- for the summary)")
    failed = summary.get("failed_step")
    if failed:
        print(
            f"latticefrac: error: step {failed['step']} failed at imposed displacement "
            f"{failed['reached_displacement']:.6g} mm: {failed['why']} (exit {EXIT_NOT_CONVERGED}; the JSON and the "
            "recording hold the steps before it)",
            file=sys.stderr,
        )
        return EXIT_NOT_CONVERGED
    return EXIT_OK


def cmd_render(args: argparse.Namespace) -> int:
    """``latticefrac render``: a recording drawn without a window (a step, the curve, or a movie)."""
    from latticefrac.record.rerun_io import read_rrd
    from latticefrac.viewers import viewer

    path = Path(args.recording)
    if not path.exists():
        raise InputError(f"recording not found: {path}")
    suffixes = (".png",) if args.curve else (".png", ".mp4", ".gif")
    check_outputs([Output("-o", args.output, "file", suffixes)], inputs={"the recording": args.recording})
    run = read_rrd(path)
    t0 = time.perf_counter()
    if args.curve:
        if Path(args.output).suffix.lower() != ".png":
            raise InputError(f"--curve draws a .png, got {args.output!r}")
        viewer("render_curve")(run, Path(args.output), marker_step=args.step, x=args.x)
    else:
        if args.x != "imposed_displacement":
            raise InputError(f"--x {args.x} applies to --curve only")
        viewer("render")(
            run,
            Path(args.output),
            step=args.step,
            field=args.field,
            deformed=args.deformed,
            crack_threshold=args.crack_threshold,
        )
    print(f"wrote {args.output} in {time.perf_counter() - t0:.2f} s", file=sys.stderr)
    return 0


def cmd_inspect(args: argparse.Namespace) -> int:
    """``latticefrac inspect``: what a recording holds (``--json`` for a machine)."""
    from latticefrac.record.rerun_io import inspect_rrd

    path = Path(args.recording)
    if not path.exists():
        raise InputError(f"recording not found: {path}")
    info = inspect_rrd(path)
    if args.json:
        print(dumps(info, indent=2))
    else:
        for key, value in info.items():
            print(f"{key:<28} {value}")
    return 0


def _set_threads(threads: int | None) -> int:
    import numba

    if threads is not None:
        available = int(numba.config.NUMBA_NUM_THREADS)  # type: ignore[attr-defined]
        if threads < 1 or threads > available:
            raise InputError(f"--threads must lie in 1..{available}, got {threads}")
        numba.set_num_threads(threads)
    return numba.get_num_threads()


def cmd_warmup(args: argparse.Namespace) -> int:
    """``latticefrac warmup``: compile every kernel now (Numba caches them on disk)."""
    from latticefrac.warmup import warmup

    print(f"kernels ready in {warmup():.2f} s")
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every subcommand (names and options are a contract: add, never rename)."""
    parser = argparse.ArgumentParser(prog="latticefrac", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("scenes", help="list the built-in scenes")
    p.add_argument("-v", "--verbose", action="store_true", help="also list each scene's parameters")
    p.set_defaults(func=cmd_scenes)
    p = sub.add_parser("run", help="run a built-in scene or a TOML scene file")
    p.add_argument("scene", help="scene name (see 'latticefrac scenes') or a .toml scene file")
    p.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a parameter (repeatable)")
    p.add_argument("--json", metavar="FILE|-", help="write the JSON summary to FILE, or '-' for standard output")
    p.add_argument("--plot", metavar="PNG", help="write the scene's figure (elastic scenes)")
    p.add_argument("--record", metavar="RUN.rrd", help="stream every load step to a Rerun recording")
    p.add_argument(
        "--live", action="store_true", help="stream to a running Rerun viewer instead of (or as well as) a file"
    )
    p.add_argument("--record-every", type=int, default=1, metavar="N", help="raw fields every N-th step (default 1)")
    p.add_argument(
        "--record-fields", metavar="LIST", help="raw fields to record: damage,stress,displacement (default all)"
    )
    p.add_argument(
        "--color-by",
        default="damage",
        choices=COLOR_BY,
        help="what colours the particles in the recording",
    )
    p.add_argument("--deformed", action="store_true", help="also record deformed particle outlines (about 3x the size)")
    p.add_argument(
        "--crack-threshold",
        type=float,
        default=CRACK_THRESHOLD,
        metavar="D",
        help=f"record facets with damage >= D as cracks (default {CRACK_THRESHOLD:g}: open cracks; 0: any damage)",
    )
    p.add_argument("--vtu", metavar="DIR", help="write ParaView files (.vtu per step and a .pvd series) into DIR")
    p.add_argument("--vtu-every", type=int, default=1, metavar="N", help="a .vtu every N-th step (default 1)")
    p.add_argument("--threads", type=int, help="Numba threads (default: all cores)")
    p.add_argument(
        "--allow-large", action="store_true", help="run even when the memory estimate exceeds the available memory"
    )
    p.add_argument("-q", "--quiet", action="store_true", help="no progress messages")
    p.set_defaults(func=cmd_run)
    p = sub.add_parser("render", help="draw a recording without a window: .png (a step) or .mp4/.gif (the run)")
    p.add_argument("recording", help="a .rrd written by 'latticefrac run --record'")
    p.add_argument("-o", "--output", required=True, help="OUT.png, OUT.mp4 or OUT.gif")
    p.add_argument("--step", type=int, help="the step of a .png (default: the last)")
    p.add_argument("--field", default="damage", choices=COLOR_BY)
    p.add_argument("--deformed", action="store_true", help="draw deformed particles")
    p.add_argument("--curve", action="store_true", help="draw the load-displacement curve instead (Figs. 15, 17)")
    p.add_argument(
        "--x",
        default="imposed_displacement",
        metavar="NAME",
        help=(
            "with --curve: the abscissa: imposed_displacement (default), load_factor (lambda, the load-point "
            "displacement, mm; goes back on a snap-back), control (the controlled quantity: imposed displacement, "
            "gauge reading, the softening law's dissipated energy or the event's load factor, with its unit) or a "
            "recorded gauge (e.g. cmod)"
        ),
    )
    p.add_argument(
        "--crack-threshold",
        type=float,
        default=CRACK_THRESHOLD,
        metavar="D",
        help=f"draw facets with damage >= D as cracks (default {CRACK_THRESHOLD:g}: open cracks; 0: any damage)",
    )
    p.set_defaults(func=cmd_render)
    p = sub.add_parser("inspect", help="what a recording holds: scene, size, steps, peak load, cracks")
    p.add_argument("recording")
    p.add_argument("--json", action="store_true", help="as JSON")
    p.set_defaults(func=cmd_inspect)
    from latticefrac.calibrate_cli import add_calibrate_parser
    from latticefrac.ensemble_cli import add_parser as add_ensemble_parser

    add_calibrate_parser(sub)
    add_ensemble_parser(sub)
    p = sub.add_parser("warmup", help="compile the kernels (cached on disk for later starts)")
    p.set_defaults(func=cmd_warmup)
    return parser


def _warnings_are_printed() -> bool:
    """Whether warnings go to the default printer, not to a caller's ``catch_warnings(record=True)``
    (pytest, a notebook): only then does the CLI print them as ``latticefrac: warning: ...``."""
    impl = getattr(warnings, "_showwarnmsg_impl", None)
    return warnings.showwarning is getattr(warnings, "_showwarning_orig", None) and (
        getattr(impl, "__name__", "") == "_showwarnmsg_impl"
    )


def _show_warning(message: Warning | str, category: type[Warning], *args: Any, **kwargs: Any) -> None:
    print(f"latticefrac: warning: {message}", file=sys.stderr)


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised where the run is so that it unwinds like Ctrl-C (observers finish)."""


def _raise_terminated(signum, frame) -> None:
    raise Terminated()


def main(argv: list[str] | None = None) -> int:
    """The ``latticefrac`` command; returns the exit code (README, "Errors and exit codes")."""
    args = build_parser().parse_args(argv)
    previous = None
    if threading.current_thread() is threading.main_thread():
        previous = signal.signal(signal.SIGTERM, _raise_terminated)
    shown = warnings.showwarning
    if _warnings_are_printed():
        warnings.showwarning = _show_warning
    try:
        return args.func(args)
    except LatticeFracError as exc:
        print(f"latticefrac: error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    except Terminated:
        print("latticefrac: terminated (SIGTERM); what was recorded is kept", file=sys.stderr)
        return EXIT_TERMINATED
    except KeyboardInterrupt:
        print("latticefrac: interrupted; what was recorded is kept", file=sys.stderr)
        return EXIT_INTERRUPTED
    finally:
        warnings.showwarning = shown
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":
    sys.exit(main())
