"""The ``latticefrac`` command line. Strings become typed objects here and only here."""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
import tomllib
from pathlib import Path

from latticefrac.errors import InputError, LatticeFracError


def _versions() -> dict:
    from importlib.metadata import PackageNotFoundError, version

    out = {"python": platform.python_version()}
    for name in ("latticefrac", "numpy", "scipy", "numba", "pyamg", "scikit-sparse"):
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = None
    return out


def _json_default(value):
    import numpy as np

    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, tuple):
        return list(value)
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def load_scene_file(path: Path) -> tuple[str, dict]:
    """A TOML scene file: ``scene = "name"`` and the parameters as top-level keys."""
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise InputError(f"scene file not found: {path}") from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"scene file {path}: {exc}") from None
    if "scene" not in data:
        raise InputError(f"scene file {path} has no 'scene = \"...\"' key naming a built-in scene")
    name = data.pop("scene")
    return str(name), data


def cmd_scenes(args) -> int:
    from latticefrac import scenes

    for scene in scenes.registry().values():
        print(f"{scene.name:<12} {scene.description}")
        if args.verbose:
            from latticefrac.params import describe

            for line in describe(scene.params):
                print(f"    {line}")
    return 0


def cmd_run(args) -> int:
    from latticefrac import scenes
    from latticefrac.params import as_dict, parse_assignments, resolve

    target = args.scene
    overrides: dict = {}
    if target.endswith(".toml"):
        target, overrides = load_scene_file(Path(target))
    overrides.update(parse_assignments(args.set))
    scene = scenes.get(target)
    params = resolve(scene.params, overrides)
    progress = None if args.quiet else (lambda msg: print(msg, file=sys.stderr, flush=True))
    threads = _set_threads(args.threads)
    t0 = time.perf_counter()
    result = scene.run(params, progress=progress)
    wall = time.perf_counter() - t0
    summary = {"scene": scene.name, "parameters": as_dict(params), **result.summary,
               "wall_seconds": wall, "threads": threads, "versions": _versions()}
    text = json.dumps(summary, indent=2, default=_json_default)
    if args.json == "-":
        print(text)
    elif args.json:
        Path(args.json).write_text(text + "\n")
        if progress:
            progress(f"wrote {args.json}")
    if args.plot:
        if scene.figure is None:
            raise InputError(f"scene {scene.name!r} has no figure")
        scene.figure(result, Path(args.plot))
        if progress:
            progress(f"wrote {args.plot}")
    if not args.json and not args.plot and progress:
        progress(f"{scene.name} done in {wall:.2f} s (use --json FILE|- for the summary)")
    return 0


def _set_threads(threads):
    import numba

    if threads is not None:
        if threads < 1 or threads > numba.config.NUMBA_NUM_THREADS:
            raise InputError(f"--threads must lie in 1..{numba.config.NUMBA_NUM_THREADS}, got {threads}")
        numba.set_num_threads(threads)
    return numba.get_num_threads()


def cmd_warmup(args) -> int:
    from latticefrac.kernels import warmup

    print(f"kernels ready in {warmup():.2f} s")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="latticefrac", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("scenes", help="list the built-in scenes")
    p.add_argument("-v", "--verbose", action="store_true", help="also list each scene's parameters")
    p.set_defaults(func=cmd_scenes)
    p = sub.add_parser("run", help="run a built-in scene or a TOML scene file")
    p.add_argument("scene", help="scene name (see 'latticefrac scenes') or a .toml scene file")
    p.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a parameter (repeatable)")
    p.add_argument("--json", metavar="FILE|-", help="write the JSON summary to FILE, or '-' for standard output")
    p.add_argument("--plot", metavar="PNG", help="write the scene's figure")
    p.add_argument("--threads", type=int, help="Numba threads (default: all cores)")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress messages")
    p.set_defaults(func=cmd_run)
    p = sub.add_parser("warmup", help="compile the kernels (cached on disk for later starts)")
    p.set_defaults(func=cmd_warmup)
    return parser


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except LatticeFracError as exc:
        print(f"latticefrac: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("latticefrac: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
