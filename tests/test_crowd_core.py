"""Several active robots, the engine-free part (core.crowd): conflicts, loads, the options."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from rb_bullet.core import crowd, truss
from rb_bullet.core.config import Scenario, ScenarioError, get, parse
from rb_bullet.core.flips import Flip
from rb_bullet.core.kinematics import flat_pose, pose_after
from rb_bullet.core.structure import Structure


def _flip(pose, k=0, phi=0.0, angle=np.pi):
    dq = np.array([np.sin(phi), np.cos(phi)])
    return Flip(k, dq, angle, -1, pose_after(pose, k, dq, angle), 0.0)


def test_swept_path_starts_and_ends_where_the_flip_does():
    pose = flat_pose((0.0, 0.0), 0.3)
    f = _flip(pose, k=1, phi=0.4, angle=2.0)
    path = crowd.swept(pose, f, 0.1)
    assert path.shape[1:] == (3, 3) and len(path) == 21
    assert np.allclose(path[0], pose.spheres())
    assert np.allclose(path[-1], f.pose.spheres())
    assert np.allclose(path[:, 1], pose.spheres()[1])   # the pivot stays


def test_blocked_when_the_path_comes_close_not_when_it_moves_away():
    pose = flat_pose((0.0, 0.0), 0.0)
    f = _flip(pose, k=0, phi=0.0, angle=np.pi)          # spheres 1 and 2 swing over sphere 0
    path = crowd.swept(pose, f, 0.1)
    end = path[-1]
    assert crowd.blocked(path, end[1:] + np.array([0.0, 0.0, 0.0]), 0.1)   # others where it lands
    assert not crowd.blocked(path, np.zeros((0, 3)), 0.1)
    assert not crowd.blocked(path, np.array([[50.0, 0.0, 1.0]]), 0.1)
    # a robot resting beside the start that the path only moves away from does not block it
    beside = pose.spheres()[1] + 2.0 * (pose.spheres()[1] - pose.spheres()[0]) / np.linalg.norm(
        pose.spheres()[1] - pose.spheres()[0])
    gaps = np.linalg.norm(path[:, :, None] - beside[None, None, None], axis=-1).min(axis=(1, 2)) - 2.0
    assert gaps[0] < 0.1 and np.all(gaps[1:] >= gaps[0] - 1e-9)
    assert not crowd.blocked(path, beside[None], 0.1)


def test_contact_loads_share_the_weight_among_bonds():
    loads = crowd.contact_loads(3, [["env", (0, 1)], [(2, 0), (2, 0), (1, 2)]])
    assert loads.shape == (3, 3, 3)
    assert loads[0, 1, 2] == pytest.approx(-1.5)          # half of 3 weights (the other half on the ground)
    assert loads[2, 0, 2] == pytest.approx(-2.0) and loads[1, 2, 2] == pytest.approx(-1.0)
    assert np.count_nonzero(loads) == 3 and np.all(loads[..., :2] == 0)


def test_truss_carries_the_extra_load_to_the_ground():
    st = Structure()
    p = flat_pose((0.0, 0.0), 0.0)
    st.add_robot(p.p, p.spheres())
    for k in range(3):
        st.add_bond((0, k), None, p.spheres()[k] - np.array([0, 0, 1.0]))
    plain = truss.solve(st, truss.TrussParams(), method="direct")
    extra = np.zeros((1, 3, 3))
    extra[0, 0, 2] = -3.0
    loaded = truss.solve(st, truss.TrussParams(), method="direct", loads=extra)
    assert plain.env_reaction[2] == pytest.approx(3.0, rel=1e-6)
    assert loaded.env_reaction[2] == pytest.approx(6.0, rel=1e-6)
    assert loaded.peak_stress > plain.peak_stress


def test_active_option_is_checked():
    sc = get("tower")
    assert sc.active is None and sc.active_load == "contacts"
    assert dataclasses.replace(sc, active=4).active == 4
    for bad, msg in ((0, r"in \[1, 64\], got 0"), (65, "got 65"), (2.5, "an integer, got 2.5"),
                     ("4", "an integer, got '4'"), (True, "an integer")):
        with pytest.raises(ScenarioError, match=msg):
            dataclasses.replace(sc, active=bad)
    with pytest.raises(ScenarioError, match="active_load must be one of contacts, none"):
        Scenario("t", "tower", active_load="half")
    assert parse({"scenario": {"structure": "tower", "active": 3, "active_load": "none"}}).active == 3
    with pytest.raises(ValueError, match="active_load must be one of"):
        crowd.CrowdParams(load="all")
