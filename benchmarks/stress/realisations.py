"""50 random Voronoi realisations of the double-edge-notched panel, each run to separation.

Every run is checked for NaN/inf in every number of every step, for exceptions, and for
non-converged steps left unreported (a run either converges at every step or ends with one
non-converged step that carries a message); it must also reach separation (the load falls
below ``stop_fraction`` of the peak before the last target). The spread of peak loads,
dissipated energies, iterations and run times over the seeds is the table. JSON goes to
results/realisations.json, the tables to README.md (unless --no-readme).

    .venv/bin/python benchmarks/stress/realisations.py --jobs 2        # seeds 0..49, both cores
    .venv/bin/python benchmarks/stress/realisations.py --seeds 0-4 --no-readme

Exit status 1 if any run has a NaN, an uncaught exception or an unreported non-convergence.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import common
import numpy as np
from common import fmt, md_table, shorten, stats

from latticefrac.fracture.options import SecantOptions
from latticefrac.params import resolve
from latticefrac.scenes import fracture as scenes

DEFAULT_RELAXATION = SecantOptions().relaxation


def parse_seeds(text: str) -> list[int]:
    out = []
    for part in text.split(","):
        if "-" in part:
            a, b = part.split("-")
            out += list(range(int(a), int(b) + 1))
        elif part:
            out.append(int(part))
    return out


def panel_overrides(a, seed) -> dict:
    return {
        "width": a.width,
        "height": a.height,
        "notch_depth": a.notch_depth,
        "notch_width": a.notch_width,
        "min_distance": a.min_distance,
        "seed": seed,
        "final_displacement": a.final_displacement,
        "steps": a.steps,
        "stop_fraction": a.stop_fraction,
        "solver": a.solver,
        "relaxation": a.relaxation,
    }


def run_seed(a, seed) -> dict:
    p = resolve(scenes.PanelParams, {k: str(v) for k, v in panel_overrides(a, seed).items()})
    t0 = time.perf_counter()
    generated = {}

    def build():
        problem = scenes.panel_problem(p)
        generated["seconds"] = time.perf_counter() - t0
        return problem

    options = {"teeth": a.teeth} if a.control == "events" else {}
    rec = common.attempt(build, solver=p.solver, keep_steps=True, control=a.control, **options)
    steps = rec.pop("_steps", [])
    rec["seed"] = seed
    rec["generate_seconds"] = generated.get("seconds")
    ligament = (p.width - 2 * p.notch_depth) * p.thickness
    rec["dissipated_over_gf_ligament"] = rec.get("dissipated_energy", np.nan) / (p.fracture_energy * ligament)
    if steps:
        rec["normal_dissipated"] = common.normal_dissipation(scenes.panel_problem(p), steps[-1])
        rec["normal_dissipated_over_gf_ligament"] = rec["normal_dissipated"] / (p.fracture_energy * ligament)
        rec["shear_dissipated"] = rec["dissipated_energy"] - rec["normal_dissipated"]
        its = np.array([s.iterations for s in steps])
        rec["worst_step"] = int(np.argmax(its))
        rec["worst_step_displacement"] = float(steps[rec["worst_step"]].imposed_displacement)
        rec["worst_step_load_over_peak"] = float(steps[rec["worst_step"]].load / rec["peak_load"])
        rec["iterations_in_top5_steps_share"] = float(np.sort(its)[-5:].sum() / max(its.sum(), 1))
        rec["steps_over_1000_iterations"] = int((its > 1000).sum())
        rec["rescued_steps"] = sum(bool(s.converged and "monotone" in s.message) for s in steps)
        rec["largest_load_drop_over_peak"] = float(
            max(0.0, -np.diff([0.0] + [s.load for s in steps]).max()) / rec["peak_load"]
        )
    # separation: the run stopped on the load criterion
    rec["separated"] = bool(rec["outcome"] == "ok" and rec["final_load_over_peak"] < p.stop_fraction)
    return rec


def _run_seed(args):
    a, seed = args
    return run_seed(a, seed)


def tables(result, command) -> str:
    runs = result["runs"]
    s = result["summary"]
    cfg = result["config"]
    out = [
        common.machine_line(result["machine"], result.get("load_average_after")),
        "",
        f"Regenerate: `{command}`",
        "",
        f"Panel {cfg['width']} x {cfg['height']} mm, notches {cfg['notch_depth']} x {cfg['notch_width']} mm, "
        f"min_distance {cfg['min_distance']} mm, up to {cfg['steps']} steps to {cfg['final_displacement']} mm, "
        f"stop below {cfg['stop_fraction']} of the peak, solver {cfg['solver']}; E_n 25000, E_s 20000 MPa, "
        f"f_n 1 MPa, G_f 0.003 N/mm, exponential law; control {cfg.get('control', 'displacement')}"
        + (f" ({cfg.get('teeth')} teeth)" if cfg.get("control") == "events" else "")
        + (f", relaxation {cfg.get('relaxation', 1.0)}" if cfg.get("control", "displacement") == "displacement" else "")
        + f". Wall time {result['wall_seconds']:.0f} s; over all runs {s['total_iterations']} secant iterations, "
        f"{s['total_factorisations']} factorisations, {s['with_rescued_steps']} runs with monotone-rescued steps "
        f"({sum(r.get('rescued_steps') or 0 for r in runs)} steps).",
        "",
        "### Health",
        "",
        md_table(
            [
                "runs",
                "ok",
                "stopped (reported)",
                "errors",
                "BUG",
                "with NaN/inf",
                "unreported non-convergence",
                "separated",
                "ElementSizeWarning",
                "lattice notes",
                "energy balance error > 5 %",
                "with a step > 1000 iterations",
            ],
            [
                [
                    s["runs"],
                    s["ok"],
                    s["stopped"],
                    s["errors"],
                    s["bugs"],
                    s["with_nan"],
                    s["unreported"],
                    s["separated"],
                    s["size_warnings"],
                    s["with_lattice_notes"],
                    s["energy_balance_over_5pct"],
                    s["with_step_over_1000_iterations"],
                ]
            ],
        ),
        "",
        "### Spread over the seeds",
        "",
        "CV = std / mean (std with ddof 1). D: StepResult.dissipated_energy of the last step (normal springs "
        "plus the run's shear estimate); normal D: the normal springs' part alone, from kappa. Ligament: width "
        "- 2 notch depths. Times: the sum of the steps' seconds"
        + (f", {result['config']['jobs']} runs at a time" if result["config"].get("jobs", 1) > 1 else "")
        + ".",
        "",
        md_table(
            ["quantity", "mean", "std", "min", "max", "CV"],
            [
                [name, st.get("mean"), st.get("std"), st.get("min"), st.get("max"), st.get("cv")]
                for name, st in s["spread"].items()
            ],
        ),
    ]
    problems = [
        r
        for r in runs
        if r["outcome"] != "ok"
        or not r["separated"]
        or abs(r.get("max_energy_balance_error", 0)) > 0.05
        or r.get("steps_over_1000_iterations")
    ]
    if problems:
        out += [
            "",
            "### Runs that did not simply converge and separate, or whose energy balance or iterations stand out",
            "",
            md_table(
                [
                    "seed",
                    "outcome",
                    "separated",
                    "steps",
                    "final load / peak",
                    "max energy bal. err.",
                    "D N mm",
                    "normal D N mm",
                    "iterations",
                    "steps > 1000 it.",
                    "worst step: it.",
                    "at u mm",
                    "load / peak there",
                    "share of iterations in the 5 worst steps",
                    "run s",
                    "message",
                ],
                [
                    [
                        r["seed"],
                        r["outcome"],
                        r["separated"],
                        r["steps"],
                        r.get("final_load_over_peak"),
                        r.get("max_energy_balance_error"),
                        r.get("dissipated_energy"),
                        r.get("normal_dissipated"),
                        r.get("total_iterations"),
                        r.get("steps_over_1000_iterations"),
                        r.get("max_iterations_per_step"),
                        r.get("worst_step_displacement"),
                        r.get("worst_step_load_over_peak"),
                        r.get("iterations_in_top5_steps_share"),
                        r.get("run_seconds"),
                        shorten(r["message"], 200),
                    ]
                    for r in problems
                ],
            ),
        ]
    out += [
        "",
        "<details><summary>Per seed</summary>",
        "",
        md_table(
            [
                "seed",
                "particles",
                "outcome",
                "steps",
                "peak load N",
                "u at peak mm",
                "final / peak",
                "D N mm",
                "normal D N mm",
                "normal D / (G_f lig.)",
                "iterations",
                "max it./step",
                "cut steps",
                "energy bal. err.",
                "max floor force N",
                "detached",
                "run s",
            ],
            [
                [
                    r["seed"],
                    r.get("particles"),
                    r["outcome"],
                    r["steps"],
                    r.get("peak_load"),
                    r.get("displacement_at_peak"),
                    r.get("final_load_over_peak"),
                    r.get("dissipated_energy"),
                    r.get("normal_dissipated"),
                    r.get("normal_dissipated_over_gf_ligament"),
                    r.get("total_iterations"),
                    r.get("max_iterations_per_step"),
                    r.get("cut_steps"),
                    r.get("max_energy_balance_error"),
                    r.get("max_floor_force"),
                    r.get("detached_particles"),
                    r.get("run_seconds"),
                ]
                for r in runs
            ],
        ),
        "",
        "</details>",
    ]
    return "\n".join(out)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", default="0-49")
    ap.add_argument("--width", type=float, default=50.0)
    ap.add_argument("--height", type=float, default=50.0)
    ap.add_argument("--notch-depth", type=float, default=5.0)
    ap.add_argument("--notch-width", type=float, default=2.0)
    ap.add_argument("--min-distance", type=float, default=2.5)
    ap.add_argument("--final-displacement", type=float, default=0.1)
    ap.add_argument("--steps", type=int, default=500)
    ap.add_argument("--stop-fraction", type=float, default=0.02)
    ap.add_argument("--solver", default="auto")
    ap.add_argument(
        "--relaxation",
        type=float,
        default=DEFAULT_RELAXATION,
        help="SecantOptions.relaxation of the runs (1: no relaxation)",
    )
    ap.add_argument("--control", default="displacement", help="displacement, dissipation or events")
    ap.add_argument("--teeth", type=int, default=100, help="control events: saw-tooth teeth per Gauss point")
    ap.add_argument("--jobs", type=int, default=1, help="runs at a time (separate processes, 1 Numba thread each)")
    ap.add_argument("--out", default="realisations.json")
    ap.add_argument("--no-readme", action="store_true")
    a = ap.parse_args()
    if a.control == "events" and a.relaxation != DEFAULT_RELAXATION:
        ap.error("--relaxation applies to the secant iteration, which --control events does not run")
    seeds = parse_seeds(a.seeds)
    info = common.machine()
    common.log(f"{len(seeds)} seeds; {common.machine_line(info)}")
    t0 = time.perf_counter()
    runs = []
    if a.jobs > 1:
        import concurrent.futures
        import multiprocessing

        os.environ["NUMBA_NUM_THREADS"] = "1"  # the workers inherit it
        pool = concurrent.futures.ProcessPoolExecutor(a.jobs, mp_context=multiprocessing.get_context("spawn"))
        results = pool.map(_run_seed, [(a, seed) for seed in seeds])
    else:
        results = (run_seed(a, seed) for seed in seeds)
    for rec in results:
        seed = rec["seed"]
        runs.append(rec)
        common.log(
            f"seed {seed:3d}: {rec['outcome']:7s} {rec.get('particles', 0)} particles, {rec['steps']} steps, "
            f"peak {fmt(rec.get('peak_load'))} N, dissipated {fmt(rec.get('dissipated_energy'))} N mm, "
            f"{rec.get('total_iterations', 0)} iterations, {fmt(rec['wall_seconds'], 3)} s"
            + (f"  [{shorten(rec['message'], 120)}]" if rec["message"] else "")
            + ("" if rec["separated"] else "  NOT SEPARATED")
        )
    wall = time.perf_counter() - t0
    after = common.load_average()
    spread_keys = [
        ("peak load (N)", "peak_load"),
        ("displacement at peak (mm)", "displacement_at_peak"),
        ("dissipated energy D (N mm)", "dissipated_energy"),
        ("normal D (N mm)", "normal_dissipated"),
        ("normal D / (G_f x ligament)", "normal_dissipated_over_gf_ligament"),
        ("shear D = D - normal D (N mm)", "shear_dissipated"),
        ("final load / peak", "final_load_over_peak"),
        ("steps", "steps"),
        ("secant iterations (run)", "total_iterations"),
        ("max iterations in a step", "max_iterations_per_step"),
        ("cut steps", "cut_steps"),
        ("max energy balance error", "max_energy_balance_error"),
        ("max floor force (N)", "max_floor_force"),
        ("particles", "particles"),
        ("run time (s)", "run_seconds"),
        ("generation time (s)", "generate_seconds"),
    ]
    summary = {
        "runs": len(runs),
        "ok": sum(r["outcome"] == "ok" for r in runs),
        "stopped": sum(r["outcome"] == "stopped" for r in runs),
        "errors": sum(r["outcome"] == "error" for r in runs),
        "bugs": sum(r["outcome"] == "BUG" for r in runs),
        "with_nan": sum(bool(r["nan_steps"]) for r in runs),
        "unreported": sum(bool(r["unreported_non_convergence"]) for r in runs),
        "separated": sum(r["separated"] for r in runs),
        "size_warnings": sum(r["element_size_warning"] for r in runs),
        "with_lattice_notes": sum(bool(r.get("lattice_notes")) for r in runs),
        "energy_balance_over_5pct": sum(abs(r.get("max_energy_balance_error", 0)) > 0.05 for r in runs),
        "with_step_over_1000_iterations": sum(bool(r.get("steps_over_1000_iterations")) for r in runs),
        "with_rescued_steps": sum(bool(r.get("rescued_steps")) for r in runs),
        "total_iterations": int(sum(r.get("total_iterations", 0) for r in runs)),
        "total_factorisations": int(sum(r.get("total_factorisations", 0) for r in runs)),
        "spread": {label: stats([r.get(key) for r in runs]) for label, key in spread_keys},
    }
    result = {
        "machine": info,
        "load_average_after": after,
        "config": vars(a),
        "wall_seconds": wall,
        "summary": summary,
        "runs": [common.public(r) for r in runs],
    }
    path = common.write_json(a.out, result)
    command = (
        ".venv/bin/python benchmarks/stress/realisations.py"
        + ("" if a.seeds == "0-49" else f" --seeds {a.seeds}")
        + (f" --jobs {a.jobs}" if a.jobs > 1 else "")
        + ("" if a.control == "displacement" else f" --control {a.control}")
        + (f" --teeth {a.teeth}" if a.control == "events" else "")
        + ("" if a.relaxation == DEFAULT_RELAXATION else f" --relaxation {a.relaxation:g}")
    )
    section = tables(result, command)
    print(section)
    if not a.no_readme:
        if a.control == "displacement" and a.relaxation == DEFAULT_RELAXATION:
            common.write_readme_section("realisations", "Random realisations (`realisations.py`)", section)
        elif a.control == "displacement":
            title = (
                f"Random realisations at relaxation {a.relaxation:g} (`realisations.py --relaxation {a.relaxation:g}`)"
            )
            common.write_readme_section(f"realisations-relaxation{a.relaxation:g}", title, section)
        else:
            title = f"Random realisations under control={a.control} (`realisations.py --control {a.control}`)"
            common.write_readme_section(f"realisations-{a.control}", title, section)
    common.log(f"wrote {path}")
    hard = summary["bugs"] + summary["with_nan"] + summary["unreported"]
    if hard:
        common.log(
            f"FAILED: {summary['bugs']} BUG outcomes, {summary['with_nan']} runs with NaN, "
            f"{summary['unreported']} with unreported non-convergence"
        )
    sys.exit(1 if hard else 0)


if __name__ == "__main__":
    main()
