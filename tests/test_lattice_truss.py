"""The cube module's truss against hand statics.

A module weighs W = 3.1 sphere weights (cube.MASS), edge a = 2.4. What is
checked is what equilibrium fixes whatever the stiffnesses: a bond's
resultant force and moment, and the forces of the bars a cut crosses.
Tolerance: 1e-6 relative.
"""

import math

import numpy as np
import pytest

from rb_bullet.core import cube
from rb_bullet.core.lattice_truss import BARS, CORNERS, CubeTrussParams, face_corners, solve

W, A = cube.MASS, cube.EDGE
PX, MX, PZ, MZ = 0, 1, 4, 5   # face indices: +x, -x, +z, -z
ENV = None


def close(x, y):
    return np.allclose(x, y, rtol=1e-6, atol=1e-6 * W)


def test_the_geometry():
    assert len(BARS) == 28 and W == pytest.approx(3.1) and A == pytest.approx(2.4)
    assert face_corners(MZ).tolist() == [0, 1, 2, 3] and face_corners(PX).tolist() == [1, 3, 5, 7]


def test_one_module_on_the_ground():
    r = solve([(0, 0, 0)], [(0, MZ, ENV)])
    # the ground carries the weight: N = -W (compression), no shear, no moment; each corner W/4 up
    assert close(r.axial, [-W]) and close(r.shear, [0]) and close(r.bending, [0]) and close(r.torsion, [0])
    assert close(r.link_force[0, :, 2], [W / 4] * 4)
    # face stress: sigma = W / a^2 alone
    assert close(r.bond_stress, [W / A**2]) and r.peak_stress == pytest.approx(0.538194, rel=1e-5)
    # the cut at mid-height: the 16 bars from a bottom to a top corner hold the top four nodes (W / 2);
    # bar (i, j) pulls its top node toward the bottom by T e_z = T a / L, so sum T a / L = -W / 2
    top = CORNERS[:, 2] > 0
    cross = top[BARS[:, 0]] != top[BARS[:, 1]]
    length = A / 2 * np.linalg.norm(CORNERS[BARS[:, 1]] - CORNERS[BARS[:, 0]], axis=1)
    assert cross.sum() == 16
    assert close((r.bar_force[0, cross] * A / length[cross]).sum(), -W / 2)
    assert r.sensed_force[0] == pytest.approx(np.abs(r.bar_force[0]).max())


def test_a_stack_of_two_carries_twice_at_the_ground():
    r = solve([(0, 0, 0), (0, 0, 1)], [(0, MZ, ENV), (0, PZ, 1)])
    assert close(r.axial, [-2 * W, -W])
    assert close(r.bond_stress, [2 * W / A**2, W / A**2])
    assert r.sensed_force[0] > r.sensed_force[1]


def test_two_module_cantilever_from_a_wall():
    # module 0 on a wall at its -x face, module 1 beyond it: the root carries shear 2W and the moment
    # W (a/2) + W (3a/2) = 2 W a; the joint between them W and W a / 2
    r = solve([(0, 0, 0), (1, 0, 0)], [(0, MX, ENV), (0, PX, 1)])
    assert close(r.axial, [0, 0]) and close(r.shear, [2 * W, W])
    assert close(r.bending, [2 * W * A, W * A / 2]) and close(r.torsion, [0, 0])
    # the root's links: 2 W a = 2 T a with +-T at the top and bottom corners (y-mirror symmetry): T = W;
    # the wall pulls the top corners toward it (-x) and pushes the bottom ones away (+x)
    x = r.link_force[0, :, 0]
    z = CORNERS[face_corners(MX), 2]
    assert close(x[z > 0], [-W, -W]) and close(x[z < 0], [W, W])
    # face stress: sigma = 6 M / a^3, tau = V / a^2: root (W / a^2) sqrt(12^2 + 3 * 2^2), joint sqrt(3^2 + 3)
    assert close(r.bond_stress, [math.sqrt(156) * W / A**2, math.sqrt(12) * W / A**2])
    assert r.bond_stress[0] == pytest.approx(6.722046, rel=1e-6)


def test_the_root_modules_bars_carry_the_moment_at_a_cut():
    # cut module 0 at its middle (x = 0): what lies beyond (its 4 outer nodes, W/2 at x = a/2, and
    # module 1, W at x = a) hangs on the 16 bars from an inner to an outer corner: they lift it by 3W/2
    # and balance its moment about the cut's axis (y, through the origin), W/2 a/2 + W a = 5 W a / 4
    r = solve([(0, 0, 0), (1, 0, 0)], [(0, MX, ENV), (0, PX, 1)])
    pos = A / 2 * CORNERS
    outer = CORNERS[:, 0] > 0
    cut = [b for b, (i, j) in enumerate(BARS) if outer[i] != outer[j]]
    lift, moment = 0.0, 0.0
    for b in cut:
        i, j = BARS[b]
        if not outer[j]:
            i, j = j, i
        e = (pos[j] - pos[i]) / np.linalg.norm(pos[j] - pos[i])
        f = -r.bar_force[0, b] * e          # on the outer node j: tension pulls it toward i
        lift += f[2]
        moment += np.cross(pos[j], f)[1]
    assert len(cut) == 16
    assert lift == pytest.approx(1.5 * W, rel=1e-6)
    assert moment == pytest.approx(-5 * W * A / 4, rel=1e-6)   # the loads' moment is +5Wa/4


def test_the_circle_reading_is_fireant3ds_contact():
    # a circle of radius 0.5 under N = W: sigma = W / (pi 0.25)
    r = solve([(0, 0, 0)], [(0, MZ, ENV)], CubeTrussParams(contact="circle"))
    assert close(r.bond_stress, [W / (math.pi * 0.25)])


def test_mean_reading_and_linearity():
    cells, bonds = [(0, 0, 0), (1, 0, 0)], [(0, MX, ENV), (0, PX, 1)]
    r = solve(cells, bonds)
    m = solve(cells, bonds, CubeTrussParams(sensed="mean"))
    assert close(m.sensed_force, np.abs(r.bar_force).mean(axis=1)) and np.all(m.sensed_force < r.sensed_force)
    double = solve(cells, bonds, CubeTrussParams(weight=2 * W))
    assert close(double.bar_force, 2 * r.bar_force) and close(double.bond_stress, 2 * r.bond_stress)


def test_bad_structures_are_refused():
    with pytest.raises(ValueError, match="no support"):
        solve([(0, 0, 0), (1, 0, 0)], [(0, PX, 1)])
    with pytest.raises(ValueError, match="not face to face"):
        solve([(0, 0, 0), (2, 0, 0)], [(0, MZ, ENV), (0, PX, 1)])
    with pytest.raises(ValueError, match="outside"):
        solve([(0, 0, 0)], [(0, 6, ENV)])
    with pytest.raises(ValueError, match="sensed"):
        CubeTrussParams(sensed="median")
    with pytest.raises(ValueError, match="k_bar"):
        CubeTrussParams(k_bar=0.0)
