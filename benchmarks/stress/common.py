"""Shared helpers of the stress scripts: run a fracture problem and classify what happened,
check every number of every step for NaN/inf, Markdown tables, and the JSON results and README
sections the scripts regenerate (machine information, logging and the rest: ``_common``).

Outcome of a run (``attempt``):

- ``ok``: every step converged, every number finite;
- ``stopped``: the last step did not converge and says why (``message``); the steps before it
  converged; every number finite;
- ``error``: a latticefrac error (InputError, GeometryError, UnderConstrainedError,
  SolverError) raised before or during the run, with its message;
- ``BUG``: anything else: a NaN or inf in a result, an exception that is not a latticefrac
  error (a traceback from deep inside), a non-converged step that is not the last one or has no
  message.

Warnings (ElementSizeWarning in particular) are recorded next to the outcome.
"""

from __future__ import annotations

import sys
import time
import traceback
import warnings
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results"
sys.path.insert(0, str(HERE.parent))  # benchmarks/, for _common, which sets up the rest of sys.path

import _common  # noqa: E402
from _common import ROOT, load_average, log, machine, machine_line, run_child  # noqa: E402, F401  (re-exported)

from latticefrac import fracture  # noqa: E402
from latticefrac.errors import LatticeFracError  # noqa: E402

STEP_ARRAYS = ("displacement", "jump", "stress", "damage", "kappa")
STEP_SCALARS = ("imposed_displacement", "load", "floor_force", "external_work", "stored_energy", "dissipated_energy")


def non_finite(step) -> list[str]:
    """Names of the fields of a StepResult that hold a NaN or an inf."""
    bad = [name for name in STEP_SCALARS if not np.isfinite(getattr(step, name))]
    bad += [name for name in STEP_ARRAYS if not np.isfinite(getattr(step, name)).all()]
    return bad


def check_steps(steps) -> dict:
    """What a list of StepResults says about its run's health."""
    nan = [(s.step, non_finite(s)) for s in steps]
    nan = [(k, names) for k, names in nan if names]
    failed = [s.step for s in steps if not s.converged]
    unreported = [s.step for s in steps[:-1] if not s.converged]
    if steps and not steps[-1].converged and not steps[-1].message.strip():
        unreported.append(steps[-1].step)
    return {
        "nan_steps": nan,
        "non_converged_steps": failed,
        "unreported_non_convergence": unreported,
        "all_converged": not failed,
        "step_message": next((s.message for s in steps if not s.converged), ""),
    }


def curve_numbers(steps) -> dict:
    """Peak load, energies, iterations of a run (empty run: zeros)."""
    if not steps:
        return {"steps": 0}
    loads = np.array([s.load for s in steps])
    k = int(np.argmax(loads))
    last = steps[-1]
    return {
        "steps": len(steps),
        "peak_load": float(loads[k]),
        "displacement_at_peak": float(steps[k].imposed_displacement),
        "final_displacement": float(last.imposed_displacement),
        "final_load": float(last.load),
        "final_load_over_peak": float(last.load / loads[k]) if loads[k] > 0 else float("nan"),
        "dissipated_energy": float(last.dissipated_energy),
        "external_work": float(last.external_work),
        "stored_energy": float(last.stored_energy),
        "max_energy_balance_error": float(max(abs(s.energy_balance_error) for s in steps)),
        "total_iterations": int(sum(s.iterations for s in steps)),
        "max_iterations_per_step": int(max(s.iterations for s in steps)),
        "cut_steps": int(sum(s.substeps > 1 for s in steps)),
        "total_factorisations": int(sum(s.factorisations for s in steps)),
        "cracked_gauss_points": int(last.cracked_gauss_points),
        "detached_particles": int(last.detached_particles),
        "max_floor_force": float(max(s.floor_force for s in steps)),
        "run_seconds": float(sum(s.seconds for s in steps)),
        "solver": dict(last.solver),
    }


def attempt(build, solver="auto", keep_steps=False, control="displacement", **control_options) -> dict:
    """Build a FractureProblem with ``build()`` and run it to the end under ``control``
    (``fracture.run_controlled``), classifying the outcome. Never raises: latticefrac errors
    become outcome ``error``, any other exception ``BUG``."""
    out = {"outcome": None, "message": "", "warnings": []}
    steps = []
    t0 = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            problem = build()
            out["particles"] = problem.lattice.n_nodes
            out["elements"] = problem.lattice.n_elements
            out["lattice_notes"] = list(problem.lattice.notes)
            for step in fracture.run_controlled(problem, solver, control, control_options):
                steps.append(step)
        except LatticeFracError as exc:
            out["outcome"] = "error"
            out["message"] = f"{type(exc).__name__}: {exc}"
        except Exception as exc:  # the thing this script hunts for
            out["outcome"] = "BUG"
            out["message"] = f"uncaught {type(exc).__name__}: {exc}"
            out["traceback"] = traceback.format_exc()
    out["wall_seconds"] = time.perf_counter() - t0
    out["warnings"] = [
        f"{w.category.__name__}: {w.message}"
        for w in caught
        if not issubclass(w.category, (DeprecationWarning, PendingDeprecationWarning))
    ]
    out["element_size_warning"] = any(w.startswith("ElementSizeWarning") for w in out["warnings"])
    health = check_steps(steps)
    out.update(health)
    out.update(curve_numbers(steps))
    if out["outcome"] is None:
        if health["nan_steps"]:
            out["outcome"] = "BUG"
            out["message"] = f"non-finite results at steps {health['nan_steps'][:5]}"
        elif health["unreported_non_convergence"]:
            out["outcome"] = "BUG"
            out["message"] = f"non-converged steps without a message: {health['unreported_non_convergence']}"
        elif not health["all_converged"]:
            out["outcome"] = "stopped"
            out["message"] = health["step_message"]
        else:
            out["outcome"] = "ok"
    elif out["outcome"] == "error" and health["nan_steps"]:
        out["outcome"] = "BUG"
        out["message"] += f"; and non-finite results before it at steps {health['nan_steps'][:5]}"
    if keep_steps:
        out["_steps"] = steps
    return out


def normal_dissipation(problem, step) -> float:
    """Energy dissipated by the normal springs alone, from kappa (N mm): independent of the
    shear bookkeeping inside the run (StepResult.dissipated_energy adds a shear estimate)."""
    from latticefrac import elements

    geo = elements.build_element_geometry(problem.lattice, problem.gauss_points)
    w0 = fracture.onset_openings(problem, geo)
    strength = fracture.local_strength(problem, w0.shape)
    area = geo.weight_factor * geo.length[:, None]
    return float(np.sum(area * problem.law.dissipated(step.kappa, w0, strength)))


def public(record: dict) -> dict:
    """A record without its private (underscore) entries, for JSON."""
    return {k: v for k, v in record.items() if not k.startswith("_")}


def stats(values) -> dict:
    v = np.asarray([x for x in values if x is not None and np.isfinite(x)], dtype=float)
    if len(v) == 0:
        return {"n": 0}
    std = float(v.std(ddof=1)) if len(v) > 1 else 0.0
    mean = float(v.mean())
    return {
        "n": int(len(v)),
        "mean": mean,
        "std": std,
        "min": float(v.min()),
        "max": float(v.max()),
        "cv": std / mean if mean else float("nan"),
        "median": float(np.median(v)),
    }


def fmt(x, digits=4) -> str:
    if x is None:
        return "-"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, (int, np.integer)):
        return str(int(x))
    if isinstance(x, (float, np.floating)):
        if not np.isfinite(x):
            return str(x)
        if x == 0:
            return "0"
        return f"{x:.{digits}g}"
    return str(x)


def md_table(headers, rows) -> str:
    def cell(x):
        return fmt(x).replace("|", "\\|").replace("\n", " ")

    lines = ["| " + " | ".join(headers) + " |", "|" + "---|" * len(headers)]
    lines += ["| " + " | ".join(cell(x) for x in row) + " |" for row in rows]
    return "\n".join(lines)


def shorten(text: str, limit: int = 160) -> str:
    text = " ".join(str(text).split())
    return text if len(text) <= limit else text[: limit - 3] + "..."


def write_json(name: str, data: dict) -> Path:
    """``data`` to results/``name`` (see ``_common.to_json``); returns the path."""
    return _common.write_json(RESULTS / name, data)


def write_readme_section(name: str, title: str, section: str) -> Path:
    """Replace the block between this script's markers in README.md (append it if missing)."""
    return _common.write_readme_section(f"stress:{name}", section.strip(), f"## {title}\n\n", HERE / "README.md")
