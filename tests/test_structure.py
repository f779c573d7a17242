"""The structure graph: building, validation, queries, serialization."""
import json

import numpy as np
import pytest

from rb_bullet.core.kinematics import flat_pose
from rb_bullet.core.robot import ARM
from rb_bullet.core.structure import Bond, Structure, bond_touching


def flat_spheres(center, yaw: float = 0.0) -> np.ndarray:
    """Sphere centers (3, 3) of a robot lying flat at ``center``, turned by ``yaw`` about +z."""
    return flat_pose(center[:2], yaw, center[2]).spheres()


def two_robots() -> Structure:
    """Two flat robots on the ground whose spheres (0, 0) and (1, 1) touch at x = 0."""
    s = Structure()
    s.add_robot((-1 - ARM, 0, 1), flat_spheres((-1 - ARM, 0, 1), 0.0))
    s.add_robot((1 + ARM, 0, 1), flat_spheres((1 + ARM, 0, 1), np.pi / 3))
    return s


def test_add_robot_numbers_robots_in_order_and_stacks_arrays():
    s = two_robots()
    assert s.n_robots == 2
    assert s.centers.shape == (2, 3) and s.spheres.shape == (2, 3, 3)
    np.testing.assert_allclose(s.centers[1], [1 + ARM, 0, 1])
    np.testing.assert_allclose(np.linalg.norm(s.spheres - s.centers[:, None], axis=2), ARM)
    assert s.add_robot((0, 0, 9), flat_spheres((0, 0, 9))) == 2
    assert s.centers.shape == (3, 3)
    with pytest.raises(ValueError):
        s.centers[0, 0] = 5.0  # read-only view


def test_flat_spheres_touch_where_expected():
    s = two_robots()
    np.testing.assert_allclose(s.spheres[0, 0], [-1, 0, 1], atol=1e-12)
    np.testing.assert_allclose(s.spheres[1, 1], [1, 0, 1], atol=1e-12)


@pytest.mark.parametrize("center, spheres, match", [
    ((0, 0), np.zeros((3, 3)), "center must have shape"),
    ((0, 0, np.nan), np.zeros((3, 3)), "center must be finite"),
    ((0, 0, 0), np.zeros((2, 3)), "spheres must have shape"),
    ((0, 0, 0), "abc", "spheres must be numbers"),
    ((0, 0, 0), np.zeros((3, 3)), "sphere 0 lies 0 from the center"),
])
def test_add_robot_rejects_bad_input(center, spheres, match):
    with pytest.raises(ValueError, match=match):
        Structure().add_robot(center, spheres)


@pytest.mark.parametrize("a, b, point, match", [
    ((2, 0), None, (0, 0, 0), r"a robot id 2 does not exist \(robots 0..1\)"),
    ((0, 3), None, (0, 0, 0), "a sphere index 3 must be in 0..2"),
    ((0, 0), (1, -1), (0, 0, 0), "b sphere index -1"),
    ((0, 0), (0, 1), (0, 0, 0), "robot 0 cannot bond to itself"),
    ((0, 0.5), None, (0, 0, 0), r"a must be \(robot id, sphere index\) integers"),
    ((0, 0), "env", (0, 0, 0), "b must be"),
    ((0, 0), None, (0, 0), "point must have shape"),
    ((0, 0), None, (0, 0, np.inf), "point must be finite"),
])
def test_add_bond_rejects_bad_input(a, b, point, match):
    with pytest.raises(ValueError, match=match):
        two_robots().add_bond(a, b, point)


def test_duplicate_bonds_are_ignored_in_either_order():
    s = two_robots()
    assert s.add_bond((0, 0), (1, 1), (0, 0, 1)) == 0
    assert s.add_bond((1, 1), (0, 0), (0, 0, 1)) == 0
    assert s.add_bond((0, 0), None, (-1, 0, 0)) == 1
    assert s.add_bond((0, 0), None, (-1, 0, 0)) == 1
    # the same sphere may touch the environment at a second point (a corner)
    assert s.add_bond((0, 0), None, (-2, 0, 1)) == 2
    assert len(s.bonds) == 3
    assert s.bonds[0] == Bond((0, 0), (1, 1), (0.0, 0.0, 1.0))


def test_robot_and_env_bonds_partition_the_bonds():
    s = two_robots()
    s.add_bond((0, 1), None, (0, 0, 0))
    s.add_bond((0, 0), (1, 1), (0, 0, 1))
    s.add_bond((1, 2), None, (0, 0, 0))
    assert [b.b for b in s.robot_bonds()] == [(1, 1)]
    assert [b.a for b in s.env_bonds()] == [(0, 1), (1, 2)]
    assert all(b.is_env for b in s.env_bonds())
    a, b, p = s.bond_table()
    np.testing.assert_array_equal(a, [[0, 1], [0, 0], [1, 2]])
    np.testing.assert_array_equal(b, [[-1, -1], [1, 1], [-1, -1]])
    assert p.shape == (3, 3)


def test_connected_to_env_follows_bond_chains():
    s = two_robots()
    s.add_robot((20, 0, 1), flat_spheres((20, 0, 1)))
    np.testing.assert_array_equal(s.connected_to_env(), [False, False, False])
    s.add_bond((1, 0), None, (s.spheres[1, 0, 0], 0, 0))
    np.testing.assert_array_equal(s.connected_to_env(), [False, True, False])
    s.add_bond((0, 0), (1, 1), (0, 0, 1))
    np.testing.assert_array_equal(s.connected_to_env(), [True, True, False])
    assert Structure().connected_to_env().shape == (0,)


def test_copy_is_independent():
    s = two_robots()
    s.add_bond((0, 0), (1, 1), (0, 0, 1))
    c = s.copy()
    c.add_robot((20, 0, 1), flat_spheres((20, 0, 1)))
    c.add_bond((2, 0), None, (21.2, 0, 0))
    c.add_bond((1, 1), (0, 0), (0, 0, 1))  # still a duplicate in the copy
    assert (s.n_robots, len(s.bonds)) == (2, 1)
    assert (c.n_robots, len(c.bonds)) == (3, 2)


def test_bond_touching_finds_contacts_and_ground():
    s = two_robots()
    s.add_robot((-1 - ARM, 0, 3), flat_spheres((-1 - ARM, 0, 3)))  # on top of robot 0
    bond_touching(s, ground_z=0.0)
    pairs = {frozenset((b.a, b.b)) for b in s.robot_bonds()}
    assert pairs == {frozenset(((0, 0), (1, 1)))} | {frozenset(((0, k), (2, k))) for k in range(3)}
    assert sorted(b.a for b in s.env_bonds()) == [(0, 0), (0, 1), (0, 2), (1, 0), (1, 1), (1, 2)]
    env = s.env_bonds()[0]
    np.testing.assert_allclose(env.point, [*s.spheres[env.a][:2], 0.0])
    mid = [b for b in s.robot_bonds() if b.a[0] != 2 and b.b[0] != 2][0]
    np.testing.assert_allclose(mid.point, [0, 0, 1], atol=1e-12)


def test_to_dict_matches_the_guide_layout_and_round_trips():
    s = two_robots()
    s.add_bond((0, 1), None, (-2.8, 1.0, 0.0))
    s.add_bond((1, 1), (0, 0), (0, 0, 1))
    d = s.to_dict(robot_extra={"sensed_force": np.array([0.5, 1.5]), "recruit": [0, 2],
                               "stop_reason": ["reversal", "recruited"]},
                  bond_extra={"stress": np.array([3.25, 7.5])})
    text = json.dumps(d)  # plain Python values only
    d = json.loads(text)
    assert d["robots"][1] == {"id": 1, "center": s.centers[1].tolist(), "spheres": s.spheres[1].tolist(),
                              "sensed_force": 1.5, "recruit": 2, "stop_reason": "recruited"}
    assert d["bonds"][0] == {"a": [0, 1], "b": "env", "point": [-2.8, 1.0, 0.0], "stress": 3.25}
    assert d["bonds"][1]["b"] == [0, 0]
    back = Structure.from_dict(d)
    np.testing.assert_array_equal(back.centers, s.centers)
    np.testing.assert_array_equal(back.spheres, s.spheres)
    assert back.bonds == s.bonds
    assert back.to_dict() == s.to_dict()


def test_to_dict_rejects_bad_extras():
    s = two_robots()
    with pytest.raises(ValueError, match="robot_extra field 'recruit' has 1 values, expected 2"):
        s.to_dict(robot_extra={"recruit": [1]})
    with pytest.raises(ValueError, match="bond_extra field 'point' is reserved"):
        s.to_dict(bond_extra={"point": []})


@pytest.mark.parametrize("data, match", [
    ({"robots": []}, "needs 'robots' and 'bonds'"),
    ({"robots": [{"id": 1, "center": [0, 0, 1], "spheres": flat_spheres((0, 0, 1)).tolist()}], "bonds": []},
     "entry 0 has id 1"),
    ({"robots": [{"id": 0, "center": [0, 0, 1]}], "bonds": []}, "robot entry 0 needs"),
    ({"robots": [{"id": 0, "center": [0, 0, 1], "spheres": flat_spheres((0, 0, 1)).tolist()}],
      "bonds": [{"a": [0, 0], "b": "wall", "point": [0, 0, 0]}]}, "b must be .* or 'env', got 'wall'"),
    ({"robots": [], "bonds": [{"a": [0, 0], "b": "env", "point": [0, 0, 0]}]}, "a robot id 0 does not exist"),
    ({"robots": [], "bonds": [{"a": 7, "b": "env", "point": [0, 0, 0]}]}, r"a must be \(robot id, sphere index\)"),
])
def test_from_dict_rejects_bad_data(data, match):
    with pytest.raises(ValueError, match=match):
        Structure.from_dict(data)
