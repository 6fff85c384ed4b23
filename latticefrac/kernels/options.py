"""Decorator options for every kernel, in one place.

Parallel kernels are compiled lazily in two variants from the same source: a ``prange``
parallel one, and a serial one for small inputs. Waking the thread pool costs little on an
idle machine but up to a scheduler time slice (about 4 ms measured here) per call when another
process holds a core, which made a 757-particle fracture run 9x slower on 2 threads than on 1;
below ``PARALLEL_MIN_WORK`` loop iterations the serial variant runs.
"""

import types

import numba

SERIAL = dict(cache=True, nogil=True, fastmath=False)
PARALLEL = dict(cache=True, nogil=True, fastmath=False, parallel=True)
PARALLEL_MIN_WORK = 50_000

njit_serial = numba.njit(**SERIAL)


class DualKernel:
    """A kernel with a parallel and a serial variant; ``select(work)`` picks one."""

    def __init__(self, fn):
        self.__name__ = fn.__name__
        self.__doc__ = fn.__doc__
        self.parallel = numba.njit(**PARALLEL)(fn)
        # a distinct qualified name keeps the two variants apart in Numba's on-disk cache
        twin = types.FunctionType(fn.__code__, fn.__globals__, fn.__name__ + "_serial", fn.__defaults__, fn.__closure__)
        twin.__qualname__ = fn.__qualname__ + "_serial"
        twin.__module__ = fn.__module__
        self.serial = numba.njit(**SERIAL)(twin)

    def select(self, work: int):
        if work >= PARALLEL_MIN_WORK and numba.get_num_threads() > 1:
            return self.parallel
        return self.serial

    def __call__(self, *args):
        return self.parallel(*args)


def njit_parallel(fn):
    return DualKernel(fn)
