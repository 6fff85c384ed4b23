"""Ensembles through ``latticefrac ensemble`` (issue 14's report), side by side in one run:

(1) the 50 random panels of ``stress/realisations.py`` (50 x 50 mm, notches 5 x 2 mm, min_distance
2.5, 500 steps to 0.1 mm, stop below 2 % of the peak) through ``run_ensemble``, seeds 0-49, without
and with a strength field (``strength_cov`` 0.2, correlation length 2.5 mm, ``field_seed`` 1): the
spread of the peaks (mean, CV, Weibull), iterations, failures;
(2) ensemble throughput: the same 50 uniform runs on 1 and on 2 workers (wall time, runs per
minute; the tables compared);
(3) the direct-tension specimen (100 x 100 mm, min_distance 2) uniform and with the field: peak,
cracked Gauss points at the end, and whether the damage localises (the share of the dissipated
energy within the 10 mm band around the most damaged row);
(4) a size-effect series: double-edge-notched panels of 50, 100 and 200 mm (notches 1/10 of the width,
min_distance 2.5 mm) on seeds 1-3, sigma_N = P / (t D) and Bazant's law fitted, with the plot.

    .venv/bin/python benchmarks/bench_ensemble.py [--seeds 0-49] [--size-seeds 1-3] [--no-readme]
"""

from __future__ import annotations

import argparse
import logging
import shutil
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
from _common import BENCHMARKS, RESULTS, load_average, log, machine, machine_line, write_json, write_readme_section

from latticefrac.ensemble import run_ensemble
from latticefrac.params import resolve
from latticefrac.scenes import get

PANEL = {
    "width": 50,
    "height": 50,
    "notch_depth": 5,
    "notch_width": 2,
    "min_distance": 2.5,
    "final_displacement": 0.1,
    "steps": 500,
    "stop_fraction": 0.02,
}
FIELD = {"strength_cov": 0.2, "correlation_length": 2.5, "field_seed": 1}


def ensemble(out: Path, seeds: str, sets: dict[str, Any], workers: int, vary: list[str] | None = None) -> dict:
    """One ensemble run into ``out`` (fresh), with its wall seconds and statistics."""
    shutil.rmtree(out, ignore_errors=True)
    t0 = time.perf_counter()
    result = run_ensemble(
        "double-edge-notched", seeds, {k: str(v) for k, v in sets.items()}, vary, out=out, workers=workers
    )
    wall = time.perf_counter() - t0
    rows = result.rows
    return {
        "wall_seconds": wall,
        "runs": len(rows),
        "failed": sum(bool(r.get("error")) or not r.get("converged") for r in rows),
        "iterations": int(sum(r.get("iterations") or 0 for r in rows)),
        "peaks": [r.get("peak_load") for r in rows],
        "statistics": result.statistics,
    }


def localisation(summary_steps: Any, problem: Any) -> dict[str, float]:
    """Cracked Gauss points and the share of the law's dissipation within 10 mm of the most dissipating height."""
    last = summary_steps.last
    geo_centre = 0.5 * (problem.lattice.facets[:, 0] + problem.lattice.facets[:, 1])
    energy = last.kappa.max(axis=1)  # a proxy per element: the largest opening reached (mm)
    y = geo_centre[:, 1]
    bins = np.linspace(y.min(), y.max(), 41)
    per_band = np.histogram(y, bins, weights=energy)[0]
    centre = 0.5 * (bins[np.argmax(per_band)] + bins[np.argmax(per_band) + 1])
    near = np.abs(y - centre) <= 5.0
    return {
        "cracked_gauss_points": int(last.cracked_gauss_points),
        "opening_share_within_10mm_band": float(energy[near].sum() / max(energy.sum(), 1e-300)),
    }


def direct_tension(with_field: bool) -> dict[str, Any]:
    """The direct-tension run, uniform or with the field: peak, cracked points, localisation."""
    scene = get("direct-tension")
    p = resolve(scene.params, FIELD if with_field else {})
    t0 = time.perf_counter()
    result = scene.run(p)
    s = result.summary
    return {
        "field": with_field,
        "peak_load": s["peak_load"],
        "displacement_at_peak": s["displacement_at_peak"],
        "dissipated_energy": s["dissipated_energy"],
        "iterations": s["total_iterations"],
        "seconds": time.perf_counter() - t0,
        **localisation(result.arrays["steps"], result.arrays["problem"]),
    }


def stats_line(name: str, e: dict[str, Any]) -> str:
    """A markdown row of an ensemble's peak statistics."""
    st = e["statistics"]
    w = st.get("weibull") or {}
    return (
        f"| {name} | {e['runs']} | {e['failed']} | {st['mean']:.2f} | {st['std']:.2f} | {100 * st['cv']:.1f} % | "
        f"{st['min']:.2f}-{st['max']:.2f} | {w.get('shape', float('nan')):.1f} | {e['iterations']} | {e['wall_seconds']:.0f} |"
    )


def main() -> None:
    """Run the four studies, print and write the tables."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", default="0-49")
    ap.add_argument("--size-seeds", default="1-3")
    ap.add_argument("--no-readme", action="store_true")
    args = ap.parse_args()
    logging.getLogger("distributed").setLevel(logging.WARNING)
    info, before = machine(), load_average()
    work = Path(tempfile.mkdtemp(prefix="bench_ensemble_"))
    log(f"ensembles under {work}")
    two = ensemble(work / "uniform2", args.seeds, PANEL, 2)
    one = ensemble(work / "uniform1", args.seeds, PANEL, 1)
    field = ensemble(work / "field2", args.seeds, {**PANEL, **FIELD}, 2)
    same = two["peaks"] == one["peaks"]
    log(f"uniform 2 workers {two['wall_seconds']:.0f} s, 1 worker {one['wall_seconds']:.0f} s, same peaks {same}")
    tension = [direct_tension(False), direct_tension(True)]
    sizes = "width,height,notch_depth=50,50,5;100,100,10;200,200,20"
    size_run = ensemble(work / "size", args.size_seeds, {"min_distance": 2.5}, 2, [sizes])
    from latticefrac.ensemble import read_table
    from latticefrac.viewers import viewer

    plot_dir = BENCHMARKS / "results" / "size_effect"
    plot_dir.mkdir(parents=True, exist_ok=True)
    viewer("ensemble")(plot_dir, read_table(work / "size"), size_run["statistics"])
    after = load_average()
    write_json(
        RESULTS / "ensemble.json",
        {
            "machine": info,
            "uniform_2_workers": two,
            "uniform_1_worker": one,
            "field": field,
            "direct_tension": tension,
            "size": size_run,
        },
    )
    size = (size_run["statistics"].get("size_effect") or {}).get("fit") or {}
    header = (
        "| ensemble | runs | failed or not converged | mean peak, N | std, N | CV | range, N | Weibull shape "
        "| iterations | wall s |\n|" + "---|" * 10
    )
    text = "\n".join(
        [
            "`.venv/bin/python benchmarks/bench_ensemble.py`. "
            + machine_line(info, after=after)
            + f" Load before {before}.",
            "",
            "(1) and (2): the 50 panels of `stress/realisations.py` through `latticefrac ensemble` (seeds "
            f"{args.seeds}; field: strength_cov 0.2, correlation_length 2.5 mm, field_seed 1, lognormal, gaussian model).",
            "",
            header,
            stats_line("uniform, 2 workers", two),
            stats_line("uniform, 1 worker", one),
            stats_line("strength field, 2 workers", field),
            "",
            f"Throughput: {60 * two['runs'] / two['wall_seconds']:.1f} runs per minute on 2 workers against "
            f"{60 * one['runs'] / one['wall_seconds']:.1f} on 1 ({one['wall_seconds'] / two['wall_seconds']:.2f} x); "
            f"the two tables' peaks are {'identical' if same else 'NOT identical'}.",
            "",
            "(3) Direct tension (100 x 100 mm, min_distance 2), uniform against the field above:",
            "",
            "| strength | peak, N | displacement at peak, mm | dissipated, N mm | cracked Gauss points | largest opening "
            "within the 10 mm band of most opening | iterations | s |",
            "|" + "---|" * 8,
            *[
                f"| {'field' if t['field'] else 'uniform'} | {t['peak_load']:.1f} | {t['displacement_at_peak']:.4f} | "
                f"{t['dissipated_energy']:.3f} | {t['cracked_gauss_points']} | "
                f"{100 * t['opening_share_within_10mm_band']:.0f} % | {t['iterations']} | {t['seconds']:.0f} |"
                for t in tension
            ],
            "",
            f"(4) Size effect: double-edge-notched 50, 100, 200 mm (notches D/10, min_distance 2.5), seeds "
            f"{args.size_seeds}: Bazant's law sigma_N = B f_t / sqrt(1 + D / D0) with B = {size.get('B', float('nan')):.3g}, "
            f"D0 = {size.get('D0', float('nan')):.3g} mm. Plot: `results/size_effect/size_effect.png`. "
            "Data: `results/ensemble.json`.",
        ]
    )
    print(text)
    if not args.no_readme:
        write_readme_section("ensemble", text, heading_if_new="## Ensembles (`bench_ensemble.py`)\n\n")


if __name__ == "__main__":
    main()
