"""Rigid-body inertia: uniform primitives, composition, and the physical-validity check.

Every tensor is a (3, 3) array in kg·m², about the body's centre of mass, in its link frame.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Inertial:
    """Mass properties of one link.

    mass: kg.
    com: (3,) centre of mass in the link frame, m.
    inertia: (3, 3) inertia tensor about ``com``, axes of the link frame, kg·m².
    """

    mass: float
    com: np.ndarray
    inertia: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(self, "com", np.asarray(self.com, dtype=float).reshape(3))
        object.__setattr__(self, "inertia", np.asarray(self.inertia, dtype=float).reshape(3, 3))


def box_inertia(mass: float, size: Sequence[float]) -> np.ndarray:
    """(3, 3) tensor of a uniform solid box of ``size`` (x, y, z) m about its centre."""
    x, y, z = (float(s) ** 2 for s in size)
    return mass / 12.0 * np.diag([y + z, x + z, x + y])


def combine(parts: Sequence[Inertial]) -> Inertial:
    """One ``Inertial`` for rigidly joined parts (all expressed in the same link frame)."""
    mass = sum(p.mass for p in parts)
    com = sum(p.mass * p.com for p in parts) / mass
    inertia = np.zeros((3, 3))
    for p in parts:
        d = p.com - com
        # Parallel-axis theorem: shift each part's tensor from its own CoM to the common one.
        inertia += p.inertia + p.mass * (d @ d * np.eye(3) - np.outer(d, d))
    return Inertial(mass, com, inertia)


def physical_violation(inertia: np.ndarray) -> str | None:
    """Why ``inertia`` (3, 3) cannot belong to a rigid body, or ``None`` if it can.

    A rigid body's tensor is symmetric positive definite and its principal moments obey the
    triangle inequality (each is at most the sum of the other two).
    """
    inertia = np.asarray(inertia, dtype=float)
    if not np.allclose(inertia, inertia.T, rtol=0, atol=1e-12):
        return "not symmetric"
    principal = np.linalg.eigvalsh(inertia)
    if principal[0] <= 0:
        return f"not positive definite (principal moments {principal})"
    if principal[2] > principal[0] + principal[1] * (1 + 1e-9):
        return f"principal moments {principal} break the triangle inequality"
    return None
