"""Ensembles of scene runs on Dask: one task per (seed, ``--vary`` combination), one table.

    run_ensemble("double-edge-notched", seeds="0-9", sets={"min_distance": "4"},
                 vary=["width,height,notch_depth=50,50,5;100,100,10;200,200,20"], workers=2, out="den")

``vary``: each item is ``key=v1,v2,...`` (one parameter; ``;`` separates the values instead when
they hold commas, as tuple parameters do) or ``k1,k2,...=a1,a2,...;b1,b2,...`` (several
parameters varied together, one ``;``-separated group per run: geometrically similar sizes).
Separate items combine as a Cartesian product, and every combination runs once per seed.

Each run is a task on a ``dask.distributed`` cluster: a ``LocalCluster`` of ``workers`` processes
with one thread each (and one Numba thread), or the cluster at ``scheduler`` (``tcp://host:8786``).
A run that raises becomes a row with its ``error`` (``converged`` False); the others go on.
Results: ``OUT/ensemble.parquet`` and ``OUT/ensemble.csv`` (one row per run: run_id, scene,
group, every parameter, the scalar summary keys of a single run with ``_result`` appended to
those named like a parameter (``steps_result``: the steps taken), converged, iterations,
wall_seconds, worker, error, json, rrd), ``OUT/runs/NAME.json`` (each run's summary, as
``latticefrac run --json`` writes it) and ``OUT/statistics.json`` (``ensemble_statistics``).
Re-running the same command skips the rows already in the table without an error (resume).
Rows are sorted by (combination, seed): 1 and N workers give the same table but for VOLATILE. N, mm, MPa.
"""

from __future__ import annotations

import hashlib
import importlib.util
import itertools
import json
import math
import os
import re
import time
import traceback
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from latticefrac.errors import InputError
from latticefrac.jsonio import dumps, plain

TABLE, CSV, STATISTICS, RUNS = "ensemble.parquet", "ensemble.csv", "statistics.json", "runs"
# the parameter that sets the size D of a geometrically similar series (sigma_N = peak / (thickness D))
SIZE_KEYS = {"double-edge-notched": "width", "direct-tension": "width", "three-point-bending": "depth"}
# columns that depend on where and how fast a run went, not on what it computed
VOLATILE = ("wall_seconds", "worker", "run_seconds")
_SCHEDULER = re.compile(r"^(tcp|tls|ucx|inproc)://[^\s/:]+(:\d{1,5})?$")


@dataclass(frozen=True)
class Run:
    """One task: the scene, its overrides (strings as on the command line), the resolved
    parameters (``params.as_dict``), ``run_id`` (hash of scene and parameters, the resume key),
    ``group`` (the ``--vary`` combination, ``k=v`` joined by spaces; "" without ``--vary``),
    ``order`` (combination index, seed) and ``name`` (the file stem under ``runs/``)."""

    scene: str
    overrides: Mapping[str, Any]
    parameters: Mapping[str, Any]
    run_id: str
    group: str
    order: tuple[int, int]
    name: str


@dataclass(frozen=True)
class Ensemble:
    """The runs of an ensemble in table order, the varied keys and the size parameter (or None)."""

    scene: str
    runs: tuple[Run, ...]
    vary_keys: tuple[str, ...]
    size_key: str | None


@dataclass(frozen=True)
class EnsembleResult:
    """What ``run_ensemble`` did: this ensemble's rows (dicts, table order; the table file also
    keeps the rows of earlier commands with other parameters, after them), how many tasks ran
    this time (0: all were in the table), the statistics, the table's path and the dashboard
    address (None when nothing ran)."""

    rows: list[dict[str, Any]]
    ran: int
    statistics: dict[str, Any]
    table: Path
    dashboard: str | None


def parse_vary(items: Sequence[str] | None) -> list[dict[str, str]]:
    """The combinations of ``--vary`` items (module docstring), in order; ``[{}]`` without any."""
    combos: list[dict[str, str]] = [{}]
    seen: set[str] = set()
    for item in items or ():
        keys_text, sep, values_text = item.partition("=")
        keys = [k.strip() for k in keys_text.split(",")]
        if not sep or not all(keys) or not values_text.strip():
            raise InputError(f"--vary expects key=v1,v2,... or k1,k2=a1,a2;b1,b2, got {item!r}")
        if seen & set(keys) or len(set(keys)) < len(keys):
            raise InputError(f"--vary {item!r}: a parameter is varied twice")
        seen.update(keys)
        values: list[tuple[str, ...]]
        if len(keys) == 1:
            split = ";" if ";" in values_text else ","
            values = [(v.strip(),) for v in values_text.split(split) if v.strip()]
        else:
            groups = [g for g in values_text.split(";") if g.strip()]
            values = [tuple(v.strip() for v in g.split(",")) for g in groups]
            for group, value in zip(groups, values):
                if len(value) != len(keys) or not all(value):
                    raise InputError(
                        f"--vary {item!r}: each ';'-separated group needs {len(keys)} values "
                        f"({', '.join(keys)}), got {group!r}"
                    )
        combos = [{**c, **dict(zip(keys, v))} for c in combos for v in values]
    return combos


def _seeds(seeds: str | int | Sequence[int] | None) -> tuple[int, ...] | None:
    if seeds is None:
        return None
    from latticefrac.calibrate.elastic import parse_seeds

    try:
        return parse_seeds(seeds)
    except InputError as exc:
        raise InputError(f"--seeds: {exc}") from None


def _assignments(sets: Mapping[str, Any] | Sequence[str] | None) -> dict[str, Any]:
    from latticefrac.params import parse_assignments

    if sets is None:
        return {}
    if isinstance(sets, Mapping):
        return dict(sets)
    return dict(parse_assignments(list(sets)))


def _name(combo: Mapping[str, Any], seed: int | None) -> str:
    parts = [f"{k}-{v}" for k, v in combo.items()] + ([f"seed-{seed}"] if seed is not None else [])
    return re.sub(r"[^A-Za-z0-9.+-]", "_", "_".join(parts)) or "run"


def plan(
    scene: str,
    seeds: str | int | Sequence[int] | None = None,
    sets: Mapping[str, Any] | Sequence[str] | None = None,
    vary: Sequence[str] | None = None,
) -> Ensemble:
    """The runs of an ensemble, every parameter resolved now: ``InputError`` naming the option
    and value for a bad seed range, an unknown scene or parameter, or a bad value. ``scene``: a
    built-in scene's name or a ``.toml`` scene file; ``sets``: ``{key: value}`` or ``["k=v"]``."""
    from latticefrac import scenes
    from latticefrac.params import as_dict, resolve

    base: dict[str, Any] = {}
    if scene.endswith(".toml"):
        from latticefrac.cli import load_scene_file

        scene, base = load_scene_file(Path(scene))
    found = scenes.get(scene)
    base.update(_assignments(sets))
    try:
        resolve(found.params, base)
    except InputError as exc:
        raise InputError(f"--set: {exc}") from None
    seed_list = _seeds(seeds)
    combos = parse_vary(vary)
    if seed_list is not None:
        if "seed" not in as_dict(resolve(found.params, base)):
            raise InputError(f"--seeds: scene {scene!r} has no 'seed' parameter (vary another one with --vary)")
        if "seed" in base or "seed" in combos[0]:
            raise InputError("--seeds sets the parameter 'seed': do not give it in --set or --vary as well")
    runs: dict[str, Run] = {}
    for index, combo in enumerate(combos):
        for seed in seed_list if seed_list is not None else (None,):
            overrides = {**base, **combo, **({"seed": seed} if seed is not None else {})}
            try:
                parameters = as_dict(resolve(found.params, overrides))
            except InputError as exc:
                raise InputError(f"--vary {' '.join(f'{k}={v}' for k, v in combo.items())}: {exc}") from None
            text = json.dumps({"scene": scene, "parameters": parameters}, sort_keys=True)
            run_id = hashlib.sha1(text.encode()).hexdigest()[:16]
            if run_id in runs:
                raise InputError(f"--vary: the combination {combo} repeats the run {runs[run_id].name}")
            group = " ".join(f"{k}={v}" for k, v in combo.items())
            order = (index, -1 if seed is None else seed)
            runs[run_id] = Run(scene, overrides, parameters, run_id, group, order, _name(combo, seed))
    keys = tuple(combos[0])
    size = SIZE_KEYS.get(scene)
    return Ensemble(scene, tuple(runs.values()), keys, size if size in keys else None)


def execute_run(scene: str, overrides: Mapping[str, Any], record: str | None = None) -> dict[str, Any]:
    """One run on a worker, with one Numba thread: ``{"summary", "error", "wall_seconds",
    "worker"}``. Every exception becomes ``error`` ("Type: message", the traceback in the
    summary) instead of failing the task. ``record``: path of an ``.rrd`` written by the worker."""
    import numba

    from latticefrac import scenes
    from latticefrac.cli import _versions
    from latticefrac.params import as_dict, resolve

    numba.set_num_threads(1)
    t0 = time.perf_counter()
    summary: dict[str, Any] = {"scene": scene, "parameters": dict(overrides)}
    error = ""
    try:
        found = scenes.get(scene)
        params: Any = resolve(found.params, dict(overrides))
        summary["parameters"] = as_dict(params)
        observers: list[Any] = []
        if record:
            from latticefrac.record.rerun_io import RerunRecorder

            observers.append(RerunRecorder(record))
        summary.update(found.run(params, progress=None, observers=observers).summary)
    except Exception as exc:
        error = f"{type(exc).__name__}: {exc}"
        summary.update(error=error, traceback=traceback.format_exc())
    wall = time.perf_counter() - t0
    summary.update(wall_seconds=wall, threads=numba.get_num_threads(), versions=_versions())
    return {"summary": plain(summary), "error": error, "wall_seconds": wall, "worker": _worker_name()}


def _worker_name() -> str:
    from distributed import get_worker

    try:
        return str(get_worker().name)
    except ValueError:  # not on a worker
        return "local"


def _row(run: Run, out: Mapping[str, Any], json_name: str, rrd: str) -> dict[str, Any]:
    summary, error = out["summary"], out["error"]
    row: dict[str, Any] = {"run_id": run.run_id, "scene": run.scene, "group": run.group}
    for key, value in run.parameters.items():
        row[key] = json.dumps(value) if isinstance(value, list) else value
    skip = {"scene", "error", "traceback", "wall_seconds", "threads"}  # in the row already, or per worker
    for key, value in summary.items():
        if key not in skip and (value is None or isinstance(value, (bool, int, float, str))):
            row[f"{key}_result" if key in run.parameters else key] = value
    converged = not error and bool(summary.get("all_converged", True)) and not summary.get("failed_step")
    row.update(
        converged=converged,
        iterations=summary.get("total_iterations"),
        wall_seconds=out["wall_seconds"],
        worker=out["worker"],
        error=error,
        json=json_name,
        rrd=rrd,
    )
    return row


def _check_options(workers: int, scheduler: str | None, out: Path) -> None:
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise InputError(f"--workers must be a whole number >= 1, got {workers!r}")
    if scheduler is not None and not _SCHEDULER.match(scheduler):
        raise InputError(f"--scheduler must be an address such as tcp://host:8786, got {scheduler!r}")
    if out.exists() and not out.is_dir():
        raise InputError(f"--out must be a directory, got the file {str(out)!r}")


def _client(workers: int, scheduler: str | None) -> Any:
    from distributed import Client, LocalCluster

    if scheduler is not None:
        try:
            return Client(scheduler, timeout=10)
        except (OSError, TimeoutError) as exc:
            raise InputError(f"--scheduler {scheduler}: cannot connect: {exc}") from None
    # one thread per worker process and one Numba thread in it: a run is the unit of parallelism
    env = {"NUMBA_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, env=env, dashboard_address=":0")
    return Client(cluster)


def run_ensemble(
    scene: str,
    seeds: str | int | Sequence[int] | None = None,
    sets: Mapping[str, Any] | Sequence[str] | None = None,
    vary: Sequence[str] | None = None,
    *,
    out: str | os.PathLike,
    workers: int = 1,
    scheduler: str | None = None,
    record: bool = False,
    progress: Callable[[int, int, dict[str, Any]], None] | None = None,
    say: Callable[[str], None] | None = None,
) -> EnsembleResult:
    """Run the ensemble (module docstring) and write ``out``; the runs already in its table
    without an error are not run again. ``progress(done, total, row)`` after each run;
    ``say(message)`` for the dashboard address and what was skipped."""
    out_dir = Path(out)
    _check_options(workers, scheduler, out_dir)
    ensemble = plan(scene, seeds, sets, vary)
    old = read_table(out_dir)
    rows = {row["run_id"]: row for row in old}
    todo = [run for run in ensemble.runs if run.run_id not in rows or rows[run.run_id].get("error")]
    say = say or (lambda message: None)
    if len(todo) < len(ensemble.runs):
        say(f"resume: {len(ensemble.runs) - len(todo)} of {len(ensemble.runs)} runs are in {out_dir / TABLE}")
    (out_dir / RUNS).mkdir(parents=True, exist_ok=True)
    dashboard = None
    if todo:
        dashboard = _submit_all(ensemble, todo, rows, out_dir, (workers, scheduler), record, progress, say)
    mine = _ordered(ensemble, rows)[: len(ensemble.runs)]  # the table file: written by _submit_all
    stats = ensemble_statistics(mine, ensemble)
    text = dumps(stats, indent=2) + "\n"
    _atomic(out_dir / STATISTICS, lambda path: Path(path).write_text(text))
    return EnsembleResult(mine, len(todo), stats, out_dir / TABLE, dashboard)


def _submit_all(
    ensemble: Ensemble,
    todo: list[Run],
    rows: dict[str, dict[str, Any]],
    out_dir: Path,
    cluster: tuple[int, str | None],
    record: bool,
    progress: Callable[[int, int, dict[str, Any]], None] | None,
    say: Callable[[str], None],
) -> str:
    """Submit ``todo`` to the cluster of (workers, scheduler) and fill ``rows`` and the runs' JSON
    as they finish (the table too when interrupted, to resume from there); the dashboard address."""
    from distributed import as_completed

    with _client(*cluster) as client:
        dashboard = str(client.dashboard_link)
        served = importlib.util.find_spec("bokeh") is not None  # distributed serves its dashboard with bokeh
        say(f"Dask dashboard: {dashboard}" + ("" if served else " (not served here: pip install 'bokeh>=3.1')"))
        futures = {}
        for run in todo:
            rrd = str((out_dir / RUNS / f"{run.name}.rrd").resolve()) if record else None
            futures[client.submit(execute_run, run.scene, dict(run.overrides), rrd, key=f"run-{run.run_id}")] = run
        try:
            for done, future in enumerate(as_completed(futures), start=1):
                run = futures[future]
                try:
                    result = future.result()
                except Exception as exc:  # the worker died or the task could not run there
                    error = f"{type(exc).__name__}: {exc}"
                    result = {"summary": {"scene": run.scene, "error": error}, "error": error}
                    result.update(wall_seconds=None, worker=None)
                text = dumps(result["summary"], indent=2, note_key="undefined_values") + "\n"
                _atomic(out_dir / RUNS / f"{run.name}.json", lambda path: Path(path).write_text(text))  # noqa: B023
                rrd = f"{RUNS}/{run.name}.rrd" if record and not result["error"] else ""
                rows[run.run_id] = _row(run, result, f"{RUNS}/{run.name}.json", rrd)
                if progress:
                    progress(done, len(todo), rows[run.run_id])
        finally:
            write_table(out_dir, _ordered(ensemble, rows))
    return dashboard


def _ordered(ensemble: Ensemble, rows: Mapping[str, dict[str, Any]]) -> list[dict[str, Any]]:
    """This ensemble's rows in (combination, seed) order, then rows of earlier commands by run_id."""
    mine = [rows[run.run_id] for run in ensemble.runs if run.run_id in rows]
    ids = {run.run_id for run in ensemble.runs}
    return mine + [rows[k] for k in sorted(rows) if k not in ids]


def _atomic(path: Path, write: Callable[[str], Any]) -> None:
    # through a temporary file in the same folder, so that an interruption never leaves half a file
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        write(str(tmp))
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def _column_type(values: list[Any]) -> Any:
    import pyarrow as pa

    kinds = {type(v) for v in values if v is not None}
    for allowed, kind in (({bool}, pa.bool_()), ({int}, pa.int64()), ({int, float}, pa.float64())):
        if kinds and kinds <= allowed:
            return kind
    return pa.string()


def write_table(out_dir: Path, rows: list[dict[str, Any]]) -> None:
    """``out_dir/ensemble.parquet`` and ``.csv`` from ``rows`` (columns: the union, in first-seen
    order; a column of mixed types becomes text), each written through a temporary file."""
    import pyarrow as pa
    import pyarrow.csv as pacsv
    import pyarrow.parquet as pq

    names = list(dict.fromkeys(k for row in rows for k in row))
    columns = {}
    for name in names:
        values = [row.get(name) for row in rows]
        kind = _column_type(values)
        if kind == pa.string():
            values = [None if v is None else v if isinstance(v, str) else json.dumps(v) for v in values]
        columns[name] = pa.array(values, type=kind)
    table = pa.table(columns)
    _atomic(out_dir / TABLE, lambda path: pq.write_table(table, path))
    _atomic(out_dir / CSV, lambda path: pacsv.write_csv(table, path))


def read_table(out_dir: str | os.PathLike) -> list[dict[str, Any]]:
    """The rows of ``out_dir/ensemble.parquet`` ([] when there is none yet)."""
    path = Path(out_dir) / TABLE
    if not path.exists():
        return []
    import pyarrow.parquet as pq

    try:
        rows: list[dict[str, Any]] = pq.read_table(str(path)).to_pylist()
    except (OSError, ValueError) as exc:
        raise InputError(f"--out {out_dir}: cannot read {path.name}: {exc}") from None
    if rows and "run_id" not in rows[0]:
        raise InputError(f"--out {out_dir}: {path.name} is not an ensemble table (no run_id column)")
    return rows


# ----------------------------------------------------------------------------------- statistics
def peak_statistics(peaks: Sequence[float | None]) -> dict[str, Any]:
    """n, mean, standard deviation (n - 1), coefficient of variation, min, max and the two-parameter
    Weibull fit (``scipy.stats.weibull_min`` with loc = 0: ``shape`` m, ``scale`` in the peaks'
    unit) of positive peaks; None where a value needs more data (std: 2 peaks, Weibull: 3 that differ)."""
    import numpy as np

    x = np.asarray([p for p in peaks if p is not None and math.isfinite(p)], dtype=float)
    out: dict[str, Any] = {"n": int(x.size), **dict.fromkeys(("mean", "std", "cv", "min", "max", "weibull"))}
    if x.size == 0:
        return out
    out.update(mean=float(x.mean()), min=float(x.min()), max=float(x.max()))
    if x.size >= 2:
        std = float(x.std(ddof=1))
        out.update(std=std, cv=std / float(x.mean()) if x.mean() else None)
    if x.size >= 3 and np.ptp(x) > 0 and x.min() > 0:
        from scipy.stats import weibull_min

        shape, _, scale = weibull_min.fit(x, floc=0.0)
        out["weibull"] = {"shape": float(shape), "scale": float(scale), "loc": 0.0}
    return out


def bazant_fit(size: Sequence[float], sigma: Sequence[float], tensile_strength: float) -> dict[str, Any]:
    """Bazant's size effect law sigma_N = B f_t / sqrt(1 + D / D0) fitted to nominal strengths
    (MPa) at sizes D (mm) by least squares (``scipy.optimize.curve_fit``): B, D0 (mm), their
    standard errors, and None with a ``note`` when fewer than 3 sizes differ or the fit fails."""
    import numpy as np
    from scipy.optimize import curve_fit

    d, s = np.asarray(size, dtype=float), np.asarray(sigma, dtype=float)
    out: dict[str, Any] = {"law": "sigma_N = B f_t / sqrt(1 + D / D0)", "tensile_strength": tensile_strength}
    out.update(B=None, D0=None, B_error=None, D0_error=None)
    if np.unique(d).size < 3:
        return {**out, "note": "needs 3 or more sizes"}

    def law(x: Any, bft: float, d0: float) -> Any:
        return bft / np.sqrt(1.0 + x / d0)

    try:
        p, cov = curve_fit(law, d, s, p0=(float(s.max()) * 1.5, float(np.median(d))), bounds=(1e-12, np.inf))
    except (RuntimeError, ValueError) as exc:
        return {**out, "note": f"the fit failed: {exc}"}
    err = np.sqrt(np.diag(cov)) if np.all(np.isfinite(cov)) else (math.nan, math.nan)
    out.update(B=float(p[0] / tensile_strength), D0=float(p[1]))
    out.update(B_error=float(err[0] / tensile_strength), D0_error=float(err[1]))
    return out


def size_effect(rows: Sequence[Mapping[str, Any]], size_key: str) -> dict[str, Any]:
    """Nominal strength sigma_N = peak / (thickness D) (MPa) of each successful row with D its
    ``size_key`` parameter (mm), the mean per size, and ``bazant_fit`` over every row."""
    ok = [r for r in rows if not r.get("error") and r.get("peak_load") is not None]
    points = [(float(r[size_key]), float(r["peak_load"]) / (float(r["thickness"]) * float(r[size_key]))) for r in ok]
    sizes = sorted({d for d, _ in points})
    means = [sum(s for d, s in points if d == size) / sum(1 for d, _ in points if d == size) for size in sizes]
    f_t = float(ok[0]["tensile_strength"]) if ok else math.nan
    fit = bazant_fit([d for d, _ in points], [s for _, s in points], f_t)
    return {"size_key": size_key, "size": sizes, "sigma_N_mean": means, "points": points, "fit": fit}


def ensemble_statistics(rows: Sequence[Mapping[str, Any]], ensemble: Ensemble) -> dict[str, Any]:
    """``peak_statistics`` of the successful runs' ``peak_load`` (N), over all and per ``--vary``
    group, the failures, and ``size_effect`` when the size parameter is varied."""
    ok = [r for r in rows if not r.get("error")]
    out: dict[str, Any] = {"scene": ensemble.scene, "quantity": "peak_load", "unit": "N", "runs": len(rows)}
    out["failed"] = [
        {"run_id": r["run_id"], "json": r.get("json"), "error": r["error"]} for r in rows if r.get("error")
    ]
    out.update(peak_statistics([r.get("peak_load") for r in ok]))
    out["groups"] = [
        {"group": group, **peak_statistics([r.get("peak_load") for r in members])}
        for group, members in itertools.groupby(ok, key=lambda r: r["group"])
        if ensemble.vary_keys
    ]
    if ensemble.size_key:
        out["size_effect"] = size_effect(ok, ensemble.size_key)
    return out
