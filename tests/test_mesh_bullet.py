"""Mesh environments in Bullet: a robot walks up a step and climbs a wall, and a user's own scenario runs.

The user's scenario is the issue's: an OBJ of a slab with a pillar on it, the
goal above the pillar, 12 robots, started beside the pillar.
"""
from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from rb_bullet.core import robot, terrain
from rb_bullet.core.config import GaitParams, load
from rb_bullet.core.env import Environment
from rb_bullet.core.kinematics import flat_pose
from rb_bullet.core.mesh import TriMesh
from rb_bullet.sim.build import run
from rb_bullet.sim.climber import Climber, ExecParams
from rb_bullet.sim.world import World

pytestmark = pytest.mark.slow


def climb(env: Environment, start, goal, flips: int = 80):
    """Walk one robot (monitored at every step) toward ``goal``; the climber after it stopped."""
    w = World(env)
    c = Climber(w, start, np.asarray(goal, dtype=float), GaitParams(), ExecParams(monitor=True))
    try:
        c.run(flips)
    finally:
        w.close()
    return c


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_robot_walks_up_a_step(seed):
    rng = np.random.default_rng(seed)
    env = Environment((TriMesh(*terrain.box_union([((-20, -20, -2), (30, 20, 0)), ((6, -20, -2), (30, 20, 2))])),))
    c = climb(env, flat_pose([rng.uniform(-3, 0), rng.uniform(-3, 3)], rng.uniform(0, 2 * np.pi)), [14.0, 0.0, 3.0])
    assert c.pose.spheres()[:, 2].min() > 2.9 and c.pose.p[0] > 7.0, c.pose.p   # it stands on the step
    assert max(t.penetration for t in c.trace) < 0.01


@pytest.mark.parametrize("seed", [0, 1])
def test_a_robot_climbs_a_mesh_wall(seed):
    """The gait worlds' wall (face at x = 6), as one mesh: up it to a goal 12 high."""
    rng = np.random.default_rng(seed)
    env = Environment((TriMesh(*terrain.box_union([((-30, -20, -2), (26, 20, 0)), ((6, -20, -2), (26, 20, 40))])),))
    start = flat_pose([rng.uniform(-4, 0), rng.uniform(-4, 4)], rng.uniform(0, 2 * np.pi))
    goal = np.array([6.0 - robot.SPHERE_RADIUS, rng.uniform(-3, 3), 12.0])
    c = climb(env, start, goal, flips=120)
    assert float(np.linalg.norm(c.pose.p - goal)) <= robot.STEP, c.pose.p
    assert max(t.penetration for t in c.trace) < 0.01


PILLAR = """[scenario]
name = "mine"
structure = "tower"
robots = 12
seed = 1

[environment]
kind = "mesh"
path = "slab_pillar.obj"

[goal]
point = [0.0, 0.0, 12.0]

[spawn]
area = [[-16.0, -16.0], [-10.0, 16.0]]
"""


def test_users_slab_and_pillar_scenario(tmp_path):
    """Every robot joins; no sphere center comes within 0.95 of the mesh; robots stand on the pillar; repeatable."""
    terrain.write_obj(tmp_path / "slab_pillar.obj", *terrain.slab_with_pillar(half=20.0, pillar=(3.0, 3.0, 6.0)))
    (tmp_path / "mine.toml").write_text(PILLAR)
    sc = load(tmp_path / "mine.toml")
    mesh = sc.environment.mesh()
    closest = []

    def on_flip(c, res, world):
        # Bullet's own deepest penetration over every step of the flip, and the planner's distance now
        closest.append(min(1.0 - c.trace[-1].penetration, float(mesh.sdf(c.world.sphere_centers(c.body)).min())))

    res = run(sc, exe=ExecParams(monitor=True), on_flip=on_flip)
    summary = res.summary()
    assert summary["joined"] == summary["robots"] == 12
    assert len(closest) > 100 and min(closest) >= 0.95, min(closest)
    spheres = res.structure.spheres.reshape(-1, 3)
    assert float(mesh.sdf(spheres).min()) >= 0.95
    on_pillar = [r for r in res.structure.spheres.reshape(-1, 3, 3) if np.all(np.abs(r[:, :2]) < 3.0)
                 and r[:, 2].min() >= 6.9]
    assert len(on_pillar) >= 2                      # robots climbed onto the pillar's top (z = 6)
    assert summary["height"] > 7.0
    again = run(dataclasses.replace(sc), exe=ExecParams(monitor=True)).summary()
    strip = ("wall_s",)
    assert json.dumps({k: v for k, v in summary.items() if k not in strip}, sort_keys=True) == \
        json.dumps({k: v for k, v in again.items() if k not in strip}, sort_keys=True)


CANTILEVER = """
[scenario]
name = "slab-cantilever"
structure = "cantilever"
robots = 8
seed = 2

[params]
F = 10.0

[environment]
kind = "mesh"
path = "slab.obj"

[goal]
point = [45.0, 0.0, 10.0]

[spawn]
area = [[-14.0, -6.0], [-6.0, 6.0]]
"""


def test_a_cantilever_from_a_mesh_slab(tmp_path):
    """A cantilever out from a sharp-edged slab (a box mesh, top z = 0, edge x = 0): robots reach past the edge."""
    terrain.write_obj(tmp_path / "slab.obj", *terrain.box_union([((-30.0, -15.0, -3.0), (0.0, 15.0, 0.0))]))
    (tmp_path / "slab.toml").write_text(CANTILEVER)
    sc = load(tmp_path / "slab.toml")
    res = run(sc)
    s = res.summary()
    assert s["joined"] == s["robots"] == 8
    spheres = res.structure.spheres.reshape(-1, 3)
    assert float(sc.environment.mesh().sdf(spheres).min()) >= 0.95
    assert s["reach"] > 5.0 and spheres[:, 0].max() > 5.0   # out over the edge (10.5 here), not only on the slab
    assert res.structure.connected_to_env().all()


def test_a_sweep_over_a_bundled_mesh_scenario(tmp_path):
    """``tools/sweep.py --scenario stairs``: the grid and its records work on a mesh environment as on primitives."""
    from rb_bullet.experiments import sweep

    specs = sweep.grid("stairs", 2, robots=2)
    recs = [sweep.run_one(s) for s in specs]
    assert [r["error"] for r in recs] == [None, None]
    assert all(r["joined"] == 2 and r["structure"] == "tower" and len(r["spheres"]) == 6 for r in recs)
    assert recs[0]["spheres"] != recs[1]["spheres"]   # two seeds, two runs
    assert sweep.run_one(specs[0])["spheres"] == recs[0]["spheres"]
