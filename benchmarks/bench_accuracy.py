"""Accuracy against cost: the elastic beam study (Fig. 13) and the fracture numerics.

    .venv/bin/python benchmarks/bench_accuracy.py [--part elastic,fracture] [--divisions 4,8,16,32,64]
        [--steps 25,50,100,200,400] [--tolerances 1e-2,1e-3,1e-4,1e-5] [--solvers cholmod,amg]
        [--scenes tension,panel] [--amg-grid cross|full] [--out benchmarks/results/accuracy.json] [--no-readme]

Elastic: the 1:5 cantilever of Figs. 12-13 (``scenes.elastic.beam_case``), square and
triangular arrangements, 1, 2 and 3 Gauss points, error R_disp (eq. 20, against Timoshenko with
E and nu identified on each model) against DOF and against the wall time of ``beam_case`` (the
beam solve plus the identification solve the reference needs; min of up to 3 calls after a JIT
warm-up). A model whose solve fails (1 Gauss point on a square mesh: zero-energy modes) is
reported as failed.

Fracture: the tension bar (Figs. 14-15, analytic curve) and a small double-edge-notched Voronoi
panel; peak load, dissipated energy at the last step and the load curve against a converged
reference (4 x the finest step count, residual_tolerance 1e-6, CHOLMOD), as functions of the
step count, the secant residual_tolerance and the solver. CHOLMOD runs the full steps x
tolerance grid; AMG the cross through (100 steps, 1e-3) unless --amg-grid full. BLAS runs on
one thread throughout.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
import warnings
from pathlib import Path

import numpy as np
from _common import RESULTS, load_average, log, machine, machine_line, write_readme_section

PANEL = {"width": "50", "height": "50", "notch_depth": "5", "min_distance": "2.5", "final_displacement": "0.012"}
THRESHOLDS = (1.0, 5.0, 10.0)


# ------------------------------------------------------------------------------ elastic
def beam_one(params, arrangement, divisions, max_repeat=3):
    from latticefrac.errors import LatticeFracError
    from latticefrac.scenes.elastic import timoshenko_cantilever_tip

    times, out = [], None
    for _r in range(max_repeat):
        t0 = time.perf_counter()
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                lattice, tip, constants, result = beam_case(params, arrangement, divisions)
        except (LatticeFracError, np.linalg.LinAlgError, ArithmeticError) as exc:
            return {"failed": f"{type(exc).__name__}: {exc}", "seconds": time.perf_counter() - t0}
        times.append(time.perf_counter() - t0)
        if out is None:
            length = 5.0 * params.depth
            ref = timoshenko_cantilever_tip(
                params.load, length, params.depth, lattice.thickness, constants.youngs_modulus, constants.poissons_ratio
            )
            out = {
                "particles": lattice.n_nodes,
                "dofs": lattice.n_dofs,
                "tip": tip,
                "timoshenko": ref,
                "youngs_modulus": constants.youngs_modulus,
                "poissons_ratio": constants.poissons_ratio,
                "r_disp_percent": abs(ref - tip) / abs(ref) * 100.0,
                "solver": result.solver["name"],
                "factor_seconds": result.solver.get("factor_seconds", 0.0),
            }
            flag_degenerate(out, params.normal_modulus)
        if sum(times) > 2.0:
            break
    out["seconds"] = min(times)
    out["runs"] = times
    return out


def flag_degenerate(r, normal_modulus=1.0):
    """Mark a model whose solve 'succeeded' on a singular matrix: CHOLMOD does not always
    detect the zero pivot of a zero-energy mode, and the mode then carries the load."""
    if "failed" in r:
        return r
    if not np.isfinite(r["r_disp_percent"]) or not np.isfinite(r["tip"]):
        r["failed"] = "non-finite deflection"
    elif r["youngs_modulus"] < 1e-6 * normal_modulus:
        r["failed"] = (
            f"zero-energy mode: the identification solve returns E = {r['youngs_modulus']:.2g} MPa "
            f"(no error raised), R_disp {r['r_disp_percent']:.3g} %"
        )
    return r


def beam_case(*a):
    from latticefrac.scenes.elastic import beam_case as bc

    return bc(*a)


def run_elastic(divisions, out):
    from latticefrac.params import resolve
    from latticefrac.scenes.elastic import BeamParams

    # warm the JIT (and the solver import) on a tiny model of every Gauss order
    for g in (1, 2, 3):
        p = resolve(BeamParams, {"gauss_points": str(g)})
        for arr in ("square", "triangular"):
            beam_one(p, arr, 2, max_repeat=1)
    rows = []
    for arrangement in ("square", "triangular"):
        for g in (1, 2, 3):
            p = resolve(BeamParams, {"gauss_points": str(g)})
            for d in divisions:
                r = beam_one(p, arrangement, d)
                r.update(arrangement=arrangement, gauss_points=g, depth_divisions=d, loadavg=load_average())
                rows.append(r)
                log(
                    f"beam {arrangement} g{g} D/{d}: "
                    + (
                        r["failed"]
                        if "failed" in r
                        else f"{r['dofs']} dofs, R_disp {r['r_disp_percent']:.3g} %, {r['seconds']:.3g} s"
                    )
                )
                out["elastic"] = rows
                save(out)
                if "failed" in r and "dofs" not in r:
                    break  # the solve raised: a finer mesh has the same zero-energy modes
    return rows


def elastic_thresholds(rows):
    out = {}
    for arrangement in ("square", "triangular"):
        for g in (1, 2, 3):
            ok = [r for r in rows if r["arrangement"] == arrangement and r["gauss_points"] == g and "failed" not in r]
            out[f"{arrangement}/{g}"] = {
                str(t): min(
                    ((r["seconds"], r["depth_divisions"], r["dofs"]) for r in ok if r["r_disp_percent"] <= t),
                    default=None,
                )
                for t in THRESHOLDS
            }
    return out


def pareto(points):
    """Indices of the points (cost, error) not dominated by another (lower or equal in both)."""
    order = sorted(range(len(points)), key=lambda i: (points[i][0], points[i][1]))
    front, best = [], np.inf
    for i in order:
        if points[i][1] < best:
            front.append(i)
            best = points[i][1]
    return front


def plot_elastic(rows, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5))
    styles = {"square": "s", "triangular": "^"}
    colors = {1: "C0", 2: "C1", 3: "C2"}
    ok = [r for r in rows if "failed" not in r]
    for arrangement in ("square", "triangular"):
        for g in (1, 2, 3):
            sel = [r for r in ok if r["arrangement"] == arrangement and r["gauss_points"] == g]
            if not sel:
                continue
            kw = dict(
                marker=styles[arrangement],
                color=colors[g],
                ls="-" if arrangement == "square" else "--",
                label=f"{arrangement}, {g} GP",
            )
            axes[0].loglog([r["dofs"] for r in sel], [r["r_disp_percent"] for r in sel], **kw)
            axes[1].loglog([r["seconds"] for r in sel], [r["r_disp_percent"] for r in sel], **kw)
    front = pareto([(r["seconds"], r["r_disp_percent"]) for r in ok])
    fr = sorted((ok[i] for i in front), key=lambda r: r["seconds"])
    axes[1].step(
        [r["seconds"] for r in fr],
        [r["r_disp_percent"] for r in fr],
        where="post",
        color="k",
        lw=2,
        alpha=0.4,
        label="Pareto front",
    )
    for ax, xl in ((axes[0], "DOF"), (axes[1], "wall time of beam_case, s")):
        ax.set_xlabel(xl)
        ax.set_ylabel("R_disp, %")
        for t in THRESHOLDS:
            ax.axhline(t, color="0.7", lw=0.8, ls=":")
        ax.grid(True, which="both", alpha=0.3)
    axes[1].legend(fontsize=7)
    axes[0].set_title("Cantilever 5D x D: error against DOF")
    axes[1].set_title("error against wall time")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


# ------------------------------------------------------------------------------ fracture
def scene_problem(name):
    from latticefrac.params import resolve
    from latticefrac.scenes import fracture as sf

    if name == "tension":
        p = resolve(sf.TensionParams, {})
        problem, ny, weak = sf.tension_problem(p)
        return p, problem, {"ny": ny, "weak": weak}
    p = resolve(sf.PanelParams, PANEL)
    return p, sf.panel_problem(p), {}


def fracture_run(problem, final, steps, tol, solver):
    from latticefrac import fracture

    prob = dataclasses.replace(
        problem,
        options=dataclasses.replace(problem.options, residual_tolerance=tol),
        targets=fracture.uniform_targets(final, steps),
    )
    t0 = time.perf_counter()
    res = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for s in fracture.run(prob, solver=solver):
            res.append(s)
    wall = time.perf_counter() - t0
    loads = np.array([s.load for s in res])
    disp = np.array([s.imposed_displacement for s in res])
    return {
        "steps": steps,
        "residual_tolerance": tol,
        "solver": solver,
        "seconds": wall,
        "converged": all(s.converged for s in res),
        "completed_steps": len(res),
        "iterations": int(sum(s.iterations for s in res)),
        "factorisations": int(sum(s.factorisations for s in res)),
        "peak_load": float(loads.max()),
        "displacement_at_peak": float(disp[loads.argmax()]),
        "dissipated_energy": float(res[-1].dissipated_energy),
        "final_displacement": float(disp[-1]),
        "curve": {"u": disp.tolist(), "load": loads.tolist()},
        "loadavg": load_average(),
    }


def compare(run, ref):
    out = {
        "peak_error_percent": abs(run["peak_load"] - ref["peak_load"]) / ref["peak_load"] * 100,
        "energy_error_percent": abs(run["dissipated_energy"] - ref["dissipated_energy"])
        / ref["dissipated_energy"]
        * 100,
    }
    u, f = np.array(run["curve"]["u"]), np.array(run["curve"]["load"])
    fr = np.interp(u, ref["curve"]["u"], ref["curve"]["load"])
    out["curve_error_percent"] = float(np.abs(f - fr).max() / ref["peak_load"] * 100)
    return out


def tension_exact(p, ny, weak, problem):
    """The analytic peak load, and the dissipation of the weak layer at the final displacement."""
    from latticefrac.scenes.fracture import tension_analytic

    u = np.linspace(0, p.final_displacement, 20001)[1:]
    imposed, along = tension_analytic(p, ny, np.linspace(0.0, p.final_displacement, 200001))
    if np.any(np.diff(imposed) < 0):
        raise ValueError("the bar snaps back: its load is not a function of the imposed displacement")
    load = np.interp(u, imposed, along)
    law = problem.law
    f = p.tensile_strength * p.weak_factor
    length = p.height / ny
    w0 = f * length / p.normal_modulus
    section = (p.width + p.width / max(1, int(round(p.width / p.spacing)))) * p.thickness  # extended facets
    sigma = load[-1] / section
    w = p.final_displacement - (ny - 1) * sigma * length / p.normal_modulus
    facets = problem.lattice.facets[weak]
    area = float(np.linalg.norm(facets[:, 1] - facets[:, 0], axis=1).sum() * p.thickness)
    return {
        "peak_load": float(load.max()),
        "dissipated_energy": float(law.dissipated(np.array(w), w0, f)) * area,
        "final_opening": float(w),
        "curve": {"u": u.tolist(), "load": load.tolist()},
    }


def run_fracture(scenes, steps_list, tols, solvers, amg_grid, out):
    # warm-up: JIT and both solvers on a short run
    _, prob, _ = scene_problem("tension")
    for solver in solvers:
        fracture_run(prob, 0.02, 5, 1e-3, solver)
    out.setdefault("fracture", {})
    for name in scenes:
        p, problem, extra = scene_problem(name)
        final = p.final_displacement
        entry = {
            "particles": problem.lattice.n_nodes,
            "elements": problem.lattice.n_elements,
            "dofs": problem.lattice.n_dofs,
            "final_displacement": final,
            "runs": [],
        }
        out["fracture"][name] = entry
        ref_steps = 4 * max(steps_list)
        log(f"{name}: reference {ref_steps} steps, tol 1e-6 ({problem.lattice.n_nodes} particles)")
        ref = fracture_run(problem, final, ref_steps, 1e-6, "cholmod")
        entry["reference"] = ref
        log(f"  reference: {ref['seconds']:.3g} s, peak {ref['peak_load']:.6g}, energy {ref['dissipated_energy']:.6g}")
        check = fracture_run(problem, final, ref_steps // 2, 1e-6, "cholmod")
        entry["reference_check"] = check | compare(check, ref)
        log(
            f"  half-step reference: peak err {entry['reference_check']['peak_error_percent']:.2g} %, "
            f"energy err {entry['reference_check']['energy_error_percent']:.2g} %"
        )
        if name == "tension":
            exact = tension_exact(p, extra["ny"], extra["weak"], problem)
            entry["analytic"] = {k: v for k, v in exact.items() if k != "curve"}
            entry["reference_vs_analytic"] = compare(ref, exact)
        grid = []
        for solver in solvers:
            for n in steps_list:
                for tol in tols:
                    if solver == "amg" and amg_grid == "cross" and not (n == 100 or tol == 1e-3):
                        continue
                    grid.append((solver, n, tol))
        for solver, n, tol in grid:
            r = fracture_run(problem, final, n, tol, solver)
            r |= compare(r, ref)
            if name == "tension":
                r["vs_analytic"] = compare(r, exact)
            del r["curve"]
            entry["runs"].append(r)
            log(
                f"  {solver} {n} steps tol {tol:g}: {r['seconds']:.3g} s, {r['iterations']} its, peak err "
                f"{r['peak_error_percent']:.3g} %, energy err {r['energy_error_percent']:.3g} %"
                + ("" if r["converged"] else " NOT CONVERGED")
            )
            save(out)
        del ref["curve"], check["curve"], entry["reference_check"]["curve"]
        save(out)
    return out["fracture"]


def plot_fracture(fr, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(fr)
    from matplotlib.ticker import NullFormatter

    fig, axes = plt.subplots(len(names), 3, figsize=(15, 4.2 * len(names)), squeeze=False)
    tol_colors = {1e-2: "C3", 1e-3: "C1", 1e-4: "C2", 1e-5: "C0"}
    for row, name in enumerate(names):
        runs = fr[name]["runs"]
        for col, (key, label) in enumerate(
            (
                ("peak_error_percent", "peak load error, %"),
                ("energy_error_percent", "dissipated energy error, %"),
                ("curve_error_percent", "load curve error, % of peak"),
            )
        ):
            ax = axes[row, col]
            floor = 1e-5
            for r in runs:
                ax.scatter(
                    r["seconds"],
                    max(r[key], floor),
                    s=12 + 0.25 * r["steps"],
                    c=tol_colors.get(r["residual_tolerance"], "k"),
                    marker="o" if r["solver"] == "cholmod" else "x",
                    alpha=0.8,
                )
            pts = [(r["seconds"], max(r[key], floor)) for r in runs]
            front = sorted(pts[i] for i in pareto(pts))
            ax.step([a for a, _ in front], [b for _, b in front], where="post", color="k", lw=2, alpha=0.35)
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.set_xlabel("wall time, s")
            ax.set_ylabel(label + f" (below {floor:g}: drawn at {floor:g})")
            ax.xaxis.set_minor_formatter(NullFormatter())
            ax.set_title(f"{name} ({fr[name]['particles']} particles)")
            ax.grid(True, which="both", alpha=0.3)
        handles = [plt.Line2D([], [], ls="", marker="o", color=c, label=f"tol {t:g}") for t, c in tol_colors.items()]
        handles += [
            plt.Line2D([], [], ls="", marker="o", color="0.4", label="cholmod"),
            plt.Line2D([], [], ls="", marker="x", color="0.4", label="amg"),
            plt.Line2D([], [], color="k", alpha=0.35, lw=2, label="Pareto front"),
        ]
        axes[row, 2].legend(handles=handles, fontsize=7, title="marker size ~ steps", title_fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


# ------------------------------------------------------------------------------ report
def fmt_s(x):
    if x is None:
        return "-"
    return f"{x * 1e3:.3g} ms" if x < 0.1 else f"{x:.3g} s"


def fmt_e(x):
    return f"{x:.2g}" if x < 0.01 else f"{x:.3g}"


def tables(out, command=None):
    lines = [
        machine_line(out["machine"], with_load=False) + " BLAS on one thread. The machine "
        "was shared with other benchmark jobs (load averages below, on 2 cores), so wall times carry noise "
        "of up to 2x or more; the errors are deterministic.",
        "",
    ]
    for part in ("elastic", "fracture"):
        r = out.get("parts", {}).get(part)
        if r:
            lines.append(
                f"- {part}: `{r['command']}` ({r['date']}, {r['wall_seconds']:.0f} s; load average "
                f"{r['loadavg_before']} before, {r['loadavg_after']} after)"
            )
    lines.append("")
    if "elastic" in out:
        rows = out["elastic"]
        lines += [
            "### Elastic: cantilever (Fig. 13), R_disp against DOF and wall time",
            "",
            "Wall time: `beam_case` (lattice, E/nu identification solve, beam solve; CHOLMOD), min of up "
            "to 3 calls after a JIT warm-up. Plot: `results/accuracy_beam.png`.",
            "",
            "| arrangement | GP | D/h | particles | DOF | R_disp % | wall | load avg (1 min) |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for r in rows:
            if "failed" in r:
                lines.append(
                    f"| {r['arrangement']} | {r['gauss_points']} | {r['depth_divisions']} | "
                    f"{r.get('particles', '-')} | {r.get('dofs', '-')} | fails: {r['failed'][:140]} | "
                    f"{fmt_s(r['seconds'])} | {r['loadavg'][0]} |"
                )
            else:
                lines.append(
                    f"| {r['arrangement']} | {r['gauss_points']} | {r['depth_divisions']} | {r['particles']} "
                    f"| {r['dofs']} | {fmt_e(r['r_disp_percent'])} | {fmt_s(r['seconds'])} | {r['loadavg'][0]} |"
                )
        th = elastic_thresholds(rows)
        lines += [
            "",
            'Smallest wall time reaching an error ("-": not reached by the meshes run, or the solve fails):',
            "",
            "| arrangement / GP | <= 10 % | <= 5 % | <= 1 % |",
            "|---|---|---|---|",
        ]
        for key, d in th.items():
            cell = lambda c: "-" if c is None else f"{fmt_s(c[0])} (D/{c[1]}, {c[2]} DOF)"  # noqa: E731
            lines.append(f"| {key} | {cell(d['10.0'])} | {cell(d['5.0'])} | {cell(d['1.0'])} |")
        lines.append("")
    if "fracture" in out:
        for name, e in out["fracture"].items():
            ref = e["reference"]
            chk = e.get("reference_check", {})
            lines += [
                f"### Fracture: {name} ({e['particles']} particles, {e['dofs']} DOF, to {e['final_displacement']} mm)",
                "",
                f"Reference: {ref['steps']} steps, residual_tolerance 1e-6, CHOLMOD: peak load "
                f"{ref['peak_load']:.6g} N, dissipated energy {ref['dissipated_energy']:.6g} N mm, "
                f"{ref['iterations']} iterations, {fmt_s(ref['seconds'])}. Half its steps "
                f"({chk.get('steps')}) differ from it by {fmt_e(chk.get('peak_error_percent', 0))} % (peak), "
                f"{fmt_e(chk.get('energy_error_percent', 0))} % (energy), "
                f"{fmt_e(chk.get('curve_error_percent', 0))} % (curve).",
            ]
            if "analytic" in e:
                a, rv = e["analytic"], e["reference_vs_analytic"]
                lines.append(
                    f"Analytic (one cracking layer, `tension_analytic`): peak {a['peak_load']:.6g} N (at "
                    f"onset), dissipation of the weak layer at the last step {a['dissipated_energy']:.6g} N mm. "
                    f"The reference follows the analytic curve at its own steps to "
                    f"{fmt_e(rv['curve_error_percent'])} % of the peak and dissipates the same energy to "
                    f"{fmt_e(rv['energy_error_percent'])} %; its peak is {fmt_e(rv['peak_error_percent'])} % "
                    f"below the analytic one only because the load drops steeply right after onset and "
                    f"the exact onset displacement falls between steps. The peak error of uniform steps "
                    f"is a sampling error: it depends on where the step grid falls, not on the solution."
                )
            an = "analytic" in e
            lines += [
                "",
                "Errors against the reference (curve: max |F - F_ref| over the steps / peak"
                + ("; analytic curve: the same against `tension_analytic` at the run's steps" if an else "")
                + "). Iterations: secant iterations of the whole run (a cost measure free of the machine's noise).",
                "",
                "| solver | steps | tol | peak err % | energy err % | curve err % |"
                + (" analytic curve err % |" if an else "")
                + " iterations | wall | converged | load avg |",
                "|---|---|---|---|---|---|" + ("---|" if an else "") + "---|---|---|---|",
            ]
            for r in e["runs"]:
                lines.append(
                    f"| {r['solver']} | {r['steps']} | {r['residual_tolerance']:g} | "
                    f"{fmt_e(r['peak_error_percent'])} | {fmt_e(r['energy_error_percent'])} | "
                    f"{fmt_e(r['curve_error_percent'])} | "
                    + (f"{fmt_e(r['vs_analytic']['curve_error_percent'])} | " if an else "")
                    + f"{r['iterations']} | {fmt_s(r['seconds'])} | "
                    f"{'yes' if r['converged'] else 'NO'} | {r['loadavg'][0]} |"
                )
            lines.append("")
        lines.append("Pareto plot (error against wall time): `results/accuracy_fracture.png`.")
        lines.append("")
    if out.get("conclusions"):
        lines += ["### What the data support", "", out["conclusions"], ""]
    return "\n".join(lines)


SECTION_HEAD = "## Accuracy against cost (`bench_accuracy.py`)"
SECTION_INTRO = "Error against wall time: the elastic cantilever of Figs. 12-13 (R_disp against DOF and time, square and triangular, 1-3 Gauss points) and the fracture numerics (step count, secant `residual_tolerance`, CHOLMOD against AMG) on the tension bar and a small double-edge-notched panel, against a converged reference. Plots: `results/accuracy_beam.png`, `results/accuracy_fracture.png`; data: `results/accuracy.json`."


def write_readme(section):
    """Replace this script's marked block of README.md (other scripts own the other sections)."""
    write_readme_section("bench_accuracy", f"{SECTION_HEAD}\n\n{SECTION_INTRO}\n\n{section}")


OUT = {"path": None}


def save(out):
    if OUT["path"]:
        Path(OUT["path"]).write_text(json.dumps(out, indent=1, default=float))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--part", default="elastic,fracture")
    ap.add_argument("--divisions", default="4,8,16,32,64")
    ap.add_argument("--steps", default="25,50,100,200,400")
    ap.add_argument("--tolerances", default="1e-2,1e-3,1e-4,1e-5")
    ap.add_argument("--solvers", default="cholmod,amg")
    ap.add_argument("--scenes", default="tension,panel")
    ap.add_argument("--amg-grid", default="cross", choices=("cross", "full"))
    ap.add_argument("--out", default=str(RESULTS / "accuracy.json"))
    ap.add_argument("--no-readme", action="store_true")
    ap.add_argument("--merge", action="store_true", help="keep the other part's results already in --out")
    ap.add_argument("--report-only", action="store_true", help="rewrite the README section from --out")
    ap.add_argument("--conclusions", default="", help="a file whose text goes under 'What the data support'")
    a = ap.parse_args()
    RESULTS.mkdir(exist_ok=True)
    command = (
        ".venv/bin/python benchmarks/bench_accuracy.py"
        + "".join(
            f" --{k.replace('_', '-')} {getattr(a, k)}"
            for k in ("part", "divisions", "steps", "tolerances", "solvers", "scenes", "amg_grid")
            if getattr(a, k) != ap.get_default(k)
        )
        + (" --merge" if a.merge else "")
    )
    if a.report_only:
        out = json.loads(Path(a.out).read_text())
        for r in out.get("elastic", []):
            flag_degenerate(r)
        if "elastic" in out:
            plot_elastic(out["elastic"], RESULTS / "accuracy_beam.png")
        if "fracture" in out:
            plot_fracture(out["fracture"], RESULTS / "accuracy_fracture.png")
    else:
        OUT["path"] = a.out
        out = json.loads(Path(a.out).read_text()) if (a.merge and Path(a.out).exists()) else {}
        out["machine"] = machine()
        out.setdefault("parts", {})
        from threadpoolctl import threadpool_limits

        # one BLAS thread throughout: CHOLMOD uses one below 200k unknowns anyway, and PyAMG's
        # dense coarse solve (pinv) with spinning BLAS threads was 10x slower on this shared machine
        threadpool_limits(limits=1, user_api="blas")
        for part in a.part.split(","):
            t0, before, date = time.perf_counter(), load_average(), time.strftime("%Y-%m-%d %H:%M")
            if part == "elastic":
                rows = run_elastic([int(x) for x in a.divisions.split(",")], out)
                plot_elastic(rows, RESULTS / "accuracy_beam.png")
            elif part == "fracture":
                out["fracture"] = {}
                fr = run_fracture(
                    a.scenes.split(","),
                    [int(x) for x in a.steps.split(",")],
                    [float(x) for x in a.tolerances.split(",")],
                    a.solvers.split(","),
                    a.amg_grid,
                    out,
                )
                plot_fracture(fr, RESULTS / "accuracy_fracture.png")
            out["parts"][part] = {
                "command": command,
                "date": date,
                "loadavg_before": before,
                "loadavg_after": load_average(),
                "wall_seconds": time.perf_counter() - t0,
            }
            save(out)
    if a.conclusions:
        out["conclusions"] = Path(a.conclusions).read_text().strip()
        Path(a.out).write_text(json.dumps(out, indent=1, default=float))
    section = tables(out, command)
    print(section)
    if not a.no_readme:
        write_readme(section)


if __name__ == "__main__":
    main()
