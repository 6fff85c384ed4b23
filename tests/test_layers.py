"""Layering: ``viz`` depends on ``latticefrac``, never the other way round. ``latticefrac`` finds the
viewer's drawing functions by name through the ``latticefrac.viewers`` entry points."""

from __future__ import annotations

import ast
import re
import subprocess
import sys
import tomllib
from importlib.metadata import EntryPoint
from pathlib import Path

import pytest

from latticefrac import viewers
from latticefrac.cli import main
from latticefrac.errors import InputError
from latticefrac.scenes import registry

ROOT = Path(__file__).resolve().parents[1]
SOURCES = sorted((ROOT / "latticefrac").rglob("*.py"))
DECLARED = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["entry-points"][viewers.GROUP]


def viz_imports(path: Path, root: Path = ROOT) -> list[str]:
    """Every import of viz in a file: import statements (anywhere, also inside functions) and
    dynamic imports by a string naming viz."""
    tree = ast.parse(path.read_text(), str(path))
    found = []
    for node in ast.walk(tree):
        names = []
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0:
            names = [node.module or ""]
        elif isinstance(node, ast.Call) and node.args and isinstance(node.args[0], ast.Constant):
            func = ast.unparse(node.func)
            if func.endswith(("import_module", "__import__")) and isinstance(node.args[0].value, str):
                names = [node.args[0].value]
        found += [f"{path.relative_to(root)}:{node.lineno}: {n}" for n in names if re.match(r"viz(\.|$)", n)]
    return found


def test_no_module_of_latticefrac_imports_viz():
    assert len(SOURCES) > 30  # the walk found the package
    offending = [hit for path in SOURCES for hit in viz_imports(path)]
    assert offending == []


def test_the_import_check_sees_imports(tmp_path):
    """The checker above would catch the forms the code used to have."""
    sample = tmp_path / "sample.py"
    sample.write_text(
        "import importlib\nimport vizier\ndef f():\n    from viz.figures import plot_uniaxial\n"
        "import viz\nimport viz.render as r\nimportlib.import_module('viz.movie')\nfrom vizard import x\n"
    )
    hits = sorted(h.split(": ")[1] for h in viz_imports(sample, tmp_path))
    assert hits == ["viz", "viz.figures", "viz.movie", "viz.render"]


def test_importing_latticefrac_loads_no_viz():
    code = (
        "import sys, latticefrac.cli, latticefrac.scenes.elastic, latticefrac.scenes.fracture, "
        "latticefrac.record.vtu, latticefrac.viewers, latticefrac.particles\n"
        "print(sorted(m for m in sys.modules if m == 'viz' or m.startswith('viz.')))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT)
    assert out.stdout.strip() == "[]"


# ------------------------------------------------------------------------------ the registry
@pytest.fixture
def declared(monkeypatch):
    """The entry points as pyproject.toml declares them, whether or not the project is installed."""
    points = [EntryPoint(name, value, viewers.GROUP) for name, value in DECLARED.items()]
    monkeypatch.setattr(viewers, "entry_points", lambda group: points if group == viewers.GROUP else [])
    return points


def test_every_declared_viewer_loads_and_every_user_is_declared(declared):
    from viz import figures, render

    assert viewers.viewer("render") is render.render and viewers.viewer("render_curve") is render.render_curve
    assert viewers.viewer("uniaxial") is figures.plot_uniaxial
    assert viewers.available() == tuple(sorted(DECLARED))
    figures_named = {s.figure for s in registry().values() if s.figure is not None}
    assert figures_named == {"zero_energy_modes", "uniaxial", "beam_convergence", "three_point_bending"}
    assert figures_named | {"render", "render_curve", "ensemble"} == set(DECLARED)
    for name in DECLARED:
        assert callable(viewers.viewer(name))


def test_no_viewer_installed_is_an_input_error(monkeypatch, tmp_path, capsys):
    monkeypatch.setattr(viewers, "entry_points", lambda group: [])
    assert viewers.available() == ()
    with pytest.raises(InputError, match="the viewer package viz is not installed.*'uniaxial'"):
        viewers.viewer("uniaxial")
    png = tmp_path / "beam.png"
    assert main(["run", "beam", "--set", "depth_divisions=2", "--plot", str(png), "-q"]) == 2
    assert "viz is not installed" in capsys.readouterr().err and not png.exists()


def test_unknown_or_broken_viewer_is_an_input_error(monkeypatch):
    points = [
        EntryPoint("render", "viz.render:render", viewers.GROUP),
        EntryPoint("broken", "viz.no_such_module:draw", viewers.GROUP),
        EntryPoint("constant", "viz.render:SUFFIXES", viewers.GROUP),
    ]
    monkeypatch.setattr(viewers, "entry_points", lambda group: points)
    with pytest.raises(InputError, match="no viewer named 'movie'.*broken, constant, render"):
        viewers.viewer("movie")
    with pytest.raises(InputError, match=r"'broken' \(viz.no_such_module:draw\) cannot be loaded"):
        viewers.viewer("broken")
    with pytest.raises(InputError, match="'constant'.*not a function"):
        viewers.viewer("constant")


def test_plot_goes_through_the_registry(declared, tmp_path):
    png = tmp_path / "beam.png"
    assert main(["run", "beam", "--set", "depth_divisions=2,4", "--plot", str(png), "-q"]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 5000


@pytest.mark.skipif(not viewers.available(), reason="the project is not installed (pip install -e .)")
def test_installed_entry_points_are_the_declared_ones():
    assert viewers.available() == tuple(sorted(DECLARED))
