"""A bond's stress: von Mises on a circular contact, from the forces and moments the truss gives it.

The paper computes "connection stress" "assuming a circular contact with
radius 0.5" (section 3); ``core.truss`` and ``core.lattice_truss`` both
call this. Engine-free.
"""
from __future__ import annotations

import math

import numpy as np


def contact_stress(axial, shear, bending, torsion, radius: float) -> np.ndarray:
    """Von Mises stress on a circular contact of radius a from its forces and moments.

    sigma = |N| / A + |M_b| a / I and tau = |V| / A + |T| a / J_p, with
    A = pi a^2, I = pi a^4 / 4, J_p = pi a^4 / 2; stress = sqrt(sigma^2 + 3 tau^2).

    Args:
        axial, shear: (m,) forces N and V, in weights.
        bending, torsion: (m,) moments M_b and T, in weight x sphere radius.
        radius: contact radius a, in sphere radii.

    Returns:
        (m,) stress, in weight / sphere radius^2.
    """
    a = radius
    area, inertia, polar = math.pi * a * a, math.pi * a ** 4 / 4, math.pi * a ** 4 / 2
    sigma = np.abs(axial) / area + np.abs(bending) * a / inertia
    tau = np.abs(shear) / area + np.abs(torsion) * a / polar
    return np.sqrt(sigma ** 2 + 3 * tau ** 2)
