"""Bond strength in the engine-free core: the weakest bond breaks first, loose parts, rebuilding, the settle loop.

Hand-made structures (no Bullet: ``pybullet`` is blocked) against hand
statics. Lengths in sphere radii, forces in sphere weights, stresses in
weight per sphere radius squared.
"""
from __future__ import annotations

import math
import sys
from collections import Counter

import numpy as np
import pytest

from rb_bullet.core import bonds, config, truss
from rb_bullet.core.join import BuildResult, settle
from rb_bullet.core.kinematics import OFFSETS, Pose, rot_z
from rb_bullet.core.layout import layout
from rb_bullet.core.structure import Structure


@pytest.fixture(autouse=True)
def no_engine(monkeypatch):
    """Any import of PyBullet during a test fails."""
    for name in ("pybullet", "pybullet_utils", "pybullet_utils.bullet_client"):
        monkeypatch.setitem(sys.modules, name, None)


def _hanging() -> tuple[Structure, int]:
    """Robot 0 flat on the floor; robot 1 flat two radii above, held by one bond over robot 0's sphere 0.

    Robot 1's sphere 2 sits on robot 0's sphere 0; its center lies ARM beyond, outside robot 0.
    Returns the structure and the index of that one bond.
    """
    st = Structure()
    p0 = Pose(np.array([0.0, 0.0, 1.0]), np.eye(3))
    st.add_robot(p0.p, p0.spheres())
    for k, s in enumerate(p0.spheres()):
        st.add_bond((0, k), None, (s[0], s[1], 0.0))
    R = rot_z(-math.pi / 3)  # sphere 2 (at 240 degrees) now points along -x
    c1 = p0.spheres()[0] + np.array([0.0, 0.0, 2.0]) - R @ OFFSETS[2]
    p1 = Pose(c1, R)
    st.add_robot(p1.p, p1.spheres())
    i = st.add_bond((1, 2), (0, 0), 0.5 * (p1.spheres()[2] + p0.spheres()[0]))
    return st, i


def test_the_bond_a_robot_hangs_from_breaks_first_at_its_hand_stress():
    st, hang = _hanging()
    # by hand: that bond carries robot 1's weight 3 along its axis and the moment 3 x ARM of its offset center
    a = truss.TrussParams().contact_radius
    area, inertia = math.pi * a * a, math.pi * a ** 4 / 4
    hand = 3.0 / area + 3.0 * 1.2 * a / inertia
    res = truss.solve(st)
    assert res.bond_stress[hang] == pytest.approx(hand, rel=0.05)
    assert int(np.argmax(res.bond_stress)) == hang  # the floor bonds share robot 0's load and less moment
    out = bonds.settle(st, 0.5 * hand, truss.TrussParams())
    assert out.broken[0] == st.bonds[hang] and out.stresses[0] == pytest.approx(res.bond_stress[hang])
    assert len(out.broken) == 1 and out.fem.peak_stress <= 0.5 * hand
    assert bonds.loose_parts(out.structure) == [[1]]
    # strong enough: nothing breaks
    assert bonds.settle(st, 1.01 * hand, truss.TrussParams()).broken == []


def test_breaks_cascade_one_at_a_time_until_every_bond_holds():
    st, _ = _hanging()
    peak = truss.solve(st).peak_stress
    out = bonds.settle(st, 1.0, truss.TrussParams())  # weaker than anything: every loaded bond goes
    assert out.stresses[0] == pytest.approx(peak)
    assert len(out.structure.bonds) == len(st.bonds) - len(out.broken)
    assert out.fem.peak_stress <= 1.0
    assert sorted(sum(bonds.loose_parts(out.structure), [])) == [0, 1]  # nothing is held up any more


def test_rebuilt_moves_renumbers_and_drops_lost_robots():
    st, hang = _hanging()
    st = bonds.without_bonds(st, [hang])
    R, t = rot_z(0.3), np.array([1.0, 2.0, -2.0])
    new, keep = bonds.rebuilt(st, {1: (R, t)}, lost=[0])
    assert keep == [1] and new.n_robots == 1 and new.bonds == []  # robot 0 went with its floor bonds
    assert np.allclose(new.spheres[0], st.spheres[1] @ R.T + t)
    assert bonds.displacement(st, {1: (np.eye(3), np.zeros(3))}) == 0.0
    assert bonds.displacement(st, {1: (np.eye(3), np.array([0.0, 0.0, -0.5]))}) == pytest.approx(0.5)


def _fallen_beside():
    """The hanging robot's bond cut and robot 1 put down flat on the floor beside robot 0.

    Its sphere 2 touches robot 0's sphere 0 and the floor. Returns a fresh
    structure each call (the moved robot not yet rebonded) and the environment.
    """
    st, hang = _hanging()
    st = bonds.without_bonds(st, [hang])
    new, _ = bonds.rebuilt(st, {1: (np.eye(3), np.array([2.0, 0.0, -2.0]))}, [])
    return new, layout(config.get("tower")).env


def test_rebond_bonds_a_fallen_robot_to_the_floor_and_its_neighbours():
    new, env = _fallen_beside()
    assert bonds.unbonded(new) == [1]
    bonds.rebond(new, [1], env)
    floor = [b for b in new.env_bonds() if b.a[0] == 1]
    assert len(floor) == 3 and all(abs(b.point[2]) < 1e-9 for b in floor)
    assert any(b.b is not None and {b.a[0], b.b[0]} == {0, 1} for b in new.robot_bonds())
    assert bonds.unbonded(new) == [] and new.connected_to_env().all()


def test_rebond_nearest_bonds_each_sphere_to_one_thing():
    """With bond_contacts=nearest a sphere touching the floor and a neighbour bonds only the closer one."""
    both, env = _fallen_beside()
    bonds.rebond(both, [1], env)
    one, _ = _fallen_beside()
    bonds.rebond(one, [1], env, nearest=True)

    def per_sphere(s):
        zones = [b.a for b in s.bonds if b.a[0] == 1] + [b.b for b in s.bonds if b.b is not None and b.b[0] == 1]
        return sorted(Counter(z[1] for z in zones).values())

    assert per_sphere(both) == [1, 1, 2] and per_sphere(one) == [1, 1, 1]
    assert bonds.unbonded(one) == [] and one.connected_to_env().all()


def test_settle_without_a_fall_loses_the_loose_robots_and_counts_them():
    st, _ = _hanging()
    sc = config.get("tower").with_overrides(bond_strength=10.0, robots=2)
    res = BuildResult(sc, st, robot_info=[{"stop_reason": "reversal", "side": 0, "flips": 0, "crossed": False}] * 2)
    settle(res, layout(sc), truss.TrussParams())
    assert res.robots_lost == 1 and res.structure.n_robots == 1 and len(res.robot_info) == 1
    assert res.bonds_broken >= 1 and res.collapses == 0
    assert res.fem.peak_stress <= 10.0


def test_a_fall_that_leaves_a_part_where_it_stood_sheds_its_newest_robot():
    st, _ = _hanging()
    sc = config.get("tower").with_overrides(bond_strength=10.0, robots=2)
    res = BuildResult(sc, st, robot_info=[{"stop_reason": "reversal", "side": 0, "flips": 0, "crossed": False}] * 2)
    calls = []

    def stays(res_, parts):  # a fall that moves nothing: the part stands on what broke
        calls.append(parts)
        return {i: (np.eye(3), np.zeros(3)) for p in parts for i in p}, [], 0.0

    settle(res, layout(sc), truss.TrussParams(), fall=stays)
    assert calls == [[[1]]]  # one fall, then the shed robot: not MAX_FALLS falls in place
    assert res.robots_lost == 1 and res.structure.n_robots == 1 and res.collapses == len(calls)
    assert res.fem.peak_stress <= 10.0


@pytest.mark.parametrize("bad", [0, -1.0, float("nan"), float("inf"), "150", True])
def test_bad_strengths_are_scenario_errors(bad):
    with pytest.raises(config.ScenarioError, match="bond_strength must"):
        config.Params(bond_strength=bad)


def test_no_strength_is_unbreakable_and_the_default():
    assert config.Params().bond_strength is None
    assert config.get("tower").with_overrides(bond_strength=150).params.bond_strength == 150.0
