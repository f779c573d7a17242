"""The join without an engine: hand-made robots bonded, solved, recruited and recorded.

``core.join`` is the step of the build loop after a robot stops; it is run
here on robots placed by hand (no Bullet: ``pybullet`` is blocked while the
tests run) and checked against hand statics: the ground carries the
structure's weight, a robot hanging from one bond hangs on it with its own
weight. Lengths in sphere radii, forces in sphere weights.
"""
from __future__ import annotations

import json
import sys

import numpy as np
import pytest

from rb_bullet.core import config, output, recruitment
from rb_bullet.core.join import BuildResult, StoppedRobot, join
from rb_bullet.core.kinematics import flat_pose
from rb_bullet.core.layout import layout
from rb_bullet.core.structure import Structure


@pytest.fixture(autouse=True)
def no_engine(monkeypatch):
    """Any import of PyBullet during a test fails."""
    for name in ("pybullet", "pybullet_utils", "pybullet_utils.bullet_client"):
        monkeypatch.setitem(sys.modules, name, None)


def _on_floor(xy, yaw, peers=()):
    """A robot lying flat on the plane z = 0: its pose and its contacts (every sphere on the floor, plus ``peers``)."""
    pose = flat_pose(xy, yaw)
    sp = pose.spheres()
    contacts = [(k, "env", np.array([sp[k, 0], sp[k, 1], 0.0])) for k in range(3)] + list(peers)
    return pose, contacts


def _stopped(pose, contacts, **kw):
    return StoppedRobot(pose.p, pose.spheres(), contacts, **kw)


def _run(**overrides):
    sc = config.get("tower").with_overrides(robots=2, **overrides)
    return BuildResult(sc, Structure()), layout(sc)


def test_two_robots_on_the_floor():
    res, lay = _run()
    pose0, c0 = _on_floor((0.0, 0.0), 0.0)
    row = join(res, lay, _stopped(pose0, c0, stop_reason="reversal", flips=4, sim_steps=300))
    assert {k: row[k] for k in ("n", "height", "max_recruit", "stop_reason", "flips", "sim_steps")} == {
        "n": 1, "height": 1.0, "max_recruit": 0, "stop_reason": "reversal", "flips": 4, "sim_steps": 300}
    assert len(res.structure.env_bonds()) == 3 and res.zones.shape == (1, 3)
    assert res.fem.env_reaction == pytest.approx([0.0, 0.0, 3.0], abs=1e-6)   # three spheres of weight 1

    # the second robot, turned half round, touches sphere 0 of the first with its own sphere 0
    pose1, c1 = _on_floor((4.4, 0.0), np.pi, peers=[(0, (0, 0), np.array([2.2, 0.0, 1.0]))])
    assert np.linalg.norm(pose1.spheres()[0] - pose0.spheres()[0]) == pytest.approx(2.0)
    row = join(res, lay, _stopped(pose1, c1, stop_reason="recruited", flips=2, sim_steps=150))
    assert row["n"] == 2 and row["height"] == 1.0
    st = res.structure
    assert st.n_robots == 2 and len(st.bonds) == 7
    assert [(b.a, b.b) for b in st.robot_bonds()] == [((1, 0), (0, 0))]
    assert res.fem.env_reaction == pytest.approx([0.0, 0.0, 6.0], abs=1e-6)
    assert res.sim_steps == 450 and [r["stop_reason"] for r in res.robot_info] == ["reversal", "recruited"]
    assert [r["n"] for r in res.rows] == [1, 2]
    s = res.summary()
    assert (s["robots"], s["joined"], s["stop_reasons"], s["height"]) == (2, 2, {"recruited": 1, "reversal": 1}, 1.0)


def test_a_robot_hanging_from_one_bond_carries_its_weight_and_recruits(tmp_path):
    pose0, c0 = _on_floor((0.0, 0.0), 0.0)
    hanging = flat_pose((4.4, 0.0), np.pi)            # touches robot 0 only: no floor contact given
    c1 = [(0, (0, 0), np.array([2.2, 0.0, 1.0]))]

    res, lay = _run()
    join(res, lay, _stopped(pose0, c0, stop_reason="reversal"))
    join(res, lay, _stopped(hanging, c1, stop_reason="stuck"))
    (i,) = [j for j, b in enumerate(res.structure.bonds) if not b.is_env]
    # robot 0 holds robot 1 up with robot 1's whole weight (its three spheres)
    assert res.fem.bond_force[i] == pytest.approx([0.0, 0.0, 3.0], abs=1e-6)
    force = res.fem.sensed_force
    assert np.all(force > 0)

    # with F below both robots' sensed force every zone recruits, as Algorithm 2 says
    F = 0.5 * float(force.min())
    res, lay = _run(F=F)
    join(res, lay, _stopped(pose0, c0, stop_reason="reversal"))
    row = join(res, lay, _stopped(hanging, c1, stop_reason="stuck"))
    p = res.scenario.params
    expected = recruitment.propagate(recruitment.recruit_value(res.fem.sensed_force, p.F, p.B, p.J),
                                     [((1, 0), (0, 0))])
    assert np.array_equal(res.zones, expected) and res.zones.min() >= 1
    assert row["max_recruit"] == int(expected.max())
    assert row["max_sensed_force"] == round(float(force.max()), 6)   # F changes recruitment only

    # and the run's outputs are written from it alone
    output.write(res, tmp_path)
    data = json.loads((tmp_path / "structure.json").read_text())
    assert [r["stop_reason"] for r in data["robots"]] == ["reversal", "stuck"]
    assert [r["recruit"] for r in data["robots"]] == [int(z) for z in res.zones.max(axis=1)]
    assert json.loads((tmp_path / "summary.json").read_text())["robots"] == 2
