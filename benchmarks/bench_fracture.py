"""What each reuse buys in a fracture run: the double-edge-notched scene run side by side with
every reuse on (the default) and with one switched off at a time.

    .venv/bin/python benchmarks/bench_fracture.py [--set key=value ...] [--out benchmarks/results/fracture.json]

Reuses: the sparsity pattern (always; built once per run), the fill-reducing analysis of
CHOLMOD (``reuse_analysis``), the last Cholesky factor as CG preconditioner
(``reuse_factor``), refilling only the elements whose moduli changed (``partial_assembly``),
the AMG hierarchy (``reuse_hierarchy``) and the last solution as initial guess (``warm_start``).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path


from latticefrac import fracture
from latticefrac.params import parse_assignments, resolve
from latticefrac.scenes import fracture as scenes

VARIANTS = [
    ("cholmod, refactorise (default below 1M unknowns)", "cholmod", {}),
    ("cholmod, reuse factor as CG preconditioner", "cholmod", {"reuse_factor": True}),
    ("cholmod, no analysis reuse, refactorise", "cholmod", {"reuse_factor": False, "reuse_analysis": False}),
    ("cholmod, full reassembly", "cholmod", {"partial_assembly": False}),
    ("amg-cg, warm start", "amg", {}),
    ("amg-cg, hierarchy reused", "amg", {"reuse_hierarchy": True}),
    ("amg-cg, cold start", "amg", {"warm_start": False}),
]


def measure(problem, solver, options):
    options = dict(options)
    partial = options.pop("partial_assembly", True)
    t0 = time.perf_counter()
    steps = list(fracture.run(problem, solver=solver, partial_assembly=partial, **options))
    wall = time.perf_counter() - t0
    stats = steps[-1].solver
    return {
        "wall_seconds": wall, "steps": len(steps), "iterations": int(sum(s.iterations for s in steps)),
        "factorisations": int(stats["factorisations"]), "solver_iterations": int(stats["iterations"]),
        "factor_seconds": stats["factor_seconds"], "solve_seconds": stats["solve_seconds"],
        "peak_load": float(max(s.load for s in steps)), "dissipated_energy": steps[-1].dissipated_energy,
        "all_converged": all(s.converged for s in steps),
    }


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--set", action="append", help="scene parameter overrides")
    parser.add_argument("--out", default="benchmarks/results/fracture.json")
    args = parser.parse_args()
    overrides = {"steps": "60", "final_displacement": "0.006"}
    overrides.update(parse_assignments(args.set))
    params = resolve(scenes.PanelParams, overrides)
    problem = scenes.panel_problem(params)
    warm = resolve(scenes.PanelParams, {"width": "10", "height": "10", "notch_depth": "2", "min_distance": "2",
                                        "steps": "3", "final_displacement": "0.002"})
    for solver in ("cholmod", "amg"):
        list(fracture.run(scenes.panel_problem(warm), solver=solver))
    rows = []
    for name, solver, options in VARIANTS:
        row = {"variant": name, **measure(problem, solver, options)}
        rows.append(row)
        print(f"{name:<42} {row['wall_seconds']:7.2f} s  iterations {row['iterations']:5d}  "
              f"factorisations {row['factorisations']:5d}  peak {row['peak_load']:.6g} N", flush=True)
    base = rows[0]["wall_seconds"]
    print()
    print(f"Double-edge-notched, {problem.lattice.n_nodes} particles, {params.steps} steps to "
          f"{params.final_displacement} mm; load average {os.getloadavg()[0]:.2f}; {platform.node()}")
    print("| variant | wall s | x default | secant iterations | factorisations | solver (CG) iterations | factor s | solve s | peak load N |")
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['variant']} | {r['wall_seconds']:.2f} | {r['wall_seconds'] / base:.2f} | {r['iterations']} | "
              f"{r['factorisations']} | {r['solver_iterations']} | {r['factor_seconds']:.2f} | "
              f"{r['solve_seconds']:.2f} | {r['peak_load']:.6g} |")
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps({"parameters": overrides, "particles": problem.lattice.n_nodes,
                                          "load_average": os.getloadavg(), "rows": rows}, indent=2))


if __name__ == "__main__":
    main()
