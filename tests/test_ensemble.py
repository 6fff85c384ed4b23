"""Ensembles on Dask (latticefrac.ensemble, latticefrac ensemble): 1 and 2 workers give the same
table, a run that raises is a row with its error, resume runs only what is missing, the
statistics on known samples, refused input, and the command with its figures."""

from __future__ import annotations

import argparse
import json
import math
import re

import numpy as np
import pytest

from latticefrac import ensemble_cli
from latticefrac.ensemble import (
    VOLATILE,
    bazant_fit,
    parse_vary,
    peak_statistics,
    plan,
    read_table,
    run_ensemble,
    write_table,
)
from latticefrac.errors import InputError

SCENE = "double-edge-notched"
SMALL = {"min_distance": "8", "steps": "10"}


@pytest.fixture(scope="module")
def scheduler():
    """One 2-worker LocalCluster (processes, 1 thread each) for the module: it costs seconds to start."""
    from distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0") as cluster:
        yield cluster.scheduler_address


def _stable(rows):
    return [{k: v for k, v in row.items() if k not in VOLATILE} for row in rows]


def test_two_workers_give_the_table_of_one(tmp_path, scheduler):
    one = run_ensemble(SCENE, seeds="0-3", sets=SMALL, out=tmp_path / "one", workers=1)
    two = run_ensemble(SCENE, seeds="0-3", sets=SMALL, out=tmp_path / "two", scheduler=scheduler)
    assert [row["seed"] for row in one.rows] == [0, 1, 2, 3]
    assert len({row["worker"] for row in two.rows}) == 2  # both workers took runs
    assert _stable(one.rows) == _stable(two.rows)
    assert _stable(read_table(tmp_path / "two")) == _stable(two.rows)
    peaks = [row["peak_load"] for row in one.rows]
    assert all(p > 0 for p in peaks) and len(set(peaks)) == 4  # the seeds do change the arrangement
    summary = json.loads((tmp_path / "one" / one.rows[0]["json"]).read_text())
    assert summary["parameters"]["seed"] == 0 and summary["peak_load"] == peaks[0]
    assert one.statistics["n"] == 4 and one.statistics["mean"] == pytest.approx(np.mean(peaks))
    assert (tmp_path / "two" / "ensemble.csv").read_text().count("\n") == 5
    assert one.dashboard and one.dashboard.startswith("http")


def test_a_run_that_raises_is_a_row_with_its_error(tmp_path, scheduler):
    # control=cmod passes the parameter checks but fails inside the run: the panel has no gauge
    result = run_ensemble(
        SCENE, seeds="0-1", sets=SMALL, vary=["control=displacement,cmod"], out=tmp_path, scheduler=scheduler
    )
    assert [(row["control"], row["seed"]) for row in result.rows] == [
        ("displacement", 0),
        ("displacement", 1),
        ("cmod", 0),
        ("cmod", 1),
    ]
    good, bad = result.rows[:2], result.rows[2:]
    assert all(row["error"] == "" and row["converged"] and row["peak_load"] > 0 for row in good)
    assert all("InputError" in row["error"] and "gauge" in row["error"] and not row["converged"] for row in bad)
    assert "traceback" in json.loads((tmp_path / bad[0]["json"]).read_text())
    assert [g["group"] for g in result.statistics["groups"]] == ["control=displacement"]
    assert len(result.statistics["failed"]) == 2 and result.statistics["n"] == 2


def test_resume_runs_only_the_missing_rows(tmp_path, scheduler):
    first = run_ensemble(SCENE, seeds="0-2", sets=SMALL, out=tmp_path, scheduler=scheduler)
    assert first.ran == 3
    again = run_ensemble(SCENE, seeds="0-2", sets=SMALL, out=tmp_path, scheduler=scheduler)
    assert again.ran == 0 and again.dashboard is None and again.rows == first.rows
    write_table(tmp_path, [row for row in first.rows if row["seed"] != 1])
    third = run_ensemble(SCENE, seeds="0-2", sets=SMALL, out=tmp_path, scheduler=scheduler)
    assert third.ran == 1
    assert _stable(third.rows) == _stable(first.rows)
    more = run_ensemble(SCENE, seeds="0-3", sets=SMALL, out=tmp_path, scheduler=scheduler)
    assert more.ran == 1 and len(more.rows) == 4  # a longer seed range adds only its new runs


def test_peak_statistics_of_a_known_sample():
    stats = peak_statistics([1.0, 2.0, 3.0, 4.0])
    assert stats["n"] == 4 and stats["mean"] == 2.5
    assert stats["std"] == pytest.approx(math.sqrt(5.0 / 3.0))
    assert stats["cv"] == pytest.approx(math.sqrt(5.0 / 3.0) / 2.5)
    sample = 10.0 * np.random.default_rng(3).weibull(8.0, size=2000)
    weibull = peak_statistics(sample)["weibull"]
    assert weibull["shape"] == pytest.approx(8.0, rel=0.05) and weibull["scale"] == pytest.approx(10.0, rel=0.01)
    assert peak_statistics([5.0])["std"] is None and peak_statistics([5.0, 5.0, 5.0])["weibull"] is None
    assert peak_statistics([])["mean"] is None


def test_bazant_fit_recovers_the_law():
    size = np.array([25.0, 50.0, 100.0, 200.0])
    sigma = 1.3 * 3.0 / np.sqrt(1.0 + size / 40.0)
    fit = bazant_fit(size, sigma, tensile_strength=3.0)
    assert fit["B"] == pytest.approx(1.3, rel=1e-6) and fit["D0"] == pytest.approx(40.0, rel=1e-6)
    assert bazant_fit([25.0, 50.0], [1.0, 0.9], 3.0)["B"] is None


def test_vary_groups_parameters_together_and_as_a_product():
    sizes = parse_vary(["width,height,notch_depth=50,50,5;100,100,10"])
    assert sizes == [
        {"width": "50", "height": "50", "notch_depth": "5"},
        {"width": "100", "height": "100", "notch_depth": "10"},
    ]
    assert len(parse_vary(["width,height=50,50;100,100", "tensile_strength=1,2,3"])) == 6
    assert parse_vary(["depth_divisions=2,4;4,8"]) == [{"depth_divisions": "2,4"}, {"depth_divisions": "4,8"}]
    ensemble = plan(SCENE, seeds="0-1", sets=SMALL, vary=["width,height,notch_depth=50,50,5;100,100,10;200,200,20"])
    assert len(ensemble.runs) == 6 and ensemble.size_key == "width"
    assert [run.order for run in ensemble.runs][:3] == [(0, 0), (0, 1), (1, 0)]
    assert len({run.run_id for run in ensemble.runs}) == 6


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"scene": "no-such-scene"}, "unknown scene 'no-such-scene'"),
        ({"seeds": "3-x"}, "--seeds"),
        ({"seeds": "-1"}, "--seeds"),
        ({"sets": {"no_such": "1"}}, "--set: unknown parameter 'no_such'"),
        ({"vary": ["no_such=1,2"]}, "--vary no_such=1: unknown parameter 'no_such'"),
        ({"vary": ["width,height=50,50;100"]}, "needs 2 values"),
        ({"vary": ["width"]}, "--vary expects"),
        ({"vary": ["width=50,50.0"]}, "repeats the run"),
        ({"sets": {"seed": "3"}}, "--seeds sets the parameter 'seed'"),
        ({"workers": 0}, "--workers must be a whole number >= 1, got 0"),
        ({"scheduler": "localhost"}, "--scheduler must be an address such as tcp://host:8786, got 'localhost'"),
        (
            {"scene": "tension-fracture", "sets": {"steps": "10"}},
            "--seeds: scene 'tension-fracture' has no 'seed' parameter",
        ),
    ],
)
def test_bad_input_is_refused_before_any_run(tmp_path, kwargs, message):
    options = {"scene": SCENE, "seeds": "0-1", "sets": SMALL, "out": tmp_path / "out", **kwargs}
    with pytest.raises(InputError, match=re.escape(message)):
        run_ensemble(options.pop("scene"), **options)
    assert not (tmp_path / "out").exists()


def test_the_command_writes_table_statistics_recordings_and_figures(tmp_path, scheduler, monkeypatch, capsys):
    import viz.ensemble

    # the entry point exists once the project is reinstalled with the new pyproject; here: the function itself
    monkeypatch.setattr("latticefrac.viewers.viewer", lambda name: viz.ensemble.plot_ensemble)
    parser = argparse.ArgumentParser(prog="latticefrac")
    ensemble_cli.add_parser(parser.add_subparsers(dest="command", required=True))
    out = tmp_path / "sizes"
    argv = ["ensemble", SCENE, "--seeds", "0-1", "--set", "steps=10", "--set", "min_distance=6", "--out", str(out)]
    argv += ["--vary", "width,height,notch_depth=36,36,4;48,48,5;60,60,6", "--scheduler", scheduler]
    argv += ["--record", "--plot"]
    args = parser.parse_args(argv)
    assert args.func(args) == 0
    err = capsys.readouterr().err
    assert "Dask dashboard: http" in err and "wrote" in err
    stats = json.loads((out / "statistics.json").read_text())
    assert [g["n"] for g in stats["groups"]] == [2, 2, 2]
    assert stats["size_effect"]["size"] == [36.0, 48.0, 60.0] and "B" in stats["size_effect"]["fit"]
    for name in ("band.png", "peaks.png", "size_effect.png", "ensemble.parquet", "ensemble.csv"):
        assert (out / name).stat().st_size > 0
    rows = read_table(out)
    assert len(rows) == 6 and all((out / row["rrd"]).stat().st_size > 0 for row in rows)
