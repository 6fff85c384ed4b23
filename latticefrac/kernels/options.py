"""Decorator options for every kernel, in one place."""

import numba

SERIAL = dict(cache=True, nogil=True, fastmath=False)
PARALLEL = dict(cache=True, nogil=True, fastmath=False, parallel=True)

njit_serial = numba.njit(**SERIAL)
njit_parallel = numba.njit(**PARALLEL)
