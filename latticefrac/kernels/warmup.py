"""Compile every kernel once on tiny inputs of the production dtypes."""

import time


def warmup() -> float:
    """Compile (or load from Numba's on-disk cache) all kernels; returns the seconds taken."""
    import numpy as np

    from latticefrac import static
    from latticefrac.constraints import prescribe
    from latticefrac.generate import square_lattice
    from latticefrac.problem import Problem

    t0 = time.perf_counter()
    lattice = square_lattice(1.0, 1.0, 1, 1)
    bottom = lattice.node_sets["bottom"]
    supports = prescribe(bottom, 0).merged(prescribe(bottom, 1)).merged(prescribe(lattice.node_sets["top"], 1, 0.1))
    problem = Problem(lattice, supports=supports)
    model = static.build_model(problem)
    model.assemble(secant_ratio=np.ones((lattice.n_elements, 2)))
    static.solve(problem, solver="superlu", model=model)
    return time.perf_counter() - t0
