"""Numba kernels: arrays and scalars in, preallocated arrays out.

Nothing here validates input (that is the Python layer's job) and nothing compiles at import:
``@njit`` compiles lazily on the first call, and ``warmup()`` triggers that on tiny inputs of
the production dtypes (float64, int64). Compiled code is cached on disk (``cache=True``).
"""

from latticefrac.kernels.warmup import warmup

__all__ = ["warmup"]
