"""Recordings and the viewer under indirect control: the controlled quantity and the load factor
of a snapping-back dissipation-controlled bar, read back, plotted, and older recordings."""

import numpy as np
import pytest
from rerun.chunk import RrdReader

from latticefrac import scenes
from latticefrac.cli import main
from latticefrac.errors import InputError
from latticefrac.fracture.control import CURVE_QUANTITY
from latticefrac.params import resolve
from latticefrac.record import recorded_run_from_steps
from latticefrac.record import rerun_io as R
from latticefrac.record import writer as W
from viz.render import render_curve
from viz.view import draw_curve, pyplot

pytestmark = pytest.mark.filterwarnings("error::rerun.error_utils.RerunWarning")

# the tension bar under dissipation control snaps back (~150 steps, a couple of seconds)
BAR = {"height": "150", "spacing": "2.5", "steps": "100", "final_displacement": "0.03"}
SMALL_BAR = {"height": "60", "spacing": "5", "steps": "6", "final_displacement": "0.01"}


def run_bar(path, overrides, **recorder):
    scene = scenes.get("tension-fracture")
    rec = R.RerunRecorder(path, **recorder)
    result = scene.run(resolve(scene.params, overrides), observers=[rec])
    return result, rec


@pytest.fixture(scope="module")
def dissipation(tmp_path_factory):
    path = tmp_path_factory.mktemp("rrd_control") / "bar.rrd"
    result, rec = run_bar(path, {**BAR, "control": "dissipation"}, fields=("damage",), every=50)
    return {"path": path, "steps": result.arrays["steps"], "summary": result.summary, "recorder": rec}


def scalars(path, entity):
    """{step: value} of a Scalars entity along the step timeline."""
    rows = {}
    for chunk in RrdReader(path).stream().filter(content=entity, is_static=False):
        rb = chunk.to_record_batch()
        for k, v in zip(rb.column("step").to_pylist(), rb.column("Scalars:scalars").to_pylist()):
            rows[k] = v[0]
    return rows


def meta_components(path):
    names = set()
    for chunk in RrdReader(path).stream().filter(content="/run/meta", is_static=True):
        names |= set(chunk.to_record_batch().schema.names)
    return names


def test_reader_returns_the_controlled_quantity_and_the_snap_back(dissipation):
    steps = dissipation["steps"]
    run = R.read_rrd(dissipation["path"])
    assert run.n_steps == len(steps) > 100
    quantity, unit = CURVE_QUANTITY["dissipation"]
    assert (run.control, run.control_quantity, run.control_unit) == ("dissipation", quantity, unit)
    # float64 per-step values: exact, and not the imposed displacement
    assert run.control_value.tobytes() == np.array([s.control_value for s in steps]).tobytes()
    assert run.imposed_displacement.tobytes() == np.array([s.imposed_displacement for s in steps]).tobytes()
    assert not np.allclose(run.control_value, run.imposed_displacement)
    assert run.control_value[-1] > 0 and np.all(np.diff(run.control_value) >= 0)  # energy only grows
    u = run.imposed_displacement
    peak = int(np.argmax(run.load))
    assert np.diff(u[peak:]).min() < 0  # the load factor goes back after the peak: snap-back
    summary = dissipation["summary"]
    np.testing.assert_array_equal(run.control_value, summary["curve"]["control"])
    assert summary["control"] == {"mode": "dissipation", "quantity": quantity, "unit": unit}
    # the in-memory recording agrees (its mode from the RunRecord)
    expected = recorded_run_from_steps(dissipation["recorder"].problem, steps)
    assert expected.control == "dissipation" and expected.control_unit == unit
    assert expected.control_value.tobytes() == run.control_value.tobytes()


def test_control_and_load_factor_series_metadata_and_blueprint(dissipation):
    path, steps = dissipation["path"], dissipation["steps"]
    control, load_factor = scalars(path, "/curve/control"), scalars(path, "/curve/load_factor")
    assert control == {s.step: s.control_value for s in steps}
    assert load_factor == {s.step: s.imposed_displacement for s in steps}
    assert {"control", "control_quantity", "control_unit"} <= meta_components(path)
    views = {}

    def walk(container):
        for item in getattr(container, "contents", ()):
            if hasattr(item, "origin"):
                views[str(item.origin)] = str(item.name)
            walk(item)

    walk(dissipation["recorder"].blueprint.root_container)
    quantity, unit = CURVE_QUANTITY["dissipation"]
    assert quantity in views["/curve/control"] and f"({unit})" in views["/curve/control"]
    assert "load factor" in views["/curve/load_factor"]
    assert views["/curve/load"].startswith("load (N)")  # the load view holds the load alone
    assert "verified" in R.verify_rrd(path)


def test_inspect_shows_the_control_mode(dissipation, capsys):
    info = R.inspect_rrd(dissipation["path"])
    assert info["control"] == "dissipation" and info["control_unit"] == "N mm"
    assert main(["inspect", str(dissipation["path"])]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert any(line.split() == ["control", "dissipation"] for line in lines)


def test_curve_in_step_order_against_control_and_load_factor(dissipation, tmp_path):
    run = R.read_rrd(dissipation["path"])
    plt = pyplot()
    fig, (a, b) = plt.subplots(1, 2)
    try:
        draw_curve(a, run, x_name="control")
        draw_curve(b, run, x_name="load_factor")
        # one line through the steps as they come from the origin: nothing sorted by x
        np.testing.assert_array_equal(a.lines[0].get_xdata(), np.concatenate([[0.0], run.control_value]))
        np.testing.assert_array_equal(b.lines[0].get_xdata(), np.concatenate([[0.0], run.imposed_displacement]))
        assert np.diff(b.lines[0].get_xdata()).min() < 0
        assert a.get_xlabel() == f"{run.control_quantity} (N mm)"
        assert b.get_xlabel() == "load factor lambda (mm)"
    finally:
        plt.close(fig)
    out = {x: tmp_path / f"{x}.png" for x in ("control", "load_factor", "imposed_displacement")}
    for x, png in out.items():
        assert main(["render", str(dissipation["path"]), "-o", str(png), "--curve", "--x", x]) == 0
        assert png.stat().st_size > 5000
    assert out["control"].read_bytes() != out["load_factor"].read_bytes()
    with pytest.raises(InputError, match="control, .*crack_opening"):
        render_curve(run, tmp_path / "bad.png", x="energy")


def test_displacement_control_records_the_imposed_displacement(tmp_path):
    path = tmp_path / "disp.rrd"
    result, _ = run_bar(path, SMALL_BAR, fields=())
    run = R.read_rrd(path)
    assert run.control == "displacement" and run.control_unit == "mm"
    np.testing.assert_array_equal(run.control_value, [s.control_value for s in result.arrays["steps"]])
    np.testing.assert_array_equal(run.control_value, run.imposed_displacement)


def test_a_recording_from_before_the_control_modes_still_reads(tmp_path, monkeypatch):
    """A writer without the control keys, control_value and its series (as before): the reader
    takes it as displacement control."""
    monkeypatch.setattr(W, "control_meta", lambda *control: {})
    monkeypatch.delitem(W.STEP_VALUES, "control_value")
    monkeypatch.setattr(W.RerunRecorder, "_log_control", lambda self, result: None)
    path = tmp_path / "old.rrd"
    result, _ = run_bar(path, SMALL_BAR, fields=())
    assert not {"control", "control_quantity", "control_unit"} & meta_components(path)
    assert not scalars(path, "/curve/control")
    run = R.read_rrd(path)
    assert (run.control, run.control_quantity, run.control_unit) == ("displacement", "imposed displacement", "mm")
    np.testing.assert_array_equal(run.control_value, run.imposed_displacement)
    assert run.n_steps == len(result.arrays["steps"]) and R.inspect_rrd(path)["control"] == "displacement"
    render_curve(run, tmp_path / "old.png", x="control")
    assert (tmp_path / "old.png").stat().st_size > 5000
