"""The bad-input corpus: every case is refused before any work with exit code 2, a message that
names the problem, no traceback, and no existing output file touched.

Each case runs the command in-process (``latticefrac.cli.main``) with an existing sentinel
``out.json`` passed as ``--json`` where the command takes one, then checks that the sentinel
still holds its bytes and modification time.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from latticefrac.cli import main

ROOT = Path(__file__).resolve().parents[1]
SENTINEL = b'{"sentinel": true}\n'

NAN_INF = [
    ("uniaxial", "width=nan", "'width'"),
    ("uniaxial", "strain=inf", "'strain'"),
    ("beam", "depth=inf", "'depth'"),
    ("beam", "load=nan", "'load'"),
    ("table1", "normal_modulus=inf", "'normal_modulus'"),
    ("tension-fracture", "spacing=nan", "'spacing'"),
    ("tension-fracture", "normal_modulus=nan", "'normal_modulus'"),
    ("tension-fracture", "shear_modulus=inf", "'shear_modulus'"),
    ("tension-fracture", "fracture_energy=nan", "'fracture_energy'"),
    ("tension-fracture", "tensile_strength=-inf", "'tensile_strength'"),
    ("double-edge-notched", "notch_depth=nan", "'notch_depth'"),
    ("double-edge-notched", "residual_tolerance=nan", "'residual_tolerance'"),
    ("double-edge-notched", "thickness=NaN", "'thickness'"),
    ("double-edge-notched", "stop_fraction=nan", "'stop_fraction'"),
    ("direct-tension", "final_displacement=-inf", "'final_displacement'"),
    ("direct-tension", "min_distance=inf", "'min_distance'"),
]

BAD_VALUES = [
    ("tension-fracture", "steps=1.5", "'steps'"),
    ("tension-fracture", "steps=abc", "'steps'"),
    ("double-edge-notched", "seed=x", "'seed'"),
    ("uniaxial", "divisions=-3", "'divisions'"),
    ("beam", "depth_divisions=2,x", "'depth_divisions'"),
    ("beam", "depth_divisions=", "'depth_divisions'"),
    ("double-edge-notched", "solver=magic", "'solver' must be one of"),
    ("double-edge-notched", "law=bilinearx", "'law'"),
    ("double-edge-notched", "opening=foo", "'opening' must be one of"),
    ("double-edge-notched", "gauss_points=4", "'gauss_points'"),
    ("table1", "gauss_points=1,5", "'gauss_points'"),
    ("uniaxial", "arrangements=hexagonal", "'arrangements'"),
    ("double-edge-notched", "top_platen=maybe", "'top_platen'"),
    ("tension-fracture", "weak_factor=2", "'weak_factor'"),
    ("double-edge-notched", "notch_depth=60", "'notch_depth' must be below half the width"),
    ("double-edge-notched", "notch_width=200", "'notch_width' must be below the height"),
    ("double-edge-notched", "notch_depth=-1", "'notch_depth'"),
    ("double-edge-notched", "stop_fraction=1.5", "'stop_fraction'"),
    ("double-edge-notched", "control=cmod", "control 'cmod' needs a gauge"),
    ("tension-fracture", "control=arc-length", "'control' must be one of"),
    ("tension-fracture", "cmod_final=0.1", "'cmod_final' applies to control=cmod only"),
    ("tension-fracture", "dissipation_increment=-1", "'dissipation_increment'"),
    ("tension-fracture", "max_steps=2.5", "'max_steps'"),
    ("double-edge-notched", "residual_tolerance=2", "residual_tolerance"),
    ("double-edge-notched", "min_distance=0", "'min_distance'"),
    ("double-edge-notched", "width=-1", "'width'"),
    ("tension-fracture", "shear_modulus=-5", "'shear_modulus'"),
    ("beam", "depht=3", "unknown parameter 'depht'"),
    ("beam", "depth", "--set expects key=value"),
]


def _run(args: list[str], tmp_path: Path, capsys: pytest.CaptureFixture[str], with_json: bool = True) -> str:
    sentinel = tmp_path / "out.json"
    sentinel.write_bytes(SENTINEL)
    before = sentinel.stat().st_mtime_ns
    argv = [*args, "--json", str(sentinel)] if with_json else list(args)
    cwd = os.getcwd()
    os.chdir(tmp_path)
    try:
        try:
            code = main(argv)
        except SystemExit as exc:  # argparse refuses its own options with exit 2
            code = exc.code
    finally:
        os.chdir(cwd)
    err = capsys.readouterr().err
    assert code == 2, (argv, code, err)
    assert "Traceback" not in err
    assert sentinel.read_bytes() == SENTINEL and sentinel.stat().st_mtime_ns == before, "output touched"
    return err


@pytest.mark.parametrize("scene, assignment, named", NAN_INF + BAD_VALUES)
def test_bad_parameter_is_refused(scene, assignment, named, tmp_path, capsys):
    err = _run(["run", scene, "--set", assignment, "-q"], tmp_path, capsys)
    assert named in err, err
    if "nan" in assignment.lower() or "inf" in assignment.lower():
        assert "finite" in err or "must be" in err, err


def test_relaxation_is_refused_under_events_which_has_no_secant_iteration(tmp_path, capsys):
    args = ["run", "tension-fracture", "--set", "control=events", "--set", "relaxation=0.3", "-q"]
    err = _run(args, tmp_path, capsys)
    assert "'relaxation' applies to the secant iteration" in err and "'events'" in err, err


def test_bad_toml_files_are_refused(tmp_path, capsys):
    cases = {
        "missing.toml": (None, "scene file not found"),
        "broken.toml": ("scene = 'beam'\ndepth = \n", "scene file"),
        "noscene.toml": ("depth = 3.0\n", "has no 'scene"),
        "badtype.toml": ("scene = 'beam'\ndepth = [1.0, 2.0]\n", "'depth'"),
        "nan.toml": ("scene = 'beam'\ndepth = nan\n", "'depth'"),
        "unknown.toml": ("scene = 'nosuch'\n", "unknown scene 'nosuch'"),
    }
    for name, (text, message) in cases.items():
        path = tmp_path / name
        if text is not None:
            path.write_text(text)
        err = _run(["run", str(path), "-q"], tmp_path, capsys)
        assert message in err, (name, err)


OUTPUTS = [
    (["--json", "/nonexistent-folder/d.json"], "does not exist"),
    (["--json", "{sentinel}/below.json"], "is a file, not a folder"),
    (["--json", "summary.txt"], "unknown extension '.txt'"),
    (["--json", "{tmp}"], "is a folder"),
    (["--record", "run.json"], "unknown extension '.json'"),
    (["--record", "/nonexistent-folder/r.rrd"], "does not exist"),
    (["--record", "same.rrd", "--vtu", "same.rrd"], "same.rrd"),
    (["--vtu", "{sentinel}"], "exists and is not a folder"),
    (["--vtu", "/nonexistent-folder/a/b"], "does not exist"),
    (["--record", "x.rrd", "--record-fields", ","], "names no field"),
    (["--record", "x.rrd", "--record-fields", "damage,strain"], "unknown field 'strain'"),
    (["--threads", "0"], "--threads"),
    (["--threads", "999"], "--threads"),
    (["--plot", "p.png"], "has no --plot figure"),
    (["--record", "x.rrd", "--record-every", "0"], "--record-every must be an integer >= 1, got 0"),
    (["--vtu", "v", "--vtu-every", "-2"], "--vtu-every must be an integer >= 1, got -2"),
    (["--live"], "no Rerun viewer is listening"),
]


@pytest.mark.parametrize("extra, message", OUTPUTS)
def test_bad_output_is_refused_before_the_run(extra, message, tmp_path, capsys):
    sentinel = tmp_path / "out.json"
    extra = [a.format(sentinel=sentinel, tmp=tmp_path) for a in extra]
    # a case that is about --json itself cannot also pass the sentinel as --json
    err = _run(["run", "tension-fracture", "--set", "steps=400", *extra, "-q"], tmp_path, capsys, "--json" not in extra)
    assert message in err, err
    assert not (tmp_path / "x.rrd").exists() and not (tmp_path / "same.rrd").exists()


def test_two_outputs_on_one_path_are_refused(tmp_path, capsys):
    err = _run(["run", "tension-fracture", "--record", "d.rrd", "--vtu", "d.rrd", "-q"], tmp_path, capsys)
    assert "--vtu d.rrd: the same path as --record" in err
    assert not (tmp_path / "d.rrd").exists()


def test_recording_an_elastic_scene_is_refused(tmp_path, capsys):
    err = _run(["run", "beam", "--record", "b.rrd", "-q"], tmp_path, capsys)
    assert "has no load steps to record" in err
    assert not (tmp_path / "b.rrd").exists()


def test_render_and_inspect_refuse_bad_paths(tmp_path, capsys):
    sentinel = tmp_path / "out.json"
    fake = tmp_path / "run.rrd"
    fake.write_bytes(b"")
    cases = [
        (["render", str(tmp_path / "none.rrd"), "-o", "a.png"], "recording not found"),
        (["inspect", str(tmp_path / "none.rrd")], "recording not found"),
        (["render", str(fake), "-o", "/nonexistent-folder/a.png"], "does not exist"),
        (["render", str(fake), "-o", "a.bmp"], "unknown extension '.bmp'"),
        (["render", str(fake), "-o", "a.gif", "--curve"], "unknown extension '.gif'"),
        (["render", str(fake), "-o", str(sentinel) + "/x.png"], "is a file, not a folder"),
    ]
    for args, message in cases:
        err = _run(args, tmp_path, capsys, with_json=False)
        assert message in err, (args, err)


def test_memory_estimate_refuses_a_huge_run_at_once(tmp_path, capsys):
    err = _run(["run", "uniaxial", "--set", "divisions=3000", "-q"], tmp_path, capsys)
    assert "GB estimated" in err and "--allow-large" in err


def test_overflowing_moduli_are_named(tmp_path, capsys):
    err = _run(["run", "tension-fracture", "--set", "normal_modulus=1e300", "--set", "steps=3", "-q"], tmp_path, capsys)
    assert "overflow" in err and "normal_modulus" in err


def test_scene_listing_help_and_parameter_errors_import_no_numpy_numba_scipy_or_plotting():
    heavy = ("numpy", "numba", "scipy", "shapely", "matplotlib", "rerun")
    code = (
        "import sys\n"
        "from latticefrac.cli import main\n"
        "assert main(['scenes']) == 0\n"
        "assert main(['run', 'uniaxial', '--set', 'width=nan']) == 2\n"
        "assert main(['run', 'double-edge-notched', '--set', 'solver=magic']) == 2\n"
        "try:\n    main(['run', '--help'])\nexcept SystemExit:\n    pass\n"
        f"print(sorted(m for m in {heavy!r} if m in sys.modules))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, check=True)
    assert out.stdout.strip().splitlines()[-1] == "[]", out.stdout + out.stderr


MESHES = {
    "empty.msh": (b"", "is empty"),
    "binary.msh": (bytes(range(256)) * 4, "is not a mesh"),
    "missing.msh": (None, "mesh file not found"),
    "folder.msh": ("dir", "is a directory"),
    "truncated.msh": (b"$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$Nodes\n4\n1 0 0 0\n2 1 0", "mesh file"),
}


@pytest.mark.parametrize("name", sorted(MESHES))
def test_bad_mesh_files_are_refused(name, tmp_path, capsys):
    content, message = MESHES[name]
    path = tmp_path / name
    if content == "dir":
        path.mkdir()
    elif content is not None:
        path.write_bytes(content)
    err = _run(["run", "mesh-fracture", "--set", f"mesh={path}", "-q"], tmp_path, capsys)
    assert message in err and name in err, err


def test_unknown_node_set_of_a_mesh_is_named(tmp_path, capsys):
    mesh = ROOT / "tests" / "fixtures" / "plate.msh"
    err = _run(["run", "mesh-fracture", "--set", f"mesh={mesh}", "--set", "fixed=nosuch", "-q"], tmp_path, capsys)
    assert "node set 'nosuch' not found" in err


def test_zero_energy_mode_is_named_before_the_run(tmp_path, capsys):
    err = _run(["run", "tension-fracture", "--set", "gauss_points=1", "-q"], tmp_path, capsys)
    assert "zero-energy mode" in err and "gauss_points=2" in err
