"""Exceptions with messages that name the offending field and value."""


class LatticeFracError(Exception):
    """Base class of every error latticefrac raises on purpose."""


class InputError(LatticeFracError, ValueError):
    """A parameter or input array is invalid. The message names the field and the value."""


class GeometryError(LatticeFracError, ValueError):
    """The particle geometry is degenerate (duplicate points, zero-length members or facets,
    particles not connected to the rest)."""


class UnderConstrainedError(LatticeFracError):
    """The supports leave a rigid-body motion free, or a particle cluster is floating."""


class SolverError(LatticeFracError):
    """A linear solve failed (not positive definite, no convergence)."""
