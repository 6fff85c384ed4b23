"""OOFEM against latticefrac, side by side in one run, on the same lattices and load steps.

    .venv/bin/python benchmarks/bench_oofem.py [--sizes 2,1,0.5] [--repeat 3] [--fracture-repeat 2]
        [--deck default|matched|both] [--rtolf 1e-3] [--matched-rtolf 1.4e-4] [--matched-manrmsteps 5]
        [--maxiter 1000] [--controls displacement,dissipation[,events][,C@TOL]] [--reference-tolerance 0] [--band PATH]
        [--no-fracture] [--fracture-param KEY=VALUE ...] [--wait-idle SECONDS] [--keep DIR]
        [--json PATH] [--no-readme] [--from-json PATH]

On a busy 2-core machine (load average 5) the elastic part takes about 1 minute (OOFEM's 0.5 mm
solve most of it); each fracture repeat about 4 minutes for OOFEM's default deck, 11 for the
matched one and 2 for latticefrac's displacement and dissipation controls, and a fixed-step
reference (if asked for) once about 4 more ("events" at 100 teeth takes far longer at this size).

(1) Elastic solve of a 100 x 100 mm Voronoi lattice (``voronoi_lattice(rectangle(100, 100), d,
seed=1)``, d = --sizes in mm), E_n 30 GPa, E_s 9 GPa, 2 Gauss points, bottom fixed in u and v,
top moved 0.01 mm in v. OOFEM: the deck of tests/peer_oofem.py (``lattice2D`` with the
2-point-equivalent settings, ``LinearStatic ... profileopt 1``, skyline LDL^T, the wheel's only
solver). Timed apart: writing the deck, reading it (``OOFEMTXTDataReader`` +
``InstanciateProblem`` + ``checkProblemConsistency`` + ``init``), and ``solveYourself`` (Sloan
renumbering, assembly, factorisation, output). latticefrac: ``elastic.solve(problem, solver,
stresses=False)`` = model build (geometry, sparsity, partition) + assembly + solve + reactions, after
a JIT warm-up on a tiny lattice (timed apart). Each repeat runs OOFEM, CHOLMOD and SuperLU in
turn, so that load from other processes hits all three alike. The displacements are compared
per component (u, v, theta): max |u_OOFEM - u_ours| / max |u_ours|.

(2) The 100 mm direct-tension fracture run of the OOFEM comparison: latticefrac's
``scenes.fracture.DirectTensionParams`` (100 x 100 mm, min_distance 2, E_n 30 GPa, E_s 9 GPa,
f_t 3 MPa, exponential softening G_f 0.0495 N/mm, 100 steps to 0.1 mm, bottom fixed in u and v,
top moved in v and held in u), run by ``latticefrac.fracture.execute(problem, "cholmod",
control=C)`` for each C of --controls (its options ``DirectTensionParams(control=C).control_options()``:
"events" at the scene's 100 teeth; it takes long at this size; C@TOL runs control C at
residual_tolerance TOL instead of the scene's 1e-3, e.g. displacement@3e-3), and an OOFEM deck of the same
nodes, elements and supports: ``latticedamage`` (``stype 3`` exponential, ``wf = G_f / f_t``,
``e0 = f_t / E_n``, ``a1 = E_s / E_n``, ``a2 = 1``; ``coh`` and ``ec`` left at their defaults 2 and
10), ``NonLinearStatic nsteps N+1 controlmode 1 stiffmode 1 manrmsteps K rtolf R maxiter ..``
(secant matrix, rebuilt every K-th iteration; direct displacement control; step 1 is at t = 0
with zero load) and a ``PiecewiseLinFunction`` through (k, target_k) for the top displacement.
Two decks (--deck): "default" R = --rtolf (1e-3, OOFEM's default), K = 1; "matched" R =
--matched-rtolf (1.4e-4), K = --matched-manrmsteps (5), tight enough that every converged OOFEM
step also meets latticefrac's criterion (below).

The convergence criteria. latticefrac: |r_free| <= 1e-3 |f_prescribed|, the 2-norm of the
out-of-balance force at the free dofs over the 2-norm of the forces at the prescribed dofs
(fixed and loaded), with the secant moduli updated from the latest openings. OOFEM (NRSolver):
per dof group g (u, v, rotation), sqrt(sum_free,g r^2 / (|R_g|^2 + sum_e |f_e,g|^2)) <= rtolf,
R the external load (zero here) and f_e the element internal-force vectors (global frame), an
element-by-element norm over the whole lattice, several times the reactions' norm: at rtolf
1e-3 our measure of OOFEM's state is 3 to 7 times OOFEM's largest group error (median 5). OOFEM runs in a child process
(an OOFEM_ERROR ends the process) that steps the problem through the Python API and after each
step reads every element's internal-force vector (rotated from the member frame; timed apart):
the load is their sum at the loaded dofs, and both measures are evaluated on OOFEM's converged
state (OOFEM's own reproduces the last errors of its log). Its stdout (the NRSolver log) goes
to a file: a step counts as converged when it stopped before maxiter or its last force errors
are all below rtolf ("Equilibrium reached" is printed in both cases).

The curves of latticefrac's controls and OOFEM's are measured against the band that
latticefrac's step- and tolerance-refined reference runs span, as ``bench_reference.py`` stored it
(--band, benchmarks/results/reference.json; skipped when missing or of another scene): "outside
the band" = max over a run's converged points of how far F lies outside the references' loads at
its u, over their peak. A fixed-step reference (--reference-tolerance TOL > 0: displacement
control at residual_tolerance TOL, the same 100 steps, ``REFERENCE_OPTIONS``) is run only on
request: in full 1 um steps it drops after the peak onto a more damaged branch than refined steps
do, about 20 % of the peak below the band at 0.022-0.023 mm (``against_reference``). The matched
deck's step at 0.02 mm needs more than 300 OOFEM iterations, hence maxiter 1000 (the default deck
never needs 300).

The two damage models differ (OOFEM: one scalar damage per element from an elliptic
normal/shear criterion evaluated at one point, its exponential law on the inelastic opening;
latticefrac: per Gauss point, tension only, eqs. 22-23 on the total opening), so OOFEM's and
latticefrac's fracture curves agree only approximately.

Nothing is written into the repository except the section of benchmarks/README.md between the
bench_oofem markers (unless --no-readme); decks and logs go to a temporary folder (--keep DIR to
keep them), the JSON result only where --json says.
"""

from __future__ import annotations

import argparse
import contextlib
import ctypes
import dataclasses
import gc
import json
import os
import shlex
import statistics
import subprocess
import sys
import tempfile
import time
import warnings
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from _common import (
    RESULTS,
    busy_cpu_seconds,
    load_average,
    log,
    machine,
    machine_line,
    own_cpu_seconds,
    ratio,
    secs,
    summary,
    wait_idle,
    write_json,
    write_readme_section,
)
from _common import fmt_summary as fmt

# isort: split
import peer_oofem  # tests/peer_oofem.py, on sys.path once _common is imported: the elastic deck writer

PEERS_MD_PEAK = (317.0, 0.011)  # N, mm: the peak of the reference OOFEM run the comparison was set up with
E_N, E_S = 30000.0, 9000.0  # MPa, as in the fracture run
TOP_DISPLACEMENT = 0.01  # mm, elastic problems
SIDE = 100.0  # mm
DOF_U, DOF_V, DOF_W = peer_oofem.DOF_IDS


# ------------------------------------------------------------------------------- helpers


@contextlib.contextmanager
def contention(record: dict[str, Any]) -> Iterator[None]:
    """record gets the load averages before and after the block and the CPU that other
    processes used meanwhile (cores, averaged over the block's wall time)."""
    record["load_before"] = load_average()
    t0, b0, c0 = time.perf_counter(), busy_cpu_seconds(), own_cpu_seconds()
    try:
        yield
    finally:
        wall = time.perf_counter() - t0
        record["wall_seconds"] = wall
        record["other_cpu_cores"] = max(0.0, (busy_cpu_seconds() - b0 - (own_cpu_seconds() - c0)) / wall)
        record["load_after"] = load_average()


_libc = ctypes.CDLL(None)


@contextlib.contextmanager
def stdout_to(path: Path | str) -> Iterator[None]:
    """Send file descriptor 1 (OOFEM writes its log there from C++) to ``path``."""
    sys.stdout.flush()
    _libc.fflush(None)
    saved = os.dup(1)
    with open(path, "ab") as f:
        os.dup2(f.fileno(), 1)
    try:
        yield
    finally:
        sys.stdout.flush()
        _libc.fflush(None)
        os.dup2(saved, 1)
        os.close(saved)


# --------------------------------------------------------------------------- elastic part


def elastic_problem(spacing: float) -> Any:
    """The elastic ``Problem`` on the 100 mm square Voronoi lattice at min_distance ``spacing`` (mm)."""
    from latticefrac import generate

    return elastic_problem_from(generate.voronoi_lattice(generate.rectangle(SIDE, SIDE), spacing, seed=1))


def elastic_problem_from(lat: Any) -> Any:
    """Bottom fixed in u and v, top moved TOP_DISPLACEMENT in v; 2 Gauss points."""
    from latticefrac.constraints import prescribe
    from latticefrac.problem import ElasticMaterial, Problem

    bottom, top = lat.node_set("bottom"), lat.node_set("top")
    sup = prescribe(bottom, 0).merged(prescribe(bottom, 1)).merged(prescribe(top, 1, TOP_DISPLACEMENT))
    return Problem(lat, ElasticMaterial(E_N, E_S), gauss_points=2, supports=sup, loaded=3 * top + 1)


def oofem_read(deck: Path | str) -> Any:
    """OOFEM's EngngModel of ``deck``: read, instantiated, checked and initialised."""
    import oofem

    reader = oofem.OOFEMTXTDataReader(str(deck))
    model = oofem.InstanciateProblem(reader, oofem.problemMode.processor, 0, None, False)
    model.checkProblemConsistency()
    model.init()
    return model


def oofem_displacements(model: Any, n: int) -> np.ndarray:
    """(3n,) displacements (u, v, theta per node; mm, rad) of OOFEM's current step."""
    import oofem

    domain, step = model.giveDomain(1), model.giveCurrentStep()
    total = oofem.ValueModeType.VM_Total
    u = np.empty(3 * n)
    for i in range(n):
        node = domain.giveDofManager(i + 1)
        for k, dof_id in enumerate(peer_oofem.DOF_IDS):
            u[3 * i + k] = node.giveDofWithID(dof_id).giveUnknown(total, step)
    return u


def oofem_elastic_once(problem: Any, workdir: Path | str, name: str) -> tuple[float, float, float, np.ndarray, int]:
    """(deck seconds, read seconds, solve seconds, displacements, equations)."""
    import oofem

    t0 = time.perf_counter()
    deck = peer_oofem.write_deck(problem, workdir, name)
    t_deck = time.perf_counter() - t0
    with stdout_to(Path(workdir) / f"{name}.log"):
        t0 = time.perf_counter()
        model = oofem_read(deck)
        t_read = time.perf_counter() - t0
        t0 = time.perf_counter()
        model.solveYourself()
        t_solve = time.perf_counter() - t0
    u = oofem_displacements(model, problem.lattice.n_nodes)
    neq = model.giveNumberOfDomainEquations(1, oofem.EModelDefaultEquationNumbering())
    del model
    gc.collect()
    return t_deck, t_read, t_solve, u, neq


def ours_elastic_once(problem: Any, solver: str) -> tuple[float, Any]:
    """(seconds, result) of ``elastic.solve(problem, solver, stresses=False)``."""
    from latticefrac import elastic

    t0 = time.perf_counter()
    res = elastic.solve(problem, solver=solver, stresses=False)
    return time.perf_counter() - t0, res


def max_rel(a: np.ndarray, b: np.ndarray) -> float:
    """max over u, v, theta of max |a_k - b_k| / max |b_k|."""
    return max(float(np.abs(a[k::3] - b[k::3]).max() / np.abs(b[k::3]).max()) for k in range(3))


def warm_up() -> dict[str, float]:
    """First calls in this process on tiny problems (Numba cache load, or compile when the cache
    is empty; CHOLMOD and SuperLU set-up): seconds per phase."""
    out = {}
    t0 = time.perf_counter()
    from latticefrac import elastic, fracture, generate  # noqa: F401
    from latticefrac.params import resolve
    from latticefrac.scenes import fracture as F

    out["import"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    lat = generate.voronoi_lattice(generate.rectangle(10.0, 10.0), 1.0, seed=1)
    out["voronoi_lattice"] = time.perf_counter() - t0
    for solver in ("cholmod", "superlu"):
        t0 = time.perf_counter()
        ours_elastic_once(elastic_problem_from(lat), solver)
        out[f"elastic.solve {solver}"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    p = resolve(F.DirectTensionParams, {"width": "10", "height": "10", "steps": "5", "final_displacement": "0.01"})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        list(fracture.run(F.panel_problem(p), solver="cholmod"))
    out["fracture.run cholmod"] = time.perf_counter() - t0
    from latticefrac.warmup import warmup

    # the parallel kernel variants too, which the tiny problems above do not reach: without them
    # the first direct-tension run loaded them and took 0.2-1 s longer than the next two
    out["latticefrac.warmup (every kernel, both variants)"] = warmup()
    return out


def bench_elastic(spacing: float, repeat: int, workdir: Path) -> dict[str, Any]:
    """``repeat`` elastic solves at min_distance ``spacing`` (mm): OOFEM, CHOLMOD and SuperLU in turn."""
    rec: dict[str, Any] = {"spacing": spacing}
    t0 = time.perf_counter()
    problem = elastic_problem(spacing)
    rec["generate_seconds"] = time.perf_counter() - t0
    lat = problem.lattice
    rec.update(nodes=lat.n_nodes, elements=lat.n_elements, free_dofs=lat.n_dofs - len(problem.supports.dofs))
    times: dict[str, list[float]] = {k: [] for k in ("oofem_deck", "oofem_read", "oofem_solve", "cholmod", "superlu")}
    with contention(rec):
        for r in range(repeat):
            td, tr, ts, u_oofem, neq = oofem_elastic_once(problem, workdir, f"elastic_{spacing:g}mm")
            times["oofem_deck"].append(td)
            times["oofem_read"].append(tr)
            times["oofem_solve"].append(ts)
            results = {}
            for solver in ("cholmod", "superlu"):
                t, res = ours_elastic_once(problem, solver)
                times[solver].append(t)
                results[solver] = res
            log(
                f"  {spacing:g} mm, run {r + 1}/{repeat}: OOFEM read {tr:.3g} s, solve {ts:.3g} s; "
                f"CHOLMOD {times['cholmod'][-1]:.3g} s, SuperLU {times['superlu'][-1]:.3g} s"
            )
    rec["oofem_equations"] = int(neq)
    rec["times"] = {k: summary(v) for k, v in times.items()}
    rec["max_rel_diff"] = {s: max_rel(u_oofem, results[s].displacement) for s in results}
    rec["max_rel_diff_cholmod_vs_superlu"] = max_rel(results["cholmod"].displacement, results["superlu"].displacement)
    rec["load"] = {"cholmod": results["cholmod"].load, "superlu": results["superlu"].load}
    return rec


# -------------------------------------------------------------------------- fracture part


OUR_TOLERANCE = 1e-3  # latticefrac's residual_tolerance in the timed runs (DirectTensionParams' default)
CONTROLS = ("displacement", "dissipation", "events")  # fracture.execute(..., control=...) this scene runs


def control_spec(text: str) -> tuple[str, float | None]:
    """(control, residual_tolerance or None for the scene's) of a --controls entry: C or C@TOL.
    ValueError for a control not in ``CONTROLS`` or a tolerance outside (0, 1)."""
    control, _, tolerance = text.strip().partition("@")
    if control not in CONTROLS:
        raise ValueError(f"control {control!r} is not one of {', '.join(CONTROLS)}")
    if not tolerance:
        return control, None
    value = float(tolerance)
    if not 0 < value < 1:
        raise ValueError(f"residual_tolerance of {text!r} must lie in (0, 1), got {value!r}")
    return control, value


def deck_settings(a: argparse.Namespace) -> dict[str, tuple[float, int]]:
    """name -> (rtolf, manrmsteps) of the OOFEM decks that --deck asks for."""
    decks = {"default": (a.rtolf, 1), "matched": (a.matched_rtolf, a.matched_manrmsteps)}
    if a.deck == "both":
        return decks
    return {a.deck: decks[a.deck]}


def fracture_params(overrides: dict[str, str], **more: object) -> Any:
    """``DirectTensionParams`` from the --fracture-param overrides and ``more`` (strings, as on the CLI)."""
    from latticefrac.params import resolve
    from latticefrac.scenes import fracture as F

    return resolve(F.DirectTensionParams, {**overrides, **{k: str(v) for k, v in more.items()}})


def fracture_problem(overrides: dict[str, str], **more: object) -> tuple[Any, Any]:
    """(``DirectTensionParams``, its ``FractureProblem``) from the overrides and ``more``."""
    from latticefrac.scenes import fracture as F

    p = fracture_params(overrides, **more)
    return p, F.panel_problem(p)


REFERENCE_OPTIONS = {"max_iterations": 3000, "stagnation_window": 0}
"""SecantOptions of the reference run besides its tolerance: with the defaults (300 iterations
per attempt, give up after 50 that do not halve the residual) residual_tolerance 1e-6 is not
reached in the step after the peak (0.022 mm), where the residual falls slowly while the crack
runs; it takes about 1260 iterations there. The 1e-6 load at 0.022 mm is 241 N both with and
without reusing the factor; the runs at 1e-3 stop at 289 N."""


def reference_problem(overrides: dict[str, str], tolerance: float) -> Any:
    """The fracture problem with ``residual_tolerance`` ``tolerance`` and ``REFERENCE_OPTIONS``."""
    _, problem = fracture_problem(overrides)
    options = dataclasses.replace(problem.options, residual_tolerance=tolerance, **REFERENCE_OPTIONS)
    return dataclasses.replace(problem, options=options)


def fracture_deck_text(problem: Any, out_path: Path | str, rtolf: float, maxiter: int, manrmsteps: int = 1) -> str:
    """OOFEM deck of a latticefrac FractureProblem: same nodes, elements, supports and targets.
    ``manrmsteps`` k > 0: NRSolver rebuilds the (secant, stiffmode 1) matrix every k-th iteration."""
    num = peer_oofem._num
    lat, mat, law = problem.lattice, problem.material, problem.law
    if problem.gauss_points != 2 or problem.strength_factor is not None or problem.load_pattern is not None:
        raise ValueError("the OOFEM deck covers 2 Gauss points, uniform strength and a unit load pattern only")
    if type(law).__name__ != "ExponentialSoftening":
        raise ValueError(f"the OOFEM deck maps exponential softening only, not {type(law).__name__}")
    if int(manrmsteps) < 1:
        raise ValueError(f"manrmsteps must be >= 1 (0 would freeze the first matrix of each step), got {manrmsteps}")
    e_n, e_s = float(mat.normal_modulus), float(mat.shear_modulus)
    f_t, g_f = float(law.tensile_strength), float(law.fracture_energy)
    targets = np.asarray(problem.targets, dtype=float)
    nsteps = len(targets) + 1  # step 1 is at t = 0 with zero load
    n, m = lat.n_nodes, lat.n_elements

    fixed: dict[int, list[int]] = {}  # component -> node ids, all held at zero
    for dof in problem.fixed.dofs.tolist():
        fixed.setdefault(dof % 3, []).append(dof // 3)
    loaded = np.asarray(problem.loaded_dofs)
    if np.any(loaded % 3 != 1):
        raise ValueError("the OOFEM deck expects the imposed displacement on v dofs")
    sets = [fixed[c] for c in sorted(fixed)] + [(loaded // 3).tolist()]

    lines = [
        str(out_path),
        "latticefrac direct tension against OOFEM latticedamage",
        f"NonLinearStatic nsteps {nsteps} nmodules 0 profileopt 1 controlmode 1 stiffmode 1 deltat 1. "
        f"rtolf {num(rtolf)} maxiter {int(maxiter)} manrmsteps {int(manrmsteps)} lstype 0 smtype 0",
        "domain 2dLattice",
        "OutputManager",
        f"ndofman {n} nelem {m} ncrosssect 1 nmat 1 nbc {len(sets)} nic 0 nltf 2 nset {len(sets)}",
    ]
    lines += [f"node {i + 1} coords 2 {num(x)} {num(y)}" for i, (x, y) in enumerate(lat.nodes)]
    mid = lat.facets.mean(axis=1)
    width = np.linalg.norm(lat.facets[:, 1] - lat.facets[:, 0], axis=1)
    thick = num(lat.thickness)
    lines += [
        f"lattice2D {e + 1} nodes 2 {int(i) + 1} {int(j) + 1} crossSect 1 mat 1 gpCoords 2 "
        f"{num(mid[e, 0])} {num(mid[e, 1])} width {num(width[e])} thick {thick}"
        for e, (i, j) in enumerate(lat.elements)
    ]
    lines.append("LatticeCS 1 material 1")
    lines.append(
        f"latticedamage 1 d 0. talpha 0. e {num(e_n)} a1 {num(e_s / e_n)} a2 1. "
        f"e0 {num(f_t / e_n)} stype 3 wf {num(g_f / f_t)}"
    )
    for k, comp in enumerate(sorted(fixed), start=1):
        lines.append(f"BoundaryCondition {k} loadTimeFunction 1 dofs 1 {peer_oofem.DOF_IDS[comp]} values 1 0. set {k}")
    lines.append(f"BoundaryCondition {len(sets)} loadTimeFunction 2 dofs 1 {DOF_V} values 1 1. set {len(sets)}")
    lines.append("ConstantFunction 1 f(t) 1.")
    times = np.arange(nsteps, dtype=float)
    values = np.concatenate([[0.0], targets])
    lines.append(
        f"PiecewiseLinFunction 2 npoints {nsteps} t {nsteps} "
        + " ".join(num(t) for t in times)
        + f" f(t) {nsteps} "
        + " ".join(num(v) for v in values)
    )
    for k, nodes in enumerate(sets, start=1):
        lines.append(f"Set {k} nodes {len(nodes)} " + " ".join(str(i + 1) for i in nodes))
    return "\n".join(lines) + "\n"


def parse_nrsolver_log(text: str, rtolf: float, maxiter: int) -> list[dict[str, Any]]:
    """Per solution step (in order): iterations, last force errors, converged. A step counts as
    converged when it stopped before maxiter, or at maxiter with every force error <= rtolf."""
    steps: list[dict[str, Any]] = []
    current: dict[str, Any] | None = None
    for line in text.splitlines():
        s = line.strip()
        if s.startswith("Solving") and "step number" in s:
            current = {"errors": None}
        elif s.startswith("NRSolver:") and current is not None:
            parts = s.split()
            if len(parts) > 1 and parts[1].isdigit():
                current["errors"] = [float(x.lstrip("*")) for x in parts[2:] if x.lstrip("*")[:1].isdigit()]
        elif s.startswith("Equilibrium reached") and current is not None:
            its = int(s.split(" in ")[-1].split()[0])
            errs: list[float] = current["errors"] or []
            converged = its < maxiter or (bool(errs) and max(errs) <= rtolf)
            steps.append({"iterations": its, "last_errors": errs, "converged": converged})
            current = None
    return steps


def oofem_element_forces(oofem: Any, domain: Any, step: Any, c: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Internal-force vectors of every element in the global frame, (m, 6): (f_u, f_v, m) at
    node 1 then node 2, N and N mm, rotated from OOFEM's member frame (x from node 1 to 2)."""
    total = oofem.ValueModeType.VM_Total
    local = np.empty((len(c), 6))
    for e in range(len(c)):
        f = oofem.FloatArray()
        domain.giveElement(e + 1).giveCharacteristicVector(f, oofem.CharType.InternalForcesVector, total, step)
        local[e] = list(f)
    out = np.empty_like(local)
    for a in (0, 3):
        out[:, a] = c * local[:, a] - s * local[:, a + 1]
        out[:, a + 1] = s * local[:, a] + c * local[:, a + 1]
        out[:, a + 2] = local[:, a + 2]
    return out


def force_measures(
    element_forces: np.ndarray, element_dofs: np.ndarray, prescribed: tuple[np.ndarray, np.ndarray], n_dofs: int
) -> tuple[float, float, list[float]]:
    """From the element internal forces (m, 6) at a state with no external forces: the load (sum
    at ``prescribed[1]``, the loaded dofs), our convergence measure |r_free| / |f_prescribed|
    (2-norms; prescribed = fixed and loaded dofs) and OOFEM's per dof group (u, v, theta)
    sqrt(sum_free r_g^2 / sum_elements |f_e,g|^2), the element-by-element norm NRSolver uses."""
    fixed, loaded = prescribed
    internal = np.zeros(n_dofs)
    np.add.at(internal, element_dofs.ravel(), element_forces.ravel())
    held = np.zeros(n_dofs, dtype=bool)
    held[fixed] = held[loaded] = True
    scale = np.linalg.norm(internal[held])
    ours = float(np.linalg.norm(internal[~held]) / scale) if scale > 0 else 0.0
    comp = np.arange(n_dofs) % 3
    groups = []
    for k in range(3):
        ebe = float((element_forces[:, [k, k + 3]] ** 2).sum())
        r2 = float((internal[~held & (comp == k)] ** 2).sum())
        groups.append(float(np.sqrt(r2 / ebe)) if ebe > 0 else float(np.sqrt(r2)))
    return float(internal[loaded].sum()), ours, groups


def oofem_fracture_child(deck: str, arrays: str, result_path: str) -> None:
    """Run in a child process with stdout sent to the log: step the deck; after each step read
    every element's internal forces (timed apart) for the load and both convergence measures."""
    import oofem

    a = np.load(arrays)
    nodes, elements, top = a["nodes"], a["elements"], a["top"]
    prescribed = (a["fixed"], a["loaded"])
    res: dict[str, Any] = {}
    t0 = time.perf_counter()
    model = oofem_read(deck)
    res["read_seconds"] = time.perf_counter() - t0
    domain = model.giveDomain(1)
    total = oofem.ValueModeType.VM_Total
    d = nodes[elements[:, 1]] - nodes[elements[:, 0]]
    c, s = (d / np.linalg.norm(d, axis=1)[:, None]).T
    element_dofs = (3 * elements[:, :, None] + np.arange(3)).reshape(-1, 6)

    meta = model.giveMetaStep(1)
    model.initMetaStepAttributes(meta)
    out: dict[str, list[Any]] = {k: [] for k in ("imposed", "load", "step_seconds", "our_measure", "oofem_measure")}
    read_forces = 0.0
    t_all = time.perf_counter()
    for k in range(meta.giveNumberOfSteps()):
        t0 = time.perf_counter()
        model.preInitializeNextStep()
        step = model.giveNextStep()
        model.initializeYourself(step)
        model.solveYourselfAt(step)
        model.updateYourself(step)
        model.terminate(step)
        out["step_seconds"].append(time.perf_counter() - t0)
        t1 = time.perf_counter()
        forces = oofem_element_forces(oofem, domain, step, c, s)
        load, ours, groups = force_measures(forces, element_dofs, prescribed, 3 * len(nodes))
        v = np.mean([domain.giveDofManager(int(i) + 1).giveDofWithID(DOF_V).giveUnknown(total, step) for i in top])
        read_forces += time.perf_counter() - t1
        for key, x in (("imposed", float(v)), ("load", load), ("our_measure", ours), ("oofem_measure", groups)):
            out[key].append(x)
        if k % 10 == 0:
            print(
                f"  OOFEM step {k + 1}/{meta.giveNumberOfSteps()}: v {v:.4g} mm, load {load:.4g} N, "
                f"our measure {ours:.2g}, {time.perf_counter() - t_all:.1f} s",
                file=sys.stderr,
                flush=True,
            )
    res["steps_seconds"] = time.perf_counter() - t_all - read_forces
    res["read_forces_seconds"] = read_forces
    res.update(out)
    res["equations"] = int(model.giveNumberOfDomainEquations(1, oofem.EModelDefaultEquationNumbering()))
    Path(result_path).write_text(json.dumps(res))


def oofem_fracture(
    problem: Any, workdir: Path | str, deck_name: str, rtolf: float, manrmsteps: int, maxiter: int, run: int
) -> dict[str, Any]:
    """One OOFEM run of the deck (in a child process); its record, or {"error": ...}."""
    workdir = Path(workdir)
    name = f"fracture_{deck_name}_{run}"
    deck, log_path, result = workdir / f"{name}.in", workdir / f"{name}.log", workdir / f"{name}.json"
    t0 = time.perf_counter()
    deck.write_text(fracture_deck_text(problem, workdir / f"{name}.out", rtolf, maxiter, manrmsteps))
    t_deck = time.perf_counter() - t0
    lat = problem.lattice
    arrays = workdir / "fracture_arrays.npz"
    loaded = np.asarray(problem.loaded_dofs)
    np.savez(arrays, nodes=lat.nodes, elements=lat.elements, top=loaded // 3, fixed=problem.fixed.dofs, loaded=loaded)
    log_path.write_bytes(b"")
    cmd = [sys.executable, __file__, "--child-oofem-fracture", str(deck), str(arrays), str(result)]
    rec: dict[str, Any] = {"deck_seconds": t_deck, "deck": str(deck), "log": str(log_path)}
    with contention(rec), open(log_path, "wb") as out:
        proc = subprocess.run(cmd, stdout=out, stderr=subprocess.PIPE, text=True)
    text = log_path.read_text(errors="replace")
    rec["returncode"] = proc.returncode
    if proc.returncode != 0 or not result.exists():
        tail = "\n".join((text.strip().splitlines() + proc.stderr.strip().splitlines())[-15:])
        rec["error"] = f"OOFEM child exited with code {proc.returncode}; last output:\n{tail}"
        return rec
    sys.stderr.write("".join(ln + "\n" for ln in proc.stderr.splitlines() if ln.startswith("  OOFEM step")))
    rec.update(json.loads(result.read_text()))
    nr = parse_nrsolver_log(text, rtolf, maxiter)
    rec["iterations"] = [x["iterations"] for x in nr]
    rec["converged"] = [x["converged"] for x in nr]
    rec["log_last_errors"] = [x["last_errors"] for x in nr]
    rec["log_steps_parsed"] = len(nr)
    return rec


def ours_fracture(problem: Any, control: str = "displacement", options: dict[str, Any] | None = None) -> dict[str, Any]:
    """One latticefrac run: ``fracture.execute(problem, "cholmod", control=...)``, per-step lists."""
    from latticefrac import fracture

    rec: dict[str, Any] = {"control": control}
    with warnings.catch_warnings(record=True) as caught, contention(rec):
        warnings.simplefilter("always", fracture.ElementSizeWarning)
        t0 = time.perf_counter()
        steps, _, _ = fracture.execute(problem, "cholmod", control=control, control_options=options or {})
        wall = time.perf_counter() - t0
    rec.update(
        seconds=wall,
        imposed=[s.imposed_displacement for s in steps],
        load=[s.load for s in steps],
        iterations=[s.iterations for s in steps],
        converged=[s.converged for s in steps],
        substeps=[s.substeps for s in steps],
        factorisations=[s.factorisations for s in steps],
        failure=next((s.message for s in steps if not s.converged), ""),
        warnings=[str(w.message)[:200] for w in caught],
    )
    return rec


def curve_stats(imposed: Sequence[float], load: Sequence[float], converged: Sequence[bool]) -> dict[str, Any]:
    """Peak load (N) and the displacement there (mm), the last load, steps and converged steps."""
    loads = np.asarray(load)
    k = int(np.argmax(loads))
    return {
        "peak_load": float(loads[k]),
        "displacement_at_peak": float(imposed[k]),
        "final_load": float(loads[-1]),
        "steps": len(loads),
        "steps_converged": int(np.sum(converged)),
        "all_converged": bool(np.all(converged)),
    }


def against_reference(run: dict[str, Any], ref: dict[str, Any]) -> dict[str, Any]:
    """The curve of ``run`` against the reference's, over the run's converged points within the
    displacement range of the reference's converged steps: max |F - F_ref(u)| / peak of the reference, F_ref
    interpolated linearly at the run's displacements u (a dissipation- or event-controlled run
    has other displacements than the targets), and the part of it that the reference resolves:
    how far F lies outside the loads of the two reference points either side of u (where the
    reference drops steeply from one step to the next, the line between them says little)."""
    done = np.asarray(ref["converged"], dtype=bool)
    u_ref = np.concatenate([[0.0], np.asarray(ref["imposed"])[done]])
    f_ref = np.concatenate([[0.0], np.asarray(ref["load"])[done]])
    u, f = np.asarray(run["imposed"]), np.asarray(run["load"])
    ok = np.asarray(run["converged"], dtype=bool) & (u >= 0) & (u <= u_ref.max())
    if not ok.any():
        return {"points": 0}
    u, f = u[ok], f[ok]
    diff = np.abs(f - np.interp(u, u_ref, f_ref))
    right = np.clip(np.searchsorted(u_ref, u), 1, len(u_ref) - 1)
    low = np.minimum(f_ref[right - 1], f_ref[right])
    high = np.maximum(f_ref[right - 1], f_ref[right])
    outside = np.maximum(0.0, np.maximum(f - high, low - f))
    k = int(np.argmax(diff))
    peak = float(f_ref.max())
    return {
        "points": int(ok.sum()),
        "max_abs_diff_over_ref_peak": float(diff[k] / peak),
        "at_displacement": float(u[k]),
        "mean_abs_diff_over_ref_peak": float(diff.mean() / peak),
        "max_outside_bracket_over_ref_peak": float(outside.max() / peak),
    }


def oofem_curve(run: dict[str, Any]) -> dict[str, list[Any]]:
    """An OOFEM run's curve (``imposed`` mm, ``load`` N, ``converged``) without its t = 0 step;
    every step counts as converged when the log listed fewer steps than the run has."""
    load = list(run["load"][1:])
    same = len(run["converged"]) == len(run["load"])
    return {
        "imposed": list(run["imposed"][1:]),
        "load": load,
        "converged": list(run["converged"][1:]) if same else [True] * len(load),
    }


def compare_curves(ours: dict[str, Any], peer: dict[str, Any]) -> dict[str, Any]:
    """Over the common load steps (same imposed displacement, both converged)."""
    o_u, o_f = np.asarray(ours["imposed"]), np.asarray(ours["load"])
    curve = oofem_curve(peer)
    p_u, p_f, p_ok = (np.asarray(curve[k]) for k in ("imposed", "load", "converged"))
    p_ok = p_ok.astype(bool)
    n = min(len(o_f), len(p_f))
    same = np.isclose(o_u[:n], p_u[:n], rtol=1e-9, atol=1e-12)
    ok = same & np.asarray(ours["converged"][:n], dtype=bool) & p_ok[:n]
    if not ok.any():
        return {"common_steps": 0}
    diff = np.abs(o_f[:n] - p_f[:n])
    diff[~ok] = 0.0
    peak = max(o_f[:n][ok].max(), p_f[:n][ok].max())
    k = int(np.argmax(diff))
    pre = ok & (np.arange(n) <= min(int(np.argmax(o_f[:n])), int(np.argmax(p_f[:n]))))
    return {
        "common_steps": int(ok.sum()),
        "max_abs_diff_over_peak": float(diff.max() / peak),
        "at_displacement": float(o_u[k]),
        "ours_there": float(o_f[k]),
        "oofem_there": float(p_f[k]),
        "pre_peak_max_abs_diff_over_peak": float(diff[pre].max() / peak) if pre.any() else None,
        "mean_abs_diff_over_peak": float(diff[ok].mean() / peak),
        "imposed_mismatch_steps": int((~same).sum()),
    }


def oofem_summary(runs: list[dict[str, Any]], maxiter: int, rtolf: float, manrmsteps: int) -> dict[str, Any]:
    """Deterministic counts of the last run of a deck and the times over all its runs."""
    peer = runs[-1]
    conv = peer["converged"] if len(peer["converged"]) == len(peer["load"]) else [True] * len(peer["load"])
    q = curve_stats(peer["imposed"][1:], peer["load"][1:], conv[1:])
    ours = np.asarray(peer["our_measure"][1:])  # step 1 (t = 0, no load) has no force to measure against
    q.update(
        rtolf=rtolf,
        manrmsteps=manrmsteps,
        total_iterations=int(sum(peer["iterations"])),
        max_step_iterations=int(max(peer["iterations"])),
        steps_at_maxiter=int(sum(i >= maxiter for i in peer["iterations"])),
        log_steps_parsed=peer["log_steps_parsed"],
        steps_above_our_tolerance=int((ours > OUR_TOLERANCE).sum()),
        our_measure_max=float(ours.max()),
        our_measure_median=float(np.median(ours)),
        oofem_measure_max=float(np.max(peer["oofem_measure"][1:])),
        measure_ratio_median=float(np.median(ours / np.maximum(np.max(peer["oofem_measure"][1:], axis=1), 1e-300))),
        equations=peer["equations"],
        load_before=peer["load_before"],
        load_after=peer["load_after"],
        other_cpu_cores=peer["other_cpu_cores"],
        initial_slope=peer["load"][1] / peer["imposed"][1],
    )
    for key in ("steps_seconds", "read_seconds", "deck_seconds", "read_forces_seconds"):
        q[key] = summary([x[key] for x in runs])
    per = [t / i for t, i in zip(peer["step_seconds"], peer["iterations"]) if i > 0]
    q["seconds_per_iteration"] = {"min": min(per), "median": statistics.median(per), "max": max(per)}
    return q


def ours_summary(runs: list[dict[str, Any]]) -> dict[str, Any]:
    """Counts of the last run of a control and the times over all its runs."""
    o = runs[-1]
    q = curve_stats(o["imposed"], o["load"], o["converged"])
    q.update(
        total_iterations=int(sum(o["iterations"])),
        max_step_iterations=int(max(o["iterations"])),
        total_factorisations=int(sum(o["factorisations"])),
        steps_cut=int(sum(k > 1 for k in o["substeps"])),
        seconds=summary([x["seconds"] for x in runs]),
        load_before=o["load_before"],
        load_after=o["load_after"],
        other_cpu_cores=o["other_cpu_cores"],
        initial_slope=o["load"][0] / o["imposed"][0],
        failure=o["failure"],
        warnings=o["warnings"],
    )
    return q


def bench_fracture(
    overrides: dict[str, str],
    repeat: int,
    decks: dict[str, tuple[float, int]],
    maxiter: int,
    controls: list[str],
    reference_tolerance: float,
    workdir: Path,
    band_path: Path | None = None,
) -> dict[str, Any]:
    """The OOFEM decks (name -> (rtolf, manrmsteps)) and latticefrac's controls, ``repeat`` runs of
    each in turn, then latticefrac's fixed-step reference (displacement control,
    ``reference_tolerance``; 0: none); every curve against the refined references' band stored at
    ``band_path`` (``bench_reference.py``), when it holds this scene."""
    p, problem = fracture_problem(overrides)
    lat = problem.lattice
    fields: tuple[str, ...] = ("width", "height", "min_distance", "normal_modulus", "shear_modulus")
    fields += ("tensile_strength", "fracture_energy", "law", "opening", "final_displacement", "steps")
    fields += ("top_platen", "teeth")
    rec = {
        "params": {k: getattr(getattr(p, k), "value", getattr(p, k)) for k in fields},  # enums as their names
        "nodes": lat.n_nodes,
        "elements": lat.n_elements,
        "free_dofs": lat.n_dofs - len(problem.fixed.dofs) - len(problem.loaded_dofs),
        "decks": {k: {"rtolf": r, "manrmsteps": s} for k, (r, s) in decks.items()},
        "maxiter": maxiter,
        "repeat": repeat,
        "oofem_runs": {k: [] for k in decks},
        "ours_runs": {c: [] for c in controls},
    }
    with contention(rec):
        for r in range(repeat):
            for name, (rtolf, manrmsteps) in decks.items():
                log(f"fracture run {r + 1}/{repeat}: OOFEM, {name} deck (rtolf {rtolf:g}, manrmsteps {manrmsteps})")
                peer = oofem_fracture(problem, workdir, name, rtolf, manrmsteps, maxiter, r)
                rec["oofem_runs"][name].append(peer)
                if "error" in peer:
                    log(peer["error"])
                else:
                    above = sum(x > OUR_TOLERANCE for x in peer["our_measure"][1:])
                    log(
                        f"  OOFEM: {peer['steps_seconds']:.3g} s stepping, {sum(peer['iterations'])} iterations, "
                        f"{above} steps above our {OUR_TOLERANCE:g}"
                    )
            for spec in controls:
                control, tolerance = control_spec(spec)
                log(f"fracture run {r + 1}/{repeat}: latticefrac, control {spec}")
                run_problem = problem
                if tolerance is not None:
                    run_problem = dataclasses.replace(
                        problem, options=dataclasses.replace(problem.options, residual_tolerance=tolerance)
                    )
                options = fracture_params(overrides, control=control).control_options()
                ours = ours_fracture(run_problem, control, options)
                rec["ours_runs"][spec].append(ours)
                log(
                    f"  latticefrac: {ours['seconds']:.3g} s, {sum(ours['iterations'])} iterations, "
                    f"{sum(ours['factorisations'])} factorisations, {len(ours['load'])} steps"
                )
    ref = None
    if reference_tolerance > 0:
        log(f"fracture reference: latticefrac, displacement control, residual_tolerance {reference_tolerance:g}")
        ref = ours_fracture(reference_problem(overrides, reference_tolerance))
        rec["reference"] = {"residual_tolerance": reference_tolerance, **REFERENCE_OPTIONS, **ours_summary([ref])}
        rec["reference"]["targets"] = len(problem.targets)
        rec["reference_curve"] = {k: ref[k] for k in ("imposed", "load", "converged")}
    rec["oofem"], rec["ours"], rec["agreement"] = {}, {}, {}
    for name, runs in rec["oofem_runs"].items():
        ok = [x for x in runs if "error" not in x]
        if ok:
            rec["oofem"][name] = oofem_summary(ok, maxiter, *decks[name])
            if "displacement" in controls:
                rec["agreement"][name] = compare_curves(rec["ours_runs"]["displacement"][-1], ok[-1])
    for control, runs in rec["ours_runs"].items():
        rec["ours"][control] = ours_summary(runs)
        if ref is not None:
            rec["ours"][control]["against_reference"] = against_reference(runs[-1], ref)
    measure_against_band(rec, band_path)
    return rec


def measure_against_band(rec: dict[str, Any], band_path: Path | None) -> None:
    """Every curve of the fracture record ``rec`` (its summaries ``oofem`` and ``ours`` made)
    against the band of refined references stored at ``band_path``, when it holds this scene:
    ``rec["band"]`` and each summary's ``against_band``."""
    band = stored_band(band_path, rec["params"])
    rec.pop("band", None)
    if band is None:
        return
    rec["band"] = {"source": str(band_path), **band[1]}
    for name, q in rec["oofem"].items():
        ok = [x for x in rec["oofem_runs"][name] if "error" not in x]
        q["against_band"] = band_measure(band[0], oofem_curve(ok[-1]))
    for control, o in rec["ours"].items():
        o["against_band"] = band_measure(band[0], rec["ours_runs"][control][-1])


def stored_band(path: Path | None, params: dict[str, Any]) -> tuple[Any, dict[str, Any]] | None:
    """(``bench_reference.Band``, its summary) of the refined references stored at ``path``, or None
    when there is no such file or it holds another scene (its ``params`` differ from ``params``)."""
    if path is None or not Path(path).exists():
        return None
    from bench_reference import reference_band  # imports this module: only when called

    stored = json.loads(Path(path).read_text())
    if any(stored["params"].get(k) != v for k, v in params.items() if k in stored["params"]):
        log(f"{path} holds another scene: no band")
        return None
    band = reference_band([r["curve"] for r in stored["references"].values()])
    return band, {"references": list(stored["references"]), "commit": stored["machine"]["commit"], **stored["band"]}


def band_measure(band: Any, curve: dict[str, Any]) -> dict[str, Any]:
    """``bench_reference.against_band`` of a curve (``imposed``, ``load``, ``converged``), imported
    here because bench_reference imports this module."""
    from bench_reference import against_band

    return against_band(band, curve)


# ---------------------------------------------------------------------------------- report


def curve_accuracy(f: dict[str, Any]) -> list[str]:
    """The paragraph that says what the curves are measured against: the band of refined
    references (``bench_reference.py``) and the fixed-step reference, where run."""
    out = []
    if "band" in f:
        b = f["band"]
        oofem = "; ".join(
            f"OOFEM {name} deck {q['against_band']['outside_band_over_peak']:.1%} outside it"
            for name, q in f["oofem"].items()
            if q.get("against_band", {}).get("points")
        )
        out += [
            f"Curve accuracy: against the band that latticefrac's step- and tolerance-refined reference runs "
            f"span ({', '.join(b['references'])}, TOL@STEPS, displacement control; `bench_reference.py`, "
            f"stored by commit {b['commit']}; up to {b['max_width_over_peak']:.1%} of the peak wide, at "
            f"{b['at_displacement'] * 1e3:.4g} um, where the crack path bifurcates): outside the band = max over "
            "a run's converged points of how far F lies outside the references' loads at its u, over their peak"
            + (f" ({oofem}; the damage models differ)." if oofem else "."),
            "",
        ]
    ref = f.get("reference")
    if ref:
        out += [
            f"Fixed-step reference: latticefrac, displacement control, residual_tolerance {ref['residual_tolerance']:g} "
            f"(max_iterations {ref['max_iterations']}, stagnation_window {ref['stagnation_window']}), the same "
            f"steps, {ref['steps_converged']} of {ref['targets']} converged"
            + (f" (it stopped: {ref['failure']})" if ref["failure"] else "")
            + f": peak {ref['peak_load']:.4g} N at {ref['displacement_at_peak'] * 1e3:.4g} um, "
            f"{ref['total_iterations']} iterations, {ref['steps_cut']} steps cut, {fmt(ref['seconds'])}. In full 1 um "
            "steps it drops after the peak onto a more damaged branch than refined steps do (bench_reference.py), "
            "so its curve error measures the step, not the control. Curve error: max |F - F_ref(u)| / F_ref peak.",
            "",
        ]
    return out


def tables(result: dict[str, Any], command: str) -> str:
    """The README section (Markdown) of a result; ``command`` regenerates it."""
    m = result["machine"]
    out = [
        "## OOFEM side by side (`bench_oofem.py`)",
        "",
        "The peer code OOFEM (PyPI wheel `oofem`, `lattice2D` element; see "
        "tests/peer_oofem.py) and latticefrac in one run, on the same lattices and load steps: elastic "
        "solves at three sizes, and the 100 mm direct-tension fracture run. The script's docstring gives "
        "every setting.",
        "",
        f"Regenerate: `{command}`",
        "",
        machine_line(m, with_load=False)
        + f" Load average {result['load_before']} before, {result['load_after']} after; whole run "
        f"{result['wall_seconds']:.0f} s. Times are min / median. OOFEM runs single-threaded; latticefrac "
        f"runs its Numba kernels on {m['numba_threads']} threads and CHOLMOD on one BLAS thread below "
        f"{m.get('cholmod_single_thread_blas_below') or '?'} unknowns (all sizes here); "
        '"others" is the CPU (cores) that other processes used during that part, averaged over its '
        "wall time: on 2 cores, anything above ~0.5 slows both codes.",
        "",
    ]

    w = result["warm_up"]
    out += [
        "JIT warm-up (first calls in the process on tiny problems, not in the timings below): "
        + ", ".join(f"{k} {secs(x)}" for k, x in w.items())
        + ".",
        "",
    ]

    rows = result["elastic"]
    if rows:
        rep = len(next(iter(rows))["times"]["oofem_solve"]["runs"])
        out += [
            "### Elastic solve, 100 x 100 mm Voronoi lattice",
            "",
            f"Bottom fixed in u and v, top moved {TOP_DISPLACEMENT} mm in v; E_n 30 GPa, E_s 9 GPa, 2 Gauss "
            f"points; {rep} runs each, OOFEM / CHOLMOD / SuperLU in turn. OOFEM solve = `solveYourself` "
            "(Sloan renumbering, assembly, skyline LDL^T, output); read = parse + instantiate + init. "
            "latticefrac = `elastic.solve(problem, solver, stresses=False)`: model build + assembly + "
            "factorisation + solve + reactions. Ratios use the medians. Max rel. diff: max over u, v, theta "
            "of max |u_OOFEM - u_ours| / max |u_ours|.",
            "",
            "| min_distance | nodes | elements | equations | OOFEM deck write | OOFEM read | OOFEM solve "
            "| latticefrac CHOLMOD | latticefrac SuperLU | OOFEM solve / CHOLMOD | OOFEM solve / SuperLU "
            "| max rel. diff (CHOLMOD, SuperLU) | load avg | others |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
        ]
        for r in rows:
            t = r["times"]
            out.append(
                f"| {r['spacing']:g} mm | {r['nodes']} | {r['elements']} | {r['oofem_equations']} | "
                f"{fmt(t['oofem_deck'])} | {fmt(t['oofem_read'])} | {fmt(t['oofem_solve'])} | "
                f"{fmt(t['cholmod'])} | {fmt(t['superlu'])} | {ratio(t['oofem_solve'], t['cholmod'])} | "
                f"{ratio(t['oofem_solve'], t['superlu'])} | {r['max_rel_diff']['cholmod']:.1e}, "
                f"{r['max_rel_diff']['superlu']:.1e} | {r['load_before'][0]:.1f} -> "
                f"{r['load_after'][0]:.1f} | {r['other_cpu_cores']:.2f} |"
            )
        out.append("")

    f = result.get("fracture")
    if f:
        out += fracture_tables(f)
    return "\n".join(out).rstrip()


def fracture_tables(f: dict[str, Any]) -> list[str]:
    """The Markdown of the fracture part: settings, both convergence criteria, OOFEM per deck,
    latticefrac per control against the reference, the ratios."""
    p = f["params"]
    out = [
        "### Direct-tension fracture run",
        "",
        f"{p['width']:g} x {p['height']:g} mm, min_distance {p['min_distance']:g} mm ({f['nodes']} nodes, "
        f"{f['elements']} elements, {f['free_dofs']} free dofs), E_n {p['normal_modulus']:g} MPa, "
        f"E_s {p['shear_modulus']:g} MPa, f_t {p['tensile_strength']:g} MPa, {p['law']} softening "
        f"G_f {p['fracture_energy']:g} N/mm, {p['steps']} steps to {p['final_displacement']:g} mm, "
        "bottom fixed in u and v, top moved in v and held in u. latticefrac: `fracture.execute(problem, "
        '"cholmod", control=...)` (model build included). OOFEM: `latticedamage stype 3`, `NonLinearStatic '
        f"controlmode 1 stiffmode 1 rtolf .. manrmsteps .. maxiter {f['maxiter']}` (secant matrix rebuilt "
        "every manrmsteps-th iteration); its wall time is the stepping alone (reading the deck and the "
        f"forces apart). Whole part: load avg {f['load_before'][0]:.1f} -> {f['load_after'][0]:.1f}, others "
        f"{f['other_cpu_cores']:.2f} cores; {f['repeat']} run(s) of each.",
        "",
    ]
    para(
        out,
        "Convergence criteria. latticefrac: |r_free| / |f_prescribed| <= residual_tolerance "
        f"({OUR_TOLERANCE:g}), the 2-norm of the out-of-balance force at the free dofs (forces and moments "
        "together) over the 2-norm of the forces at the prescribed dofs (the reactions at the fixed and "
        "the loaded dofs), with the secant moduli updated from the latest openings. OOFEM (NRSolver, "
        "`rtolf`): for each dof group g (u, v, rotation) separately, sqrt(sum over the free dofs of "
        "group g of r^2 / (|R_g|^2 + sum over the elements of |f_e,g|^2)) <= rtolf, R the external "
        "load (zero here: the load is an imposed displacement) and f_e the element internal-force "
        "vectors: an element-by-element norm, in which every member force counts once at each of its "
        "ends over the whole lattice, far above the reactions at the edges. The same internal forces "
        "give both: after each OOFEM step the script reads every element's internal-force vector "
        "and evaluates our measure on OOFEM's converged state (and OOFEM's own, as a check of the "
        "log). The matched deck tightens rtolf until every OOFEM step also meets our "
        f"{OUR_TOLERANCE:g}.",
    )
    out += [
        "| OOFEM deck | rtolf | manrmsteps | wall (stepping) | total iterations | most in a step "
        f"| steps above our {OUR_TOLERANCE:g} | our measure: max, median | our / OOFEM measure (median) "
        "| peak load | load avg | others |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, q in f["oofem"].items():
        out.append(
            f"| {name} | {q['rtolf']:g} | {q['manrmsteps']} | {fmt(q['steps_seconds'])} | {q['total_iterations']} "
            f"| {q['max_step_iterations']} | {q['steps_above_our_tolerance']} / {q['steps']} | "
            f"{q['our_measure_max']:.2g}, {q['our_measure_median']:.2g} | {q['measure_ratio_median']:.2g} | "
            f"{q['peak_load']:.4g} N | {q['load_before'][0]:.1f} -> {q['load_after'][0]:.1f} "
            f"| {q['other_cpu_cores']:.2f} |"
        )
    for name, runs in f["oofem_runs"].items():
        if name not in f["oofem"]:
            out.append(f"| {name} | failed: {runs[-1]['error'].splitlines()[0]} |")
    out += curve_accuracy(f)
    out += [
        "| latticefrac control | wall | steps converged | steps cut | total iterations | factorisations "
        "| outside the band (at um) | curve error against the fixed-step reference (at um) | peak load "
        "| load avg | others |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for control, o in f["ours"].items():
        dev, ob = o.get("against_reference", {}), o.get("against_band", {})
        err, off = "-", "-"
        if dev.get("points"):
            err = f"{dev['max_abs_diff_over_ref_peak']:.2%} ({dev['at_displacement'] * 1e3:.4g})"
        if ob.get("points"):
            off = f"{ob['outside_band_over_peak']:.2%} ({ob['at_displacement'] * 1e3:.4g})"
        out.append(
            f"| {control} | {fmt(o['seconds'])} | {o['steps_converged']} / {o['steps']} | {o['steps_cut']} "
            f"| {o['total_iterations']} "
            f"| {o['total_factorisations']} | {off} | {err} | {o['peak_load']:.4g} N | "
            f"{o['load_before'][0]:.1f} -> {o['load_after'][0]:.1f} | {o['other_cpu_cores']:.2f} |"
        )
    out.append("")
    if f["oofem"] and f["ours"]:
        out += [
            "Time ratios OOFEM stepping / latticefrac (medians):",
            "",
            "| OOFEM deck | " + " | ".join(f"latticefrac {c}" for c in f["ours"]) + " |",
            "|---|" + "---|" * len(f["ours"]),
        ]
        for name, q in f["oofem"].items():
            cells = [ratio(q["steps_seconds"], o["seconds"]) for o in f["ours"].values()]
            out.append(f"| {name} | " + " | ".join(cells) + " |")
        out.append("")
    key, what = (
        ("against_band", "outside_band_over_peak")
        if "band" in f
        else ("against_reference", "max_abs_diff_over_ref_peak")
    )
    name = "the refined references' band" if "band" in f else "the fixed-step reference"
    accurate = {c: o for c, o in f["ours"].items() if o.get(key, {}).get("points") and o[key][what] <= 0.01}
    if accurate:
        best = min(accurate, key=lambda c: accurate[c]["seconds"]["median"])
        para(out, f"Fastest latticefrac control with its curve within 1 % of the peak of {name}: {best}.")
    else:
        para(out, f"No latticefrac control kept its curve within 1 % of the peak of {name}.")
    for name, a in f["agreement"].items():
        if a.get("common_steps"):
            para(
                out,
                f"OOFEM ({name} deck) against latticefrac (displacement control) over the "
                f"{a['common_steps']} common converged steps: max |F_OOFEM - F_ours| / peak = "
                f"{a['max_abs_diff_over_peak']:.3g} (at {a['at_displacement'] * 1e3:.4g} um), mean "
                f"{a['mean_abs_diff_over_peak']:.3g}. The damage models differ (OOFEM: one scalar damage per "
                "element, elliptic normal/shear criterion at one point; latticefrac: per Gauss point, "
                "tension only, eqs. 22-23), so the curves agree only approximately.",
            )
    for name, q in f["oofem"].items():
        sp = q["seconds_per_iteration"]
        para(
            out,
            f"OOFEM {name} deck: initial slope {q['initial_slope'] * 1e-3:.4g} N/um, seconds per iteration "
            f"{sp['min']:.2g} to {sp['max']:.2g} (median {sp['median']:.2g}), deck read {fmt(q['read_seconds'])}, "
            f"forces read {fmt(q['read_forces_seconds'])}"
            + (
                f'; maxiter hit in {q["steps_at_maxiter"]} steps ("Equilibrium reached" is printed anyway; they '
                "count as converged only if their last force errors were below rtolf)"
                if q["steps_at_maxiter"]
                else ""
            )
            + ".",
        )
    for control, o in f["ours"].items():
        per = o["seconds"]["median"] / o["total_iterations"] if o["total_iterations"] else None
        para(
            out,
            f"latticefrac {control}: initial slope {o['initial_slope'] * 1e-3:.4g} N/um"
            + (f", on average {per:.2g} s per secant iteration (median run)" if per else "")
            + ".",
        )
    if "default" in f["oofem"]:
        slope, (ref_f, ref_u) = f["oofem"]["default"]["initial_slope"], PEERS_MD_PEAK
        para(
            out,
            f"peers.md quotes a peak of {ref_f:g} N at {ref_u * 1e3:g} um for this run (302 iterations, 26 s); "
            f"the elastic line of both codes here gives only {slope * ref_u:.0f} N at {ref_u * 1e3:g} um (damage "
            "only lowers it), so that figure cannot come from this deck; peers.md does not record the deck it used.",
        )
    for control, o in f["ours"].items():
        if o["failure"]:
            para(out, f"latticefrac ({control}) stopped: {o['failure']}")
        if o["warnings"]:
            para(out, f"latticefrac ({control}) warned: {o['warnings'][0]}")
    return out


def para(out: list[str], text: str) -> None:
    """Append a paragraph (Markdown needs the blank line)."""
    out += [text, ""]


def write_readme(section: str) -> None:
    """Put ``section`` between the bench_oofem markers of benchmarks/README.md."""
    write_readme_section("bench_oofem", section)


def main() -> None:
    """The command line (module docstring)."""
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--sizes", default="2,1,0.5", help="min_distance of the elastic lattices, mm")
    p.add_argument("--repeat", type=int, default=3, help="runs of each elastic solve")
    p.add_argument("--fracture-repeat", type=int, default=2, help="runs of each fracture run")
    p.add_argument("--deck", choices=("default", "matched", "both"), default="both", help="OOFEM fracture decks")
    p.add_argument("--rtolf", type=float, default=1e-3, help="OOFEM NRSolver rtolf of the default deck")
    p.add_argument(
        "--matched-rtolf", type=float, default=1.4e-4, help="rtolf of the matched deck (meets our 1e-3 every step)"
    )
    p.add_argument("--matched-manrmsteps", type=int, default=5, help="manrmsteps of the matched deck")
    p.add_argument(
        "--controls",
        default="displacement,displacement@3e-3,dissipation",
        help=f"latticefrac fracture controls, comma-separated, of {', '.join(CONTROLS)}; C@TOL: at residual_tolerance "
        "TOL (e.g. displacement@3e-3)",
    )
    p.add_argument(
        "--reference-tolerance",
        type=float,
        default=0.0,
        help="residual_tolerance of a fixed-step reference run (displacement control, same steps; 0: none, "
        "the curves are measured against --band)",
    )
    p.add_argument(
        "--band",
        default=str(RESULTS / "reference.json"),
        help="bench_reference.py's result: the band of step- and tolerance-refined references ('' for none)",
    )
    p.add_argument("--maxiter", type=int, default=1000, help="OOFEM NRSolver iterations per step (maxiter)")
    p.add_argument("--no-fracture", action="store_true")
    p.add_argument(
        "--fracture-param",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a DirectTensionParams field (quick looks only)",
    )
    p.add_argument(
        "--wait-idle",
        type=float,
        default=0,
        metavar="SECONDS",
        help="before each part, wait up to this long for other processes to go quiet",
    )
    p.add_argument("--keep", metavar="DIR", help="write decks and logs here and keep them")
    p.add_argument("--json", metavar="PATH", help="also write the full result as JSON")
    p.add_argument("--no-readme", action="store_true", help="do not refresh benchmarks/README.md")
    p.add_argument(
        "--from-json",
        type=Path,
        metavar="PATH",
        help="run nothing: rewrite the section from a stored --json result, its curves measured again against --band",
    )
    p.add_argument("--child-oofem-fracture", nargs=3, help=argparse.SUPPRESS)
    a = p.parse_args()
    if a.child_oofem_fracture:
        oofem_fracture_child(*a.child_oofem_fracture)
        return
    if a.from_json:
        stored = json.loads(a.from_json.read_text())
        if "fracture" in stored:
            measure_against_band(stored["fracture"], Path(a.band) if a.band else None)
        section = tables(stored, stored.get("command", ".venv/bin/python benchmarks/bench_oofem.py"))
        print(section)
        write_json(a.from_json, stored)
        if not a.no_readme:
            write_readme(section)
        return

    shown, skip = [], False
    for x in sys.argv[1:]:  # the command that regenerates the table, less where the output goes
        if skip or x == "--no-readme" or x.startswith(("--json=", "--keep=")):
            skip = False
            continue
        if x in ("--json", "--keep"):
            skip = True
            continue
        shown.append(shlex.quote(x))
    command = " ".join([".venv/bin/python benchmarks/bench_oofem.py", *shown])
    overrides = dict(x.split("=", 1) for x in a.fracture_param)
    decks = deck_settings(a)
    controls = [c.strip() for c in a.controls.split(",") if c.strip()]
    try:
        [control_spec(c) for c in controls]
    except ValueError as exc:
        p.error(f"--controls takes some of {', '.join(CONTROLS)}, each optionally @TOL: {exc}")
    if not controls:
        p.error(f"--controls takes some of {', '.join(CONTROLS)}, got {a.controls!r}")
    result = {"sizes": a.sizes}
    with contextlib.ExitStack() as stack:
        workdir = (
            Path(a.keep) if a.keep else Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="bench_oofem_")))
        )
        workdir.mkdir(parents=True, exist_ok=True)
        with contention(result):
            result["machine"] = machine(extra_packages=("oofem",))
            log("JIT warm-up")
            result["warm_up"] = warm_up()
            result["elastic"] = []
            for spacing in [float(x) for x in a.sizes.split(",") if x]:
                wait_idle(a.wait_idle)
                log(f"elastic, min_distance {spacing:g} mm")
                result["elastic"].append(bench_elastic(spacing, a.repeat, workdir))
            if not a.no_fracture:
                wait_idle(a.wait_idle)
                result["fracture"] = bench_fracture(
                    overrides,
                    a.fracture_repeat,
                    decks,
                    a.maxiter,
                    controls,
                    a.reference_tolerance,
                    workdir,
                    Path(a.band) if a.band else None,
                )
    result["command"] = command
    section = tables(result, command)
    print(section)
    if a.json:
        write_json(a.json, result)
    if not a.no_readme:
        write_readme(section)


if __name__ == "__main__":
    main()
