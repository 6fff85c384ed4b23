"""benchmarks/bench_reference.py on synthetic curves: the band of the references, a curve against
it, the OOFEM curves it reads, the runs it asks for and its README section, and the dissipated
energy bench_control.py reads off a path that goes back (no fracture run)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import bench_reference as br  # noqa: E402


def curve(u, f, converged=None):
    return {"imposed": list(u), "load": list(f), "converged": [True] * len(u) if converged is None else converged}


# Two references that cross: A peaks early and drops, B peaks later.
A = curve([1.0, 2.0, 3.0, 4.0], [100.0, 80.0, 40.0, 30.0])
B = curve([0.5, 1.5, 2.5, 3.5, 4.5], [50.0, 90.0, 70.0, 50.0, 35.0])


def fake_run(u, f, **more):
    n = len(u)
    return {
        **curve(u, f),
        "iterations": [3] * n,
        "substeps": [1] * n,
        "factorisations": [1] * n,
        "seconds": 1.5,
        "load_before": [0.1, 0.1, 0.1],
        "load_after": [0.2, 0.2, 0.2],
        "other_cpu_cores": 0.0,
        "failure": "",
        "warnings": [],
        **more,
    }


def test_band_drops_unconverged_points_prepends_the_origin_and_ends_at_the_shortest_reference():
    short = curve([1.0, 2.0, 3.0], [100.0, 999.0, 50.0], converged=[True, False, True])
    band = br.reference_band([short, B])
    u, f = band.curves[0]
    assert u.tolist() == [0.0, 1.0, 3.0] and f.tolist() == [0.0, 100.0, 50.0]
    assert band.u_max == 3.0
    assert band.peak == 100.0


def test_band_at_is_the_envelope_of_the_references_interpolated_at_u_itself():
    band = br.reference_band([A, B])
    u = np.array([0.25, 1.0, 1.25, 2.75])
    low, high = br.band_at(band, u)
    fa = np.interp(u, [0, 1, 2, 3, 4], [0, 100, 80, 40, 30])
    fb = np.interp(u, [0, 0.5, 1.5, 2.5, 3.5, 4.5], [0, 50, 90, 70, 50, 35])
    assert np.allclose(low, np.minimum(fa, fb)) and np.allclose(high, np.maximum(fa, fb))


def test_band_at_is_exact_where_the_references_cross_between_their_points():
    # flat 100 against a line to 150 at 2: they cross at 4/3, between the points 1 and 2; a line between
    # the envelope's values at 1 and 2 (100 and 150 high, 75 and 100 low) would give 112.5 and 87.5
    band = br.reference_band([curve([1.0, 2.0], [100.0, 100.0]), curve([2.0], [150.0])])
    low, high = br.band_at(band, np.array([1.25, 1.5]))
    assert high[0] == pytest.approx(100.0) and low[1] == pytest.approx(100.0)


def test_band_width_is_the_largest_gap_and_where_it_is():
    band = br.reference_band([A, B])
    w = br.band_width(band)
    # at u = 1: A 100, B 70 (30); at u = 0.5: A 50, B 50; at u = 3: A 40, B 60 (20); at u = 2.5: A 60, B 70
    assert w["at_displacement"] == 1.0
    assert w["max_width_over_peak"] == pytest.approx(30.0 / 100.0)


def test_against_band_is_zero_inside_and_measures_the_largest_excursion_with_its_side():
    band = br.reference_band([A, B])
    inside = br.against_band(band, curve([1.0, 2.0, 3.0], [80.0, 80.0, 50.0]))
    assert inside["outside_band_over_peak"] == 0.0 and inside["side"] == "inside"
    # 2.0: band [80, 80] -> 10 below; 3.0: band [40, 60] -> 5 above; 4.5 is past u_max (4), unconverged 1.0 dropped
    run = curve([1.0, 2.0, 3.0, 4.5], [500.0, 70.0, 65.0, 0.0], converged=[False, True, True, True])
    d = br.against_band(band, run)
    assert d["points"] == 2
    assert d["outside_band_over_peak"] == pytest.approx(0.10)
    assert d["at_displacement"] == 2.0 and d["side"] == "below"
    assert d["band_width_there_over_peak"] == pytest.approx(0.0)
    assert d["mean_to_middle_over_peak"] == pytest.approx((10.0 + 15.0) / 2 / 100.0)
    assert (d["peak_load"], d["displacement_at_peak"]) == (70.0, 2.0)
    above = br.against_band(band, curve([3.0], [65.0]))
    assert above["side"] == "above" and above["outside_band_over_peak"] == pytest.approx(0.05)


def test_against_band_with_no_point_in_range():
    band = br.reference_band([A, B])
    assert br.against_band(band, curve([5.0], [10.0])) == {"points": 0}


def test_reference_band_refuses_no_curve_and_a_curve_that_goes_back():
    with pytest.raises(ValueError, match="at least one"):
        br.reference_band([])
    with pytest.raises(ValueError, match="curve 1 is not increasing"):
        br.reference_band([A, curve([1.0, 0.8], [10.0, 5.0])])


def test_loads_at_interpolates_and_stops_at_the_last_converged_point():
    assert br.loads_at(A, [0.5, 2.5, 4.0, 4.1]) == [50.0, 60.0, 30.0, None]


def test_parse_references_and_its_refusals():
    assert br.parse_references("1e-4@200, 1e-5@400") == [(1e-4, 200), (1e-5, 400)]
    for bad in ("1e-4", "x@200", "1e-4@0", "-1@10", "1e-4@200,1.0e-4@200"):
        with pytest.raises(ValueError, match="--references"):
            br.parse_references(bad)
    with pytest.raises(SystemExit):
        br.parse_args(["--controls", "displacement,bogus"])


def test_run_specs_do_not_run_the_default_tolerance_twice():
    a = br.parse_args(["--references", "1e-4@200", "--tolerances", "1e-3,5e-3", "--fixed-reference", "1e-6"])
    labels = [(s.label, s.kind) for s in br.run_specs(a, 100, 1e-3)]
    assert labels == [
        ("1e-4@200", "reference"),
        ("fixed 1e-6@100", "reference"),
        ("displacement", "control"),
        ("dissipation", "control"),
        ("displacement, tolerance 5e-3", "tolerance"),
    ]
    a = br.parse_args(["--controls", "dissipation", "--tolerances", "1e-3", "--fixed-reference", "0"])
    assert [s.label for s in br.run_specs(a, 100, 1e-3)][-2:] == ["dissipation", "displacement, tolerance 1e-3"]


def test_oofem_curves_drop_the_t0_step_and_skip_another_scene(tmp_path):
    run = {"imposed": [0.0, 1.0, 2.0], "load": [0.0, 90.0, 85.0], "converged": [True, True, False]}
    path = tmp_path / "oofem.json"
    path.write_text(json.dumps({"fracture": {"params": {"steps": 100}, "oofem_runs": {"default": [run]}}}))
    got, why = br.oofem_curves(path, {"steps": 100, "width": 100.0})
    assert why == "" and got == {"OOFEM default deck": curve([1.0, 2.0], [90.0, 85.0], [True, False])}
    got, why = br.oofem_curves(path, {"steps": 200})
    assert got == {} and "steps 100 != 200" in why
    assert "missing" in br.oofem_curves(tmp_path / "none.json", {})[1]


def test_assemble_and_section_on_fake_runs():
    a = br.parse_args(["--references", "1e-4@4,1e-5@5", "--tolerances", "1e-3", "--fixed-reference", "1e-6"])
    specs = br.run_specs(a, 2, 1e-3)
    runs = {
        "1e-4@4": fake_run(A["imposed"], A["load"]),
        "1e-5@5": fake_run(B["imposed"], B["load"]),
        "fixed 1e-6@2": fake_run([2.0, 4.0], [60.0, 20.0]),
        "displacement": fake_run([1.0, 2.0, 3.0, 4.0], [100.0, 80.0, 50.0, 30.0]),
        "dissipation": fake_run([1.0, 1.8, 2.9], [95.0, 85.0, 45.0]),
    }
    for label, rec in runs.items():
        rec["label"] = label
    oofem = {"OOFEM default deck": curve([1.0, 2.0], [90.0, 85.0])}
    result = br.assemble(runs, specs, oofem)
    assert list(result["references"]) == ["1e-4@4", "1e-5@5"]
    assert result["references"]["1e-5@5"]["total_iterations"] == 15
    assert list(result["compared"]) == ["fixed 1e-6@2", "displacement", "dissipation", "OOFEM default deck"]
    fixed = result["compared"]["fixed 1e-6@2"]["against_band"]
    assert fixed["side"] == "below" and fixed["outside_band_over_peak"] == pytest.approx(0.20)  # 60 against [80, 80]
    assert result["compared"]["OOFEM default deck"]["against_band"]["outside_band_over_peak"] == pytest.approx(0.05)
    result |= {
        "command": "cmd",
        "machine": {"nproc": 2, "cpu": "x", "python": "3", "versions": {}, "commit": "c", "date": "d"},
        "params": {"width": 100.0, "height": 100.0, "steps": 2, "final_displacement": 4.0},
        "nodes": 10,
        "jobs": 2,
        "numba_threads": 1,
        "json": "results/reference.json",
        "wall_seconds": 3.0,
        "oofem_skipped": "",
    }
    text = br.section(result)
    assert "| fixed 1e-6@2 | 2 / 2 | 6 | 2 | 1.5 s | 60 N (2000) | 20.00% (2000, below) |" in text
    assert "| 1e-5@5 | 1e-5 | 5 / 5 | 0 | 15 | 3 | 5 | 90 N (1500) | 1.5 s |" in text
    assert "| OOFEM default deck | 2 / 2 | - | - | - |" in text
    assert "widest 30.00% of the highest peak, at 1000 um" in text


def test_loads_table_gives_the_band_up_to_its_end_only():
    r1 = curve([0.02, 0.025], [300.0, 200.0])
    r2 = curve([0.02, 0.03], [300.0, 50.0])
    result = {"references": {"r1": {"curve": r1}, "r2": {"curve": r2}}, "compared": {}}
    rows = {ln.split(" | ")[0][2:]: ln.strip("| ").split(" | ")[1:] for ln in br.loads_table(result)[4:]}
    # 22 um: r1 260, r2 250; 25 um: r1 200, r2 175; past 25 um, r1 and the band have ended
    assert rows["band low"][3] == "250.0" and rows["band high"][3] == "260.0"
    assert rows["band low"][6] == "175.0" and rows["band high"][6] == "200.0"
    assert rows["band low"][7] == "-" and rows["r1"][7] == "-" and rows["r2"][11] == "50.0"


def test_write_section_only_between_existing_markers(tmp_path):
    readme = tmp_path / "README.md"
    readme.write_text("# top\n")
    assert not br.write_section("body", readme)
    assert readme.read_text() == "# top\n"
    readme.write_text("a\n<!-- bench_reference:start -->\nold\n<!-- bench_reference:end -->\nb\n")
    assert br.write_section("new", readme)
    assert readme.read_text() == "a\n<!-- bench_reference:start -->\nnew\n<!-- bench_reference:end -->\nb\n"


def test_bench_oofem_control_specs_take_a_tolerance_and_refuse_bad_ones():
    import bench_oofem as bo

    assert bo.control_spec("displacement") == ("displacement", None)
    assert bo.control_spec(" displacement@3e-3") == ("displacement", 3e-3)
    assert bo.control_spec("dissipation@0.5") == ("dissipation", 0.5)
    for bad in ("newton", "displacement@0", "displacement@1.5", "cmod@1e-3"):
        with pytest.raises(ValueError):
            bo.control_spec(bad)
    with pytest.raises(ValueError):
        bo.control_spec("displacement@x")


def test_bench_oofem_measures_stored_runs_again_against_a_band_file(tmp_path):
    import bench_oofem as bo

    a = br.parse_args(["--references", "1e-4@4,1e-5@5", "--tolerances", "1e-3"])
    runs = {"1e-4@4": fake_run(A["imposed"], A["load"]), "1e-5@5": fake_run(B["imposed"], B["load"])}
    runs["fixed 1e-6@2"] = fake_run([2.0, 4.0], [60.0, 20.0])
    runs["displacement"] = fake_run([1.0, 2.0, 3.0, 4.0], [100.0, 80.0, 50.0, 30.0])
    runs["dissipation"] = fake_run([1.0, 1.8, 2.9], [95.0, 85.0, 45.0])
    stored = br.assemble(runs, br.run_specs(a, 2, 1e-3), {})
    params = {"width": 100.0, "steps": 2}
    stored |= {"params": params, "machine": {"commit": "c"}}
    path = tmp_path / "reference.json"
    path.write_text(json.dumps(stored))
    # an OOFEM run's curve starts with its t = 0 step, which oofem_curve drops
    peer = {"imposed": [0.0, 1.0, 2.0], "load": [0.0, 90.0, 85.0], "converged": [True] * 3}
    rec = {
        "params": params,
        "oofem_runs": {"default": [peer]},
        "ours_runs": {"displacement@3e-3": [fake_run([1.0, 2.0, 3.0], [100.0, 60.0, 50.0])]},
        "oofem": {"default": {}},
        "ours": {"displacement@3e-3": {}},
    }
    bo.measure_against_band(rec, path)
    assert rec["band"]["source"] == str(path) and rec["band"]["commit"] == "c"
    assert rec["oofem"]["default"]["against_band"]["outside_band_over_peak"] == pytest.approx(0.05)
    ours = rec["ours"]["displacement@3e-3"]["against_band"]
    assert ours["side"] == "below" and ours["outside_band_over_peak"] == pytest.approx(0.20)  # 60 against 80
    bo.measure_against_band(rec, tmp_path / "none.json")  # no band file: no measure left from before
    assert "band" not in rec


def test_bench_control_takes_the_dissipated_energy_where_the_path_first_reaches_the_displacement():
    import bench_control as bc

    # a saw-tooth path whose displacement goes back and forth: np.interp would read it at random
    displacement = [0.4, 0.3, 0.6, 0.5, 1.2, 0.9, 1.1]
    dissipated = [0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0]
    assert bc.dissipated_at(displacement, dissipated, 0.2) == pytest.approx(0.0)  # between (0, 0) and the first point
    assert bc.dissipated_at(displacement, dissipated, 0.5) == pytest.approx(1.0 + 1.0 * (0.5 - 0.3) / 0.3)
    assert bc.dissipated_at(displacement, dissipated, 1.0) == pytest.approx(3.0 + 1.0 * (1.0 - 0.5) / 0.7)
    assert bc.dissipated_at(displacement, dissipated, 0.6) == pytest.approx(2.0)  # exactly at a point
    assert np.isnan(bc.dissipated_at(displacement, dissipated, 1.3))  # never reached
