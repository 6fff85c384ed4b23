"""Path following (issue 13's targets): each control mode of ``--set control=`` side by side in one
run, on the scenes whose paths snap back or fall steeply.

(1) The snap-back bar: ``tension-fracture`` 4 x 40 mm, spacing 2 mm, G_f 0.0006 N/mm (l_ch = G_f
E_n / f_n^2 = 15 mm), 40 steps, residual_tolerance 1e-5, under dissipation, cmod (the weak layer's
``crack_opening`` gauge to 0.004 mm) and events (200 teeth), against the analytic one-layer curve:
the load and displacement errors at each step's weak-layer opening (secant controls), and for
events the largest distance of a point from the analytic curve in (displacement / displacement at
the peak, load / peak) (the saw-tooth's points lie up to its ripple above the law).

(2) The double-edge-notched panel with the paper's parameters (100 x 100 mm, 200 steps to 0.02 mm)
at min_distance 2 and 1.5 mm under displacement, dissipation and events (100 teeth): steps,
secant iterations, factorisations, peak, the largest energy balance error over the steps, the
largest one-step load drop, whether the load-point displacement goes back after the peak, and the
dissipated energy D where the load-point displacement first reaches common displacements
(``dissipated_at``; W - P lambda / 2 from the curve, trapezoidal external work minus the secant
stored energy, goes to the JSON too).

(3) The 100 mm direct-tension run of the OOFEM comparison under displacement and dissipation.

JIT warm-up runs first and is reported apart. Timings: wall seconds of each run in this process,
with the load average before and after (``uptime``).

    .venv/bin/python benchmarks/bench_control.py [--skip-events] [--spacings 2,1.5] [--panel-teeth 100[,300]]
        [--json control.json] [--no-readme]
"""

from __future__ import annotations

import argparse
import time
from typing import Any

import numpy as np
from _common import RESULTS, load_average, log, machine, machine_line, write_json, write_readme_section

from latticefrac.params import resolve
from latticefrac.scenes import get

BAR = {"width": 4.0, "height": 40.0, "spacing": 2.0, "fracture_energy": 0.0006, "steps": 40, "residual_tolerance": 1e-5}
BAR_CONTROLS = {
    "dissipation": {"final_displacement": 0.02},
    "cmod": {"cmod_final": 0.004, "final_displacement": 0.02},
    "events": {"teeth": 200, "final_displacement": 0.02},
}
PANEL_TEETH = 100  # the scene's default
ENERGY_AT = (0.005, 0.006, 0.008, 0.01, 0.015, 0.019)


def run_scene(name: str, overrides: dict[str, Any]) -> tuple[dict[str, Any], float]:
    """The JSON summary of one scene run, and its wall seconds."""
    scene = get(name)
    t0 = time.perf_counter()
    summary = scene.run(resolve(scene.params, overrides)).summary
    return summary, time.perf_counter() - t0


def dissipated_at(displacement: Any, dissipated: Any, x: float) -> float:
    """The dissipated energy D (N mm) where the load-point displacement first reaches ``x`` (mm)
    along the path, interpolated linearly between the point before and the first at or beyond
    ``x`` (the path starts at (0, 0)); nan if it never does. A path that goes back (snap-back,
    or the events' saw-tooth, whose displacement moves back and forth from event to event) is
    taken where it first gets there, which np.interp over a non-monotone displacement is not."""
    d = np.concatenate([[0.0], np.asarray(displacement, dtype=float)])
    energy = np.concatenate([[0.0], np.asarray(dissipated, dtype=float)])
    reached = np.flatnonzero(d >= x)
    if len(reached) == 0:
        return float("nan")
    j = int(reached[0])
    if j == 0 or d[j] == d[j - 1]:
        return float(energy[j])
    return float(energy[j - 1] + (energy[j] - energy[j - 1]) * (x - d[j - 1]) / (d[j] - d[j - 1]))


def curve_numbers(s: dict[str, Any]) -> dict[str, Any]:
    """Counts and path figures of a summary's curve."""
    load, d = np.array(s["curve"]["load"]), np.array(s["curve"]["displacement"])
    top = int(np.argmax(load))
    lam, force = np.concatenate([[0.0], d]), np.concatenate([[0.0], load])
    work = np.concatenate([[0.0], np.cumsum(0.5 * (force[1:] + force[:-1]) * np.diff(lam))])
    dissipated = work - 0.5 * force * lam
    return {
        "steps": s["steps"],
        "all_converged": s["all_converged"],
        "iterations": s["total_iterations"],
        "factorisations": s["total_factorisations"],
        "peak_load": s["peak_load"],
        "displacement_at_peak": s["displacement_at_peak"],
        "max_energy_balance_error": s["max_energy_balance_error"],
        "largest_step_drop_over_peak": float(max(0.0, -np.diff(load).min(initial=0.0)) / load.max()),
        "goes_back_after_peak": float(d[top] - d[top:].min()),
        "final_load_over_peak": float(load[-1] / load.max()),
        "curve_dissipated": {str(x): float(np.interp(x, lam, dissipated)) for x in ENERGY_AT if lam[-1] >= x},
        "dissipated_at": {str(x): dissipated_at(d, s["curve"]["dissipated_energy"], x) for x in ENERGY_AT},
        "reported_dissipated_energy": s["dissipated_energy"],
        "warnings": s["warnings"],
    }


def bar_errors(s: dict[str, Any], control: str) -> dict[str, float]:
    """The bar's curve against the analytic one (relative to the analytic peak and its displacement)."""
    if control != "events":
        return {
            "load_error": s["max_load_error_vs_analytic"],
            "displacement_error": s["max_displacement_error_vs_analytic"],
        }
    from latticefrac.scenes.fracture import TensionParams, tension_analytic

    p = resolve(TensionParams, {**BAR, "control": "events", **BAR_CONTROLS["events"]})
    ny = round(p.height / p.spacing)
    w0 = p.tensile_strength * p.weak_factor * (p.height / ny) / p.normal_modulus
    ad, aload = tension_analytic(p, ny, w0 * np.geomspace(1e-3, 2000.0, 60000))
    d, load = np.array(s["curve"]["displacement"]), np.array(s["curve"]["load"])
    scale_d, peak = float(ad[np.argmax(aload)]), float(aload.max())
    gap = np.hypot((d[:, None] - ad[None, :]) / scale_d, (load[:, None] - aload[None, :]) / peak).min(axis=1)
    return {"curve_distance": float(gap.max())}


def table(rows: list[dict[str, Any]], columns: list[tuple[str, str, str]]) -> str:
    """A markdown table of ``rows`` with (header, key, format) ``columns``."""
    lines = ["| " + " | ".join(h for h, _, _ in columns) + " |", "|" + "---|" * len(columns)]
    for r in rows:
        cells = []
        for _, key, fmt in columns:
            value = r.get(key, "")
            cells.append(format(value, fmt) if isinstance(value, (int, float)) and fmt else str(value))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main() -> None:
    """Warm up, run every case, print and write the tables."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--spacings", default="2,1.5")
    ap.add_argument("--skip-events", action="store_true", help="no events runs on the panels (slowest)")
    ap.add_argument("--panel-teeth", default="100", help="events on the panels: teeth per Gauss point, comma-separated")
    ap.add_argument("--json", default="control.json", help="file name under benchmarks/results")
    ap.add_argument("--no-readme", action="store_true")
    args = ap.parse_args()
    panel_controls: list[tuple[str, str, dict[str, Any]]] = [
        ("displacement", "displacement", {}),
        ("dissipation", "dissipation", {}),
    ]
    for teeth in (int(x) for x in args.panel_teeth.split(",")):
        label = "events" if teeth == PANEL_TEETH else f"events, {teeth} teeth"
        panel_controls.append((label, "events", {"teeth": teeth}))
    info, before = machine(), load_average()
    t0 = time.perf_counter()
    for control in ("displacement", "dissipation", "events"):  # JIT warm-up of every path
        run_scene("tension-fracture", {"steps": 5, "control": control, **({"teeth": 5} if control == "events" else {})})
    warm = time.perf_counter() - t0
    log(f"warm-up {warm:.1f} s")
    bar_rows, panel_rows = [], []
    for control, more in BAR_CONTROLS.items():
        s, wall = run_scene("tension-fracture", {**BAR, "control": control, **more})
        bar_rows.append({"control": control, "seconds": wall, **curve_numbers(s), **bar_errors(s, control)})
        log(f"bar {control}: {bar_rows[-1]}")
    for spacing in (float(x) for x in args.spacings.split(",")):
        for label, control, more in panel_controls:
            if control == "events" and args.skip_events:
                continue
            s, wall = run_scene("double-edge-notched", {"min_distance": spacing, "control": control, **more})
            row = {"scene": f"double-edge-notched {spacing:g} mm", "particles": s["particles"], "control": label}
            panel_rows.append({**row, "seconds": wall, **curve_numbers(s)})
            log(f"panel {spacing} {label}: steps {s['steps']} its {s['total_iterations']} {wall:.1f} s")
    for control in ("displacement", "dissipation"):
        s, wall = run_scene("direct-tension", {"control": control})
        row = {"scene": "direct-tension", "particles": s["particles"], "control": control, "seconds": wall}
        panel_rows.append({**row, **curve_numbers(s)})
        log(f"direct tension {control}: steps {s['steps']} its {s['total_iterations']} {wall:.1f} s")
    after = load_average()
    write_json(RESULTS / args.json, {"machine": info, "warm_up_seconds": warm, "bar": bar_rows, "panels": panel_rows})
    for r in panel_rows:
        energies = r["dissipated_at"]
        r["at_0.01"] = energies.get("0.01", float("nan"))
        r["at_0.019"] = energies.get("0.019", float("nan"))
    text = (
        "`.venv/bin/python benchmarks/bench_control.py`. "
        + machine_line(info, after=after)
        + f" Load before {before}. JIT warm-up {warm:.1f} s (apart). Data: `results/{args.json}`.\n\n"
        "The snap-back bar (4 x 40 mm, spacing 2, l_ch 15 mm, 40 steps, residual_tolerance 1e-5) against the "
        "analytic one-layer curve (errors relative to the analytic peak load and its displacement; events: the "
        "largest distance of a point from the curve):\n\n"
        + table(
            bar_rows,
            [
                ("control", "control", ""),
                ("steps", "steps", "d"),
                ("iterations", "iterations", "d"),
                ("load error", "load_error", ".2e"),
                ("displacement error", "displacement_error", ".2e"),
                ("curve distance", "curve_distance", ".2e"),
                ("goes back after the peak, mm", "goes_back_after_peak", ".2e"),
                ("max energy balance error", "max_energy_balance_error", ".2e"),
                ("s", "seconds", ".2f"),
            ],
        )
        + "\n\nThe paper's double-edge-notched panel and the direct-tension run. Dissipated: the run's "
        "dissipated energy D (N mm, `curve.dissipated_energy`) where the load-point displacement first reaches "
        "lambda = 0.01 and 0.019 mm, interpolated between the steps (or events) around it (`dissipated_at`; "
        "W - P lambda / 2 from the curve is in the JSON as `curve_dissipated`):\n\n"
        + table(
            panel_rows,
            [
                ("scene", "scene", ""),
                ("particles", "particles", "d"),
                ("control", "control", ""),
                ("steps", "steps", "d"),
                ("iterations", "iterations", "d"),
                ("factorisations", "factorisations", "d"),
                ("converged", "all_converged", ""),
                ("peak, N", "peak_load", ".2f"),
                ("max energy balance error", "max_energy_balance_error", ".2e"),
                ("largest one-step drop / peak", "largest_step_drop_over_peak", ".3f"),
                ("goes back, mm", "goes_back_after_peak", ".1e"),
                ("D at 0.01", "at_0.01", ".4f"),
                ("at 0.019", "at_0.019", ".4f"),
                ("s", "seconds", ".1f"),
            ],
        )
    )
    print(text)
    if not args.no_readme:
        write_readme_section("control", text, heading_if_new="## Path following (`bench_control.py`)\n\n")


if __name__ == "__main__":
    main()
