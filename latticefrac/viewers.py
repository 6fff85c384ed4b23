"""Drawing functions found by name, so that ``latticefrac`` never imports its viewer.

The viewer package ``viz`` depends on ``latticefrac``, not the other way round: it declares its
drawing functions in the entry-point group ``latticefrac.viewers`` (``pyproject.toml``,
``[project.entry-points."latticefrac.viewers"]``), and ``viewer(name)`` loads one of them. A
scene's ``figure`` and the CLI's ``render`` command name what they need:

- ``render``: ``render(run, out, step=None, **options)``, a step image or a movie by suffix;
- ``render_curve``: ``render_curve(run, path, marker_step=None, x="imposed_displacement")``, the load curve against ``x``: ``imposed_displacement``, ``load_factor``, ``control`` or a recorded gauge;
- ``zero_energy_modes``, ``uniaxial``, ``beam_convergence``: ``(result, path)``, the elastic
  scenes' ``--plot`` figures.

Entry points are package metadata: they exist once the project is installed (``pip install -e .``).
"""

from __future__ import annotations

from collections.abc import Callable
from importlib.metadata import EntryPoint, entry_points
from typing import Any

from latticefrac.errors import InputError

GROUP = "latticefrac.viewers"


def _entry_points() -> dict[str, EntryPoint]:
    found: dict[str, EntryPoint] = {}
    for ep in entry_points(group=GROUP):
        found.setdefault(ep.name, ep)  # the first distribution on the path wins, as for imports
    return found


def available() -> tuple[str, ...]:
    """The names of the installed drawing functions, sorted (empty: no viewer installed)."""
    return tuple(sorted(_entry_points()))


def viewer(name: str) -> Callable[..., Any]:
    """The drawing function registered as ``name`` in the ``latticefrac.viewers`` entry points.

    InputError if no viewer is installed, if none has that name (the message lists those that
    exist), or if it cannot be imported (a missing dependency such as matplotlib)."""
    found = _entry_points()
    if not found:
        raise InputError(
            f"the viewer package viz is not installed (no {GROUP!r} entry points, needed for {name!r}); "
            "install the project with its viewer: pip install -e ."
        )
    if name not in found:
        raise InputError(f"no viewer named {name!r} is installed; installed viewers: {', '.join(sorted(found))}")
    ep = found[name]
    try:
        function = ep.load()
    except (ImportError, AttributeError) as exc:
        raise InputError(f"viewer {name!r} ({ep.value}) cannot be loaded: {exc}") from None
    if not callable(function):
        raise InputError(f"viewer {name!r} ({ep.value}) is not a function")
    return function
