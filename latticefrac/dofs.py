"""Dof numbering 3 i + (u, v, theta) and the rigid-body modes."""

from __future__ import annotations

import numpy as np

U, V, THETA = 0, 1, 2
DOF_NAMES = ("u", "v", "theta")


def dof(node, component) -> np.ndarray:
    """Global dof index of (node, component); component 0 u, 1 v, 2 theta."""
    return 3 * np.asarray(node, dtype=np.int64) + component


def rigid_body_modes(nodes: np.ndarray, center: np.ndarray | None = None) -> np.ndarray:
    """(3 n, 3): x translation, y translation, in-plane rotation (u = -y, v = x, theta = 1)
    about ``center`` (the centroid by default, which keeps the three columns well scaled)."""
    n = len(nodes)
    c = nodes.mean(axis=0) if center is None else center
    modes = np.zeros((3 * n, 3))
    modes[0::3, 0] = 1.0
    modes[1::3, 1] = 1.0
    modes[0::3, 2] = -(nodes[:, 1] - c[1])
    modes[1::3, 2] = nodes[:, 0] - c[0]
    modes[2::3, 2] = 1.0
    return modes
