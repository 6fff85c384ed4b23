"""A step- and tolerance-converged reference for the 100 mm direct-tension curve: the band that
refined reference runs span, and every other curve placed against it.

    .venv/bin/python benchmarks/bench_reference.py [--references 1e-4@200,1e-4@400,1e-4@800,1e-5@400]
        [--controls displacement,dissipation] [--tolerances 1e-3] [--fixed-reference 1e-6]
        [--oofem benchmarks/results/oofem_control.json] [--jobs 2] [--fracture-param KEY=VALUE ...]
        [--json benchmarks/results/reference.json] [--no-readme] [--from-json PATH]

The scene is bench_oofem's direct-tension run (``scenes.fracture.DirectTensionParams``: 100 x 100
mm, min_distance 2, exponential softening, 0.1 mm in 100 steps). Its post-peak curve depends on
the load step: the 100-step run at residual_tolerance 1e-6 (bench_oofem's reference) drops at
0.022 mm onto a more damaged branch than runs in finer steps, so no single curve is "the"
reference where the crack path bifurcates (the steep drop near 0.025 mm).

References (--references TOL@STEPS, ...): displacement control at residual_tolerance TOL in STEPS
equal steps to the same final displacement, with bench_oofem's ``REFERENCE_OPTIONS`` (3000
iterations per attempt, no stagnation cut). The band: at each displacement u in [0, u_max] (u_max
the smallest last converged displacement of the references), the lowest and the highest load of
the references there (each interpolated linearly between its converged points, (0, 0) first).

Compared curves, each over its converged points within [0, u_max], normalised by the highest
reference peak P: "outside band" = max of how far F lies below the lowest or above the highest
reference at u, over P (0 inside the band; the figure to quote); "mean to middle" = mean |F - (low
+ high) / 2| / P; the peak and the displacement there. The curves: latticefrac at the scene's
defaults under each of --controls (``fracture_params({}, control=C).control_options()``, as
bench_oofem), displacement control at each of --tolerances, the old 100-step reference
(--fixed-reference TOL, 0 to skip) and the OOFEM curves stored by bench_oofem (--oofem: its
``fracture.oofem_runs[deck][0]``, OOFEM's t = 0 step dropped; skipped when the file is missing or
its scene differs).

The runs are independent: --jobs N runs them in N processes (Numba on cpu_count / N threads
each), longest first. Counts (steps, iterations, factorisations) are deterministic; the seconds are
recorded, not the point. The JSON (--json) keeps every curve; the Markdown section goes between the
``bench_reference`` markers of benchmarks/README.md when they exist (unless --no-readme);
--from-json rewrites the section from a stored result without running anything.
"""

from __future__ import annotations

import argparse
import concurrent.futures
import dataclasses
import json
import multiprocessing
import os
import shlex
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from _common import README, RESULTS, load_average, log, machine, machine_line, secs, write_json, write_readme_section
from bench_oofem import (
    REFERENCE_OPTIONS,
    curve_stats,
    fracture_params,
    fracture_problem,
    oofem_curve,
    ours_fracture,
    ours_summary,
    reference_problem,
)

MARKER = "bench_reference"
CONTROLS = ("displacement", "dissipation", "events")
LOADS_AT = tuple(np.round(np.arange(0.019, 0.0305, 0.001), 6))  # mm: the steep drop after the peak
SCENE_FIELDS: tuple[str, ...] = ("width", "height", "min_distance", "normal_modulus", "shear_modulus")
SCENE_FIELDS += ("tensile_strength", "fracture_energy", "law", "opening", "final_displacement", "steps", "top_platen")


# ------------------------------------------------------------------------------ the band


@dataclasses.dataclass(frozen=True)
class Band:
    """The references' curves as the band they span. curves: per reference (u (k,) mm, F (k,) N),
    converged points only, (0, 0) first, u increasing; u_max (mm): the band's end, the smallest
    last displacement of the references; peak (N): the highest reference peak, the normaliser."""

    curves: tuple[tuple[np.ndarray, np.ndarray], ...]
    u_max: float
    peak: float


def converged_curve(curve: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    """(u (k,) mm, F (k,) N) of a run's converged points (its ``imposed``, ``load``, ``converged``
    lists), (0, 0) first."""
    ok = np.asarray(curve["converged"], dtype=bool)
    u = np.asarray(curve["imposed"], dtype=float)[ok]
    f = np.asarray(curve["load"], dtype=float)[ok]
    return np.concatenate([[0.0], u]), np.concatenate([[0.0], f])


def reference_band(curves: Sequence[dict[str, Any]]) -> Band:
    """The band of reference runs (each a dict of ``imposed``, ``load``, ``converged`` lists under
    displacement control, u increasing); ValueError for none or one that goes back in u."""
    if not curves:
        raise ValueError("the band needs at least one reference curve, got none")
    pairs = tuple(converged_curve(c) for c in curves)
    for k, (u, _) in enumerate(pairs):
        if np.any(np.diff(u) <= 0):
            raise ValueError(f"reference curve {k} is not increasing in displacement (not displacement control?)")
    return Band(pairs, float(min(u[-1] for u, _ in pairs)), float(max(f.max() for _, f in pairs)))


def band_at(band: Band, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(lowest, highest) reference load (N) at each displacement of ``u`` (mm, within [0, u_max]):
    every reference interpolated at u itself, so the envelope is exact between their points."""
    loads = np.array([np.interp(u, ru, rf) for ru, rf in band.curves])
    return loads.min(axis=0), loads.max(axis=0)


def band_grid(band: Band) -> np.ndarray:
    """Every reference's displacements within [0, u_max], sorted: the envelope's width, a
    difference of piecewise linear curves, is largest at one of them."""
    u = np.unique(np.concatenate([ru for ru, _ in band.curves]))
    return u[u <= band.u_max]


def band_width(band: Band) -> dict[str, float]:
    """The band's largest width (high - low) over the highest reference peak, and its displacement (mm)."""
    u = band_grid(band)
    low, high = band_at(band, u)
    k = int(np.argmax(high - low))
    return {"max_width_over_peak": float((high[k] - low[k]) / band.peak), "at_displacement": float(u[k])}


def against_band(band: Band, curve: dict[str, Any]) -> dict[str, Any]:
    """A curve (``imposed``, ``load``, ``converged`` lists) against the band, over its converged
    points within [0, u_max]: outside band (max over the points of how far F lies outside
    [low, high], over the band's peak; its displacement, "above", "below" or "inside"), the mean
    |F - (low + high) / 2| over the peak, the band's width there, and the curve's peak (N) and
    the displacement there (mm). {"points": 0} when no point is in range."""
    ok = np.asarray(curve["converged"], dtype=bool)
    u, f = np.asarray(curve["imposed"], dtype=float)[ok], np.asarray(curve["load"], dtype=float)[ok]
    keep = (u >= 0) & (u <= band.u_max)
    u, f = u[keep], f[keep]
    if not len(u):
        return {"points": 0}
    low, high = band_at(band, u)
    above, below = f - high, low - f
    outside = np.maximum(0.0, np.maximum(above, below))
    k, top = int(np.argmax(outside)), int(np.argmax(f))
    side = "inside" if outside[k] == 0 else ("above" if above[k] > 0 else "below")
    return {
        "points": int(len(u)),
        "outside_band_over_peak": float(outside[k] / band.peak),
        "at_displacement": float(u[k]),
        "side": side,
        "band_width_there_over_peak": float((high[k] - low[k]) / band.peak),
        "mean_to_middle_over_peak": float(np.mean(np.abs(f - (low + high) / 2)) / band.peak),
        "peak_load": float(f[top]),
        "displacement_at_peak": float(u[top]),
    }


def loads_at(curve: dict[str, Any], us: Sequence[float]) -> list[float | None]:
    """The curve's load (N) at each displacement of ``us`` (mm), interpolated linearly between its
    converged points sorted by u ((0, 0) first); None beyond its last one."""
    u, f = converged_curve(curve)
    order = np.argsort(u, kind="stable")
    u, f = u[order], f[order]
    return [float(np.interp(x, u, f)) if x <= u[-1] else None for x in us]


# ------------------------------------------------------------------------------ runs


def tol_label(tolerance: float) -> str:
    """A tolerance as written on the command line: 1e-4, 5e-3, 1.4e-4."""
    return np.format_float_scientific(tolerance, trim="-", exp_digits=1)


@dataclasses.dataclass(frozen=True)
class RunSpec:
    """One latticefrac run. kind: "reference" (displacement control, ``REFERENCE_OPTIONS``,
    residual_tolerance ``tolerance``, ``steps`` equal steps or the scene's when 0), "control"
    (the scene's defaults under ``control``) or "tolerance" (displacement control at the scene's
    defaults but residual_tolerance ``tolerance``)."""

    label: str
    kind: str
    tolerance: float = 0.0
    steps: int = 0
    control: str = "displacement"


def run_spec(spec: RunSpec, overrides: dict[str, str]) -> dict[str, Any]:
    """``ours_fracture`` of ``spec`` on the scene with ``overrides``; its per-step record plus ``label``."""
    if spec.kind == "reference":
        steps = {"steps": str(spec.steps)} if spec.steps else {}
        rec = ours_fracture(reference_problem({**overrides, **steps}, spec.tolerance))
    elif spec.kind == "control":
        _, problem = fracture_problem(overrides)
        rec = ours_fracture(problem, spec.control, fracture_params(overrides, control=spec.control).control_options())
    elif spec.kind == "tolerance":
        _, problem = fracture_problem(overrides, residual_tolerance=spec.tolerance)
        rec = ours_fracture(problem)
    else:
        raise ValueError(f"RunSpec.kind must be reference, control or tolerance, got {spec.kind!r}")
    return {"label": spec.label, **rec}


def _limit_numba_threads(n: int) -> None:
    import numba

    numba.set_num_threads(n)


def run_all(specs: Sequence[RunSpec], overrides: dict[str, str], jobs: int) -> dict[str, dict[str, Any]]:
    """label -> record of every spec, the longest first (the references, the most steps and the
    tightest tolerance first), in ``jobs`` processes (spawned: Numba's thread pool does not
    survive a fork) of cpu_count / jobs Numba threads each, or in this one when jobs is 1."""
    out: dict[str, dict[str, Any]] = {}

    def done(rec: dict[str, Any]) -> None:
        out[rec["label"]] = rec
        log(
            f"  {rec['label']}: {rec['seconds']:.3g} s, {sum(rec['converged'])}/{len(rec['load'])} steps converged, "
            f"{sum(rec['iterations'])} iterations, {sum(rec['factorisations'])} factorisations"
        )

    specs = sorted(specs, key=lambda s: (s.kind != "reference", -s.steps, s.tolerance))
    if jobs <= 1:
        for spec in specs:
            done(run_spec(spec, overrides))
        return out
    threads = max(1, (os.cpu_count() or 1) // jobs)
    context = multiprocessing.get_context("spawn")
    pool = concurrent.futures.ProcessPoolExecutor(
        jobs, mp_context=context, initializer=_limit_numba_threads, initargs=(threads,)
    )
    with pool:
        futures = [pool.submit(run_spec, spec, overrides) for spec in specs]
        for future in concurrent.futures.as_completed(futures):
            done(future.result())
    return out


def run_specs(a: argparse.Namespace, scene_steps: int, default_tolerance: float) -> list[RunSpec]:
    """The runs the options ask for: the references, the fixed reference (the scene's
    ``scene_steps``), the controls and the tolerances (one equal to the scene's
    ``default_tolerance`` is the displacement control's run, not run twice)."""
    specs = [RunSpec(f"{tol_label(tol)}@{steps}", "reference", tol, steps) for tol, steps in a.references]
    if a.fixed_reference > 0:
        specs.append(RunSpec(f"fixed {tol_label(a.fixed_reference)}@{scene_steps}", "reference", a.fixed_reference, 0))
    specs += [RunSpec(c, "control", control=c) for c in a.controls]
    for tol in a.tolerances:
        if not (tol == default_tolerance and "displacement" in a.controls):
            specs.append(RunSpec(f"displacement, tolerance {tol_label(tol)}", "tolerance", tol))
    return specs


# ------------------------------------------------------------------------------ OOFEM


def oofem_curves(path: Path, params: dict[str, Any]) -> tuple[dict[str, dict[str, Any]], str]:
    """deck -> OOFEM curve (``imposed``, ``load``, ``converged``; the t = 0 step dropped) stored by
    bench_oofem at ``path``, and why none were taken ('' when some were): the file is missing, has
    no fracture part, or its scene differs from ``params`` in a field both record."""
    if not path.exists():
        return {}, f"{path.name} is missing"
    fracture = json.loads(path.read_text()).get("fracture") or {}
    stored = fracture.get("params", {})
    differ = sorted(k for k in set(stored) & set(params) if stored[k] != params[k])
    if differ:
        return {}, f"{path.name}: another scene ({', '.join(f'{k} {stored[k]} != {params[k]}' for k in differ)})"
    out = {}
    for deck, runs in fracture.get("oofem_runs", {}).items():
        run = runs[0] if runs else {}
        if "error" in run or "load" not in run:
            continue
        out[f"OOFEM {deck} deck"] = oofem_curve(run)
    return out, "" if out else f"{path.name} holds no OOFEM fracture run"


# ------------------------------------------------------------------------------ result


def curve_of(rec: dict[str, Any]) -> dict[str, Any]:
    """The curve lists of a run record."""
    return {k: list(rec[k]) for k in ("imposed", "load", "converged")}


def assemble(
    runs: dict[str, dict[str, Any]], specs: Sequence[RunSpec], oofem: dict[str, dict[str, Any]]
) -> dict[str, Any]:
    """The result: the references (settings, counts, curves), the band (its end, peak and width;
    the envelope follows from the references' curves) and every compared curve against it."""
    refs = [s for s in specs if s.kind == "reference" and s.steps]
    band = reference_band([runs[s.label] for s in refs])
    references = {}
    for s in refs:
        rec = runs[s.label]
        references[s.label] = {"residual_tolerance": s.tolerance, "targets": s.steps, **REFERENCE_OPTIONS}
        references[s.label] |= ours_summary([rec]) | {"curve": curve_of(rec)}
    ref_peaks = [r["peak_load"] for r in references.values()]
    ref_at = [r["displacement_at_peak"] for r in references.values()]
    compared: dict[str, dict[str, Any]] = {}
    for s in specs:
        if s not in refs:
            rec = runs[s.label]
            compared[s.label] = {"source": "latticefrac", "spec": dataclasses.asdict(s)} | ours_summary([rec])
            compared[s.label] |= {"curve": curve_of(rec)}
    for label, curve in oofem.items():
        compared[label] = {"source": "oofem", "curve": curve} | curve_stats(**curve)
    for c in compared.values():
        c["against_band"] = against_band(band, c["curve"])
    return {
        "references": references,
        "band": {
            "u_max": band.u_max,
            "peak": band.peak,
            "reference_peaks": [min(ref_peaks), max(ref_peaks)],
            "reference_peak_displacements": [min(ref_at), max(ref_at)],
            **band_width(band),
        },
        "compared": compared,
    }


# ------------------------------------------------------------------------------ report


def section(result: dict[str, Any]) -> str:
    """The README section (Markdown) of a result."""
    b, refs = result["band"], result["references"]
    lo, hi = b["reference_peaks"]
    ulo, uhi = b["reference_peak_displacements"]
    out = [
        "## A step- and tolerance-converged reference (`bench_reference.py`)",
        "",
        f"The {result['params']['width']:g} x {result['params']['height']:g} mm direct-tension run of "
        f"`bench_oofem.py` ({result['nodes']} nodes, {result['params']['steps']} steps to "
        f"{result['params']['final_displacement']:g} mm), its load-displacement curve against the band "
        "that refined reference runs span (displacement control, residual_tolerance TOL in STEPS steps, "
        f"max_iterations {REFERENCE_OPTIONS['max_iterations']}, stagnation_window "
        f"{REFERENCE_OPTIONS['stagnation_window']}): at each u, the lowest and the highest reference load "
        "(each interpolated linearly). The script's docstring gives every setting.",
        "",
        f"Regenerate: `{result['command']}`",
        "",
        machine_line(result["machine"], result.get("load_after"))
        + f" {result['jobs']} processes of {result['numba_threads']} Numba thread(s); whole run "
        f"{result['wall_seconds']:.0f} s. Data: `{result['json']}`.",
        "",
        "| reference | residual_tolerance | steps converged | steps cut | total iterations | most in a step "
        "| factorisations | peak load (at um) | wall |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for label, r in refs.items():
        out.append(
            f"| {label} | {tol_label(r['residual_tolerance'])} | {r['steps_converged']} / {r['targets']} | {r['steps_cut']} "
            f"| {r['total_iterations']} | {r['max_step_iterations']} | {r['total_factorisations']} "
            f"| {r['peak_load']:.4g} N ({r['displacement_at_peak'] * 1e3:.4g}) | {secs(r['seconds']['median'])} |"
        )
    out += [
        "",
        f"The band, over 0 to {b['u_max'] * 1e3:.4g} um: reference peaks {span(lo, hi, 1, 'N')} at "
        f"{span(ulo, uhi, 1e3, 'um')}; widest {b['max_width_over_peak']:.2%} of the highest peak, at "
        f"{b['at_displacement'] * 1e3:.4g} um. Outside band: the largest distance of a curve's converged point "
        "from the band (below its lowest or above its highest reference), over the highest reference peak; "
        "mean to middle: mean |F - (low + high) / 2| over that peak.",
        "",
        "| curve | steps converged | total iterations | factorisations | wall | peak load (at um) "
        "| outside band (at um) | band width there | mean to middle |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for label, c in result["compared"].items():
        d = c["against_band"]
        counts = "- | - | -"
        if c["source"] == "latticefrac":
            counts = f"{c['total_iterations']} | {c['total_factorisations']} | {secs(c['seconds']['median'])}"
        if not d["points"]:
            out.append(f"| {label} | {c['steps_converged']} / {c['steps']} | {counts} | no point in range | | | |")
            continue
        side = "" if d["side"] == "inside" else f", {d['side']}"
        out.append(
            f"| {label} | {c['steps_converged']} / {c['steps']} | {counts} "
            f"| {d['peak_load']:.4g} N ({d['displacement_at_peak'] * 1e3:.4g}) "
            f"| {d['outside_band_over_peak']:.2%} ({d['at_displacement'] * 1e3:.4g}{side}) "
            f"| {d['band_width_there_over_peak']:.2%} | {d['mean_to_middle_over_peak']:.2%} |"
        )
    if result.get("oofem_skipped"):
        out += ["", f"OOFEM curves left out: {result['oofem_skipped']}."]
    return "\n".join(out + [""] + loads_table(result)).rstrip()


def span(lo: float, hi: float, scale: float, unit: str) -> str:
    """'300.3 to 300.5 N', or '20.5 um' when both ends print alike (times ``scale``)."""
    a, b = f"{lo * scale:.4g}", f"{hi * scale:.4g}"
    return f"{a} {unit}" if a == b else f"{a} to {b} {unit}"


def loads_table(result: dict[str, Any]) -> list[str]:
    """Markdown: every curve's load (N) at ``LOADS_AT`` (interpolated between converged points),
    and the band's low and high there."""
    us = list(LOADS_AT)
    refs = result["references"]
    rows: list[tuple[str, list[float | None]]] = [(k, loads_at(r["curve"], us)) for k, r in refs.items()]
    band = reference_band([r["curve"] for r in refs.values()])
    within = np.array([u for u in us if u <= band.u_max])
    for name, edge in zip(("low", "high"), band_at(band, within)):
        rows.append((f"band {name}", edge.tolist() + [None] * (len(us) - len(within))))
    rows += [(k, loads_at(c["curve"], us)) for k, c in result["compared"].items()]
    out = [
        "Loads (N) along the drop after the peak, interpolated linearly between converged points:",
        "",
        "| curve | " + " | ".join(f"{u * 1e3:.0f} um" for u in us) + " |",
        "|---|" + "---|" * len(us),
    ]
    for label, loads in rows:
        out.append(f"| {label} | " + " | ".join("-" if x is None else f"{x:.1f}" for x in loads) + " |")
    return out


def write_section(text: str, readme: Path = README) -> bool:
    """Put ``text`` between the bench_reference markers of ``readme`` if both are there (never add
    them: the README's layout is not this script's); returns whether it did."""
    body = readme.read_text() if readme.exists() else ""
    if f"<!-- {MARKER}:start -->" not in body or f"<!-- {MARKER}:end -->" not in body:
        return False
    write_readme_section(MARKER, text, readme=readme)
    return True


# ------------------------------------------------------------------------------ command line


def parse_references(text: str) -> list[tuple[float, int]]:
    """'1e-4@200,1e-5@400' -> [(1e-4, 200), (1e-5, 400)]; ValueError naming the item otherwise
    (not TOL@STEPS, not positive, or listed twice)."""
    out = []
    for item in (x.strip() for x in text.split(",")):
        tol, _, steps = item.partition("@")
        try:
            pair = (float(tol), int(steps))
        except ValueError:
            raise ValueError(f"--references takes TOL@STEPS items, got {item!r}") from None
        if not (pair[0] > 0 and pair[1] > 0):
            raise ValueError(f"--references: TOL and STEPS must be positive, got {item!r}")
        if pair in out:
            raise ValueError(f"--references lists {item!r} twice")
        out.append(pair)
    return out


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    """The options (module docstring); --references, --controls and --tolerances parsed into lists."""
    p = argparse.ArgumentParser(description=(__doc__ or "").split("\n")[0])
    p.add_argument("--references", default="1e-4@200,1e-4@400,1e-4@800,1e-5@400", help="TOL@STEPS, comma-separated")
    p.add_argument("--controls", default="displacement,dissipation", help=f"of {', '.join(CONTROLS)}")
    p.add_argument("--tolerances", default="1e-3", help="displacement control at these residual_tolerance too")
    p.add_argument("--fixed-reference", type=float, default=1e-6, help="TOL of the 100-step reference, 0 to skip")
    p.add_argument("--oofem", default=str(RESULTS / "oofem_control.json"), help="bench_oofem's JSON, '' to skip")
    p.add_argument("--jobs", type=int, default=2, help="processes for the runs")
    p.add_argument("--fracture-param", action="append", default=[], metavar="KEY=VALUE", help="quick looks only")
    p.add_argument("--json", type=Path, default=RESULTS / "reference.json", help="where the result goes")
    p.add_argument("--no-readme", action="store_true", help="do not refresh benchmarks/README.md")
    p.add_argument("--from-json", type=Path, metavar="PATH", help="only rewrite the section from a stored result")
    a = p.parse_args(argv)
    try:
        a.references = parse_references(a.references)
        a.tolerances = [float(x) for x in a.tolerances.split(",") if x.strip()]
    except ValueError as e:
        p.error(str(e))
    a.controls = [c.strip() for c in a.controls.split(",") if c.strip()]
    if sorted(set(a.controls) - set(CONTROLS)):
        p.error(f"--controls takes some of {', '.join(CONTROLS)}, got {','.join(a.controls)!r}")
    if any(t <= 0 for t in a.tolerances) or a.fixed_reference < 0 or a.jobs < 1:
        p.error("--tolerances must be positive, --fixed-reference >= 0 and --jobs >= 1")
    if any("=" not in x for x in a.fracture_param):
        p.error(f"--fracture-param takes KEY=VALUE, got {a.fracture_param!r}")
    return a


def command_line(argv: Sequence[str]) -> str:
    """The command that regenerates the section: ``argv`` less where the output goes."""
    shown, skip = [], False
    for x in argv:
        if skip or x == "--no-readme" or x.startswith("--json="):
            skip = False
            continue
        skip = x == "--json"
        if not skip:
            shown.append(shlex.quote(x))
    return " ".join([".venv/bin/python benchmarks/bench_reference.py", *shown])


def main() -> None:
    """The command line (module docstring)."""
    a = parse_args()
    if a.from_json:
        result = json.loads(a.from_json.read_text())
    else:
        result = measure(a)
        write_json(a.json, result)
        log(f"wrote {a.json}")
    text = section(result)
    print(text)
    if not a.no_readme and not write_section(text):
        log(f"{README} has no <!-- {MARKER}:start/end --> markers: section not written")


def measure(a: argparse.Namespace) -> dict[str, Any]:
    """Run everything ``a`` asks for; the result (``assemble``) with its settings and machine."""
    overrides = dict(x.split("=", 1) for x in a.fracture_param)
    p, problem = fracture_problem(overrides)
    params = {k: getattr(getattr(p, k), "value", getattr(p, k)) for k in SCENE_FIELDS}  # enums as their names
    specs = run_specs(a, p.steps, p.residual_tolerance)
    oofem, skipped = oofem_curves(Path(a.oofem), params) if a.oofem else ({}, "")
    if skipped:
        log(f"OOFEM curves left out: {skipped}")
    info = machine()
    t0 = time.perf_counter()
    log(f"{len(specs)} runs in {a.jobs} process(es): {', '.join(s.label for s in specs)}")
    runs = run_all(specs, overrides, a.jobs)
    result = {
        "command": command_line(sys.argv[1:]),
        "machine": info,
        "params": params,
        "nodes": problem.lattice.n_nodes,
        "jobs": a.jobs,
        "numba_threads": max(1, (os.cpu_count() or 1) // a.jobs) if a.jobs > 1 else info["numba_threads"],
        "oofem_source": os.path.relpath(a.oofem, RESULTS.parent) if a.oofem else "",
        "json": os.path.relpath(a.json, RESULTS.parent),
        "oofem_skipped": skipped,
    }
    result |= assemble(runs, specs, oofem)
    result |= {"wall_seconds": time.perf_counter() - t0, "load_after": load_average()}
    return result


if __name__ == "__main__":
    main()
