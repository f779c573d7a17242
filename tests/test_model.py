"""The readings of the paper (``config.Model``): named, validated, each reaching what it names.

The defaults are today's model. Engine-free except the last test, which runs
a short build in Bullet. Lengths in sphere radii, forces in sphere weights.
"""
from __future__ import annotations

import json
import math
import subprocess
import sys
from collections import Counter

import numpy as np
import pytest

from rb_bullet.core import config
from rb_bullet.core.config import READINGS, Model, ScenarioError, parse, parse_readings
from rb_bullet.core.env import Environment, Plane
from rb_bullet.core.flips import Obstacles
from rb_bullet.core.join import BuildResult, StoppedRobot, join, truss_params
from rb_bullet.core.kinematics import flat_pose
from rb_bullet.core.layout import layout
from rb_bullet.core.policy import choose, pose_key
from rb_bullet.core.robot import ARM
from rb_bullet.core.structure import Structure
from rb_bullet.core.truss import TrussParams, solve
from rb_bullet.experiments import sweep


def test_defaults_are_the_adopted_model():
    m = Model()
    assert m.changed() == {}
    assert {k: getattr(m, k) for k in config.KEYS} == config.DEFAULTS
    assert set(config.RECORD_BASE) == set(config.KEYS)
    assert all(config.RECORD_BASE[k] == v[0] for k, v in READINGS.items())
    assert all(config.RECORD_BASE[k] == v[0] for k, v in config.PARAMETERS.items())
    # the parameters' defaults are the values the model always had (gait budget and margin, tetrahedra, band)
    assert (m.flip_budget, m.margin, m.tet_radius, m.lateral) == (200, 0.05, 0.25, 2.0)
    assert m.recorded() == {k: v for k, v in config.DEFAULTS.items() if v != config.RECORD_BASE[k]}
    # moments in diameters and the literal reversal, from 0.3 (the README's "How the model maps to the paper")
    assert (m.moment_unit, m.reversal, m.gap_measure, m.force_unit) == ("diameter", "undo", "axes", "sphere")
    # each reading declared once: the gait's and the truss's defaults are the model's
    assert m.gait() == config.GaitParams() and config.GaitParams().reversal == "undo"
    assert truss_params(m) == TrussParams() and TrussParams().moment_unit == 2.0
    assert m.weight_unit == 1.0 and Model(force_unit="robot").weight_unit == 3.0
    assert Model(moment_unit="diameter").length_unit == 2.0


@pytest.mark.parametrize("key", sorted(READINGS))
def test_every_reading_is_validated(key):
    with pytest.raises(ScenarioError, match=rf"model\.{key} must be one of .*got 'nonsense'"):
        Model(**{key: "nonsense"})


def test_scenario_file_model_section():
    sc = parse({"scenario": {"structure": "tower"}, "model": {"force_unit": "robot", "reversal": "progress"}})
    assert sc.model.changed() == {"force_unit": "robot", "reversal": "progress"}
    with pytest.raises(ScenarioError, match=r"unknown key model\.unit"):
        parse({"scenario": {"structure": "tower"}, "model": {"unit": "robot"}})
    with pytest.raises(ScenarioError, match=r"model\.axial must be one of"):
        parse({"scenario": {"structure": "tower"}, "model": {"axial": 3}})
    over = sc.with_overrides(model={"reversal": "undo"})
    assert over.model.changed() == {"force_unit": "robot"}


def test_records_name_readings_against_the_record_base(monkeypatch):
    """A record's model is relative to RECORD_BASE, so it keeps its meaning when a default changes."""
    from rb_bullet.experiments.archive import reading

    # a bridge reading is recorded for bridges only
    bridge = sweep.grid("bridge", seeds=1, robots=4, F=10.0, gap=25.0, model={"gap_measure": "axes"})
    tower = sweep.grid("tower", seeds=1, robots=4, F=10.0, model={"gap_measure": "axes"})
    adopted = {"moment_unit": "diameter", "reversal": "undo"}   # today's defaults beyond the record base
    assert dict(bridge[0].model) == {"gap_measure": "axes", **adopted} and dict(tower[0].model) == adopted
    assert tower[0].run_id == sweep.grid("tower", seeds=1, robots=4, F=10.0)[0].run_id
    # a bridge of the record base (faces) and one under today's default (axes): their readings
    old_bridge = {"gap": 25.0, "model": adopted}
    new_bridge = {"gap": 25.0, "model": {"gap_measure": "axes", **adopted}}
    assert reading(old_bridge) == "gap_measure=faces" and reading(new_bridge) == "default"
    # a tower's record reads as the default whatever the gap's reading
    assert reading({"gap": None, "model": adopted}) == "default"
    # a record of the readings before 0.3 names them
    assert reading({"gap": None}) == "moment_unit=radius, reversal=progress"
    assert Model().changed() == {} and Model().recorded() == {"gap_measure": "axes", **adopted}
    faces = Model(gap_measure="faces")
    assert faces.changed() == {"gap_measure": "faces"} and faces.recorded() == adopted
    # were the default the faces again, the same records would read the other way round
    monkeypatch.setitem(config.DEFAULTS, "gap_measure", "faces")
    assert reading(old_bridge) == "default" and reading(new_bridge) == "gap_measure=axes"


def test_parse_readings():
    assert parse_readings(["force_unit=robot", " moment_unit = diameter "]) == {
        "force_unit": "robot", "moment_unit": "diameter"}
    for bad in ("force_unit", "unit=robot", "force_unit=kg"):
        with pytest.raises(ScenarioError, match="force_unit|--model takes"):
            parse_readings([bad])


def _cantilevered() -> Structure:
    """One robot lying flat at z = 1, held only by sphere 0's bond to the floor below it."""
    s = Structure()
    sp = flat_pose((0.0, 0.0), 0.3, 1.0).spheres()
    s.add_robot(sp.mean(axis=0), sp)
    s.add_bond((0, 0), None, sp[0] - [0.0, 0.0, 1.0])
    return s


def test_moment_about_center_or_sphere_hand_statics():
    """A free sphere's arm bends by its weight times the arm about the center, by 0 about the sphere.

    The free sphere's weight (1) acts at its center: about the robot's center
    its moment is that weight times the arm (ARM, the arm being horizontal);
    about the sphere's own center it is 0. Forces do not depend on the
    reference point.
    """
    s = _cantilevered()
    at_center = solve(s, TrussParams(moment_about="center"))
    at_sphere = solve(s, TrussParams(moment_about="sphere"))
    np.testing.assert_allclose(at_center.arm_bending[0, 1:], ARM, rtol=1e-6)
    np.testing.assert_allclose(at_sphere.arm_bending[0, 1:], 0.0, atol=1e-6)
    np.testing.assert_allclose(at_center.arm_axial, at_sphere.arm_axial, atol=1e-9)
    np.testing.assert_allclose(at_center.bond_stress, at_sphere.bond_stress, rtol=1e-9)


def test_moment_unit_and_signed_axial():
    s = _cantilevered()
    r1, r2 = solve(s, TrussParams(moment_unit=1.0)), solve(s, TrussParams(moment_unit=2.0))
    np.testing.assert_allclose(r2.sensed_force, (np.abs(r1.arm_axial) + r1.arm_bending / 2).mean(axis=1))
    assert r2.sensed_force[0] < r1.sensed_force[0]
    signed = solve(s, TrussParams(moment_unit=1.0, axial="signed"))
    want = np.maximum(0.0, (r1.arm_axial + r1.arm_bending).mean(axis=1))
    np.testing.assert_allclose(signed.sensed_force, want, atol=1e-9)
    with pytest.raises(ValueError, match="moment_about must be one of"):
        TrussParams(moment_about="tip")


def test_moment_unit_none_leaves_bending_out():
    """``moment_unit = none`` (an ablation): the sensed force is the mean |axial| alone, the rest unchanged."""
    s = _cantilevered()
    base, none = solve(s, TrussParams()), solve(s, truss_params(Model(moment_unit="none")))
    assert Model(moment_unit="none").length_unit == math.inf
    assert base.arm_bending[0].max() > 1.0                        # there is bending to leave out
    np.testing.assert_allclose(none.sensed_force, np.abs(base.arm_axial).mean(axis=1), rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(none.bond_stress, base.bond_stress, rtol=1e-9)   # stresses keep every moment
    assert np.all(np.isfinite(none.sensed_force)) and none.sensed_force[0] < base.sensed_force[0]
    for bad in (0.0, -1.0, float("nan"), -math.inf):
        with pytest.raises(ValueError, match="moment_unit"):
            TrussParams(moment_unit=bad)


def test_sensed_at_bonds_hand_statics():
    """Sensed at its bonds, a robot held by one floor bond senses that bond: its weight and the weight's moment.

    The bond carries the robot's weight (3 spheres) in compression, and a
    bending moment about the contact point of that weight times the
    horizontal distance from the contact to the robot's center of mass (its
    spheres' centroid: the center nodes carry no load).
    """
    s = _cantilevered()
    r = solve(s, TrussParams(sensed_at="bonds", moment_unit=2.0))
    sp = s.spheres[0]
    lever = np.linalg.norm((sp.mean(axis=0) - sp[0])[:2])
    np.testing.assert_allclose(r.bond_axial, [-3.0], rtol=1e-6)
    np.testing.assert_allclose(r.bond_bending, [3.0 * lever], rtol=1e-6)
    np.testing.assert_allclose(r.sensed_force, [3.0 + 3.0 * lever / 2.0], rtol=1e-6)
    arms = solve(s, TrussParams(moment_unit=2.0))
    np.testing.assert_allclose(arms.bond_axial, r.bond_axial, rtol=1e-12)
    assert abs(arms.sensed_force[0] - r.sensed_force[0]) > 0.1
    with pytest.raises(ValueError, match="sensed_at must be one of"):
        TrussParams(sensed_at="joints")


def test_sensed_at_bonds_counts_a_bond_for_both_robots():
    """A robot-robot bond enters both robots' means; an environment bond only its robot's; no bond senses 0."""
    from rb_bullet.core.sensing import sensed_force
    a = np.array([[0, 0], [0, 1], [1, 2]])
    b = np.array([[1, 0], [-1, 0], [-1, 0]])
    ax, bend = np.array([-2.0, 4.0, -6.0]), np.array([2.0, 0.0, 4.0])
    arms = np.zeros((3, 3))
    got = sensed_force(arms, arms, ax, bend, a, b, 2.0, "magnitude", "bonds")
    np.testing.assert_allclose(got, [((2 + 1) + 4) / 2, ((2 + 1) + (6 + 2)) / 2, 0.0])
    signed = sensed_force(arms, arms, ax, bend, a, b, 2.0, "signed", "bonds")
    np.testing.assert_allclose(signed, [((-2 + 1) + 4) / 2, 0.0, 0.0])


def _join_one(model: dict, F: float):
    sc = config.get("tower").with_overrides(robots=1, F=F, model=model)
    res = BuildResult(sc, Structure())
    sp = flat_pose((0.0, 0.0), 0.3, 1.0).spheres()
    join(res, layout(sc), StoppedRobot(sp.mean(axis=0), sp, [(0, "env", sp[0] - [0.0, 0.0, 1.0])], "reversal"))
    return res


def test_force_unit_robot_is_F_in_robot_weights():
    """With forces in robot weights, F recruits as 3 F does in sphere weights.

    ``sensed_force`` is reported in sphere weights either way.
    """
    sphere = _join_one({}, F=0.5)
    robot = _join_one({"force_unit": "robot"}, F=0.5 / 3)
    assert sphere.fem.sensed_force[0] > 0.5                      # recruits: the test means something
    np.testing.assert_array_equal(robot.zones, sphere.zones)
    np.testing.assert_allclose(robot.fem.sensed_force, sphere.fem.sensed_force)
    assert robot.zones.max() >= 1
    assert _join_one({"force_unit": "robot"}, F=0.5).zones.max() < sphere.zones.max()


def test_reversal_undo_walks_on_where_progress_stops():
    """Where no flip beats the best so far, ``progress`` stops and ``undo`` walks on.

    The robot's best so far is 1 from the goal, which no flip can beat:
    ``progress`` stops it, ``undo`` takes the best flip; once that pose has
    been visited, ``undo`` stops too (the best returns).
    """
    obs = Obstacles(Environment((Plane(0.0),)))
    pose = flat_pose((0.0, 0.0), 0.0)
    goal = np.array([0.0, 0.0, 65.0])
    here = {pose_key(pose)}
    progress = config.GaitParams(reversal="progress")
    assert choose(pose, [0, 1, 2], obs, goal, progress, 1.0, visited=here) == (None, "reversal")
    undo = config.GaitParams(reversal="undo")
    flip, reason = choose(pose, [0, 1, 2], obs, goal, undo, 1.0, visited=here)
    assert reason is None and pose_key(flip.pose) not in here
    assert choose(pose, [0, 1, 2], obs, goal, undo, 1.0, visited=here | {pose_key(flip.pose)}) == (None, "reversal")


def test_bond_contacts_nearest_bonds_a_joining_sphere_once():
    """Under ``bond_contacts=nearest`` no sphere of a joining robot bonds two things; the build still holds."""
    from rb_bullet.sim import build

    def made(model):   # bonds per joining sphere: a bond is made by the later of its robots (or, to the floor, its own)
        res = build.run(config.get("tower").with_overrides(robots=12, seed=5, model=model))
        assert res.structure.n_robots == 12 and res.structure.connected_to_env().all()
        return Counter(b.a if b.b is None or b.a[0] > b.b[0] else b.b for b in res.structure.bonds)

    # seed 5's twelve robots: one sphere comes to rest touching two things (measured: 23 bonds against 22)
    assert max(made({}).values()) == 2 and max(made({"bond_contacts": "nearest"}).values()) == 1


def test_gap_measure_faces_or_axes():
    """The bridge's gap between the cylinders' axes (the default) or their faces (axes 2 r further apart)."""
    r = config.get("bridge").environment.cylinder_radius
    assert config.get("bridge").model.gap_measure == "axes"
    faces = layout(config.get("bridge").with_overrides(gap=25.0, model={"gap_measure": "faces"}))
    axes = layout(config.get("bridge").with_overrides(gap=25.0))
    assert faces.edges == [-(12.5 + r), 12.5 + r] and axes.edges == [-12.5, 12.5]
    # the faces: where the environment's surface crosses the line between the axes at the edges' height
    for lay, face in ((faces, 12.5), (axes, 12.5 - r)):
        assert float(lay.env.sdf(np.array([[face, 0.0, -r]]))[0]) == pytest.approx(0.0, abs=1e-9)
        assert float(lay.env.sdf(np.array([[0.0, 0.0, -r]]))[0]) == pytest.approx(face, abs=1e-9)
    assert axes.goals[0][0] == pytest.approx(faces.goals[0][0] - r)   # the goal keeps its place beyond the edge
    with pytest.raises(ScenarioError, match="gap must exceed"):
        layout(config.get("bridge").with_overrides(gap=2.0))
    assert layout(config.get("bridge").with_overrides(gap=2.0, model={"gap_measure": "faces"})).edges == [-2.0, 2.0]


def test_sweep_ids_keep_the_default_model_and_tell_readings_apart():
    base = sweep.grid("tower", 1, robots=3, F=10.0)[0]
    adopted = {"moment_unit": "diameter", "reversal": "undo"}
    assert dict(base.model) == adopted and base.run_id == sweep.run_id(
        {"scenario": "tower", "robots": 3, "seed": 0, "F": 10.0, "B": 3.0, "J": 5, "gap": None, "model": adopted})
    # the record base's ids stay what they were
    old = sweep.grid("tower", 1, robots=3, F=10.0, model={"moment_unit": "radius", "reversal": "progress"})[0]
    assert old.model == () and old.run_id == sweep.run_id(
        {"scenario": "tower", "robots": 3, "seed": 0, "F": 10.0, "B": 3.0, "J": 5, "gap": None})
    robot = sweep.grid("tower", 1, robots=3, F=10.0, model={"force_unit": "robot"})[0]
    assert robot.model == (("force_unit", "robot"), *sorted(adopted.items())) and robot.run_id != base.run_id
    same = sweep.grid("tower", 1, robots=3, F=10.0, model={"force_unit": "sphere"})[0]
    assert same.run_id == base.run_id


def test_cli_model_reaches_the_summary(tmp_path):
    out = tmp_path / "r"
    p = subprocess.run([sys.executable, "-m", "rb_bullet.scenario", "tower", "--robots", "3", "--quiet",
                        "--model", "force_unit=robot", "--model", "reversal=undo", "--out", str(out)],
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    model = json.loads((out / "summary.json").read_text())["model"]
    assert model == {**config.DEFAULTS, "force_unit": "robot", "reversal": "undo"}
    assert model["moment_unit"] == "diameter"
    bad = subprocess.run([sys.executable, "-m", "rb_bullet.scenario", "tower", "--model", "force_unit=kg",
                          "--out", str(tmp_path / "bad")], capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and "model.force_unit must be one of" in bad.stderr
    assert "Traceback" not in bad.stderr and not (tmp_path / "bad").exists()


def test_unknown_reading_in_overrides_and_disagreeing_policy(tmp_path):
    with pytest.raises(ScenarioError, match="unknown model reading 'unit'"):
        config.get("tower").with_overrides(model={"unit": "robot"})
    p = subprocess.run([sys.executable, "-m", "rb_bullet.scenario", "tower", "--policy", "greedy", "--model",
                        "policy=naive", "--out", str(tmp_path / "r")], capture_output=True, text=True, timeout=120)
    assert p.returncode == 2 and "disagree" in p.stderr and not (tmp_path / "r").exists()


def test_hang_and_joints_are_readings(tmp_path):
    """Two choices the climb makes, named readings: hang flips (allowed or not) and the pivot joints."""
    import subprocess
    import sys

    g = Model(hang="forbidden", joints="hinge").gait()
    assert (g.hang, g.joints) == (False, "hinge")
    assert (Model().gait().hang, Model().gait().joints) == (True, "2dof")   # the defaults, as before
    assert config.RECORD_BASE["hang"] == "allowed" and config.RECORD_BASE["joints"] == "2dof"
    assert Model(hang="forbidden").recorded()["hang"] == "forbidden" and "hang" not in Model().recorded()
    with pytest.raises(ScenarioError, match=r"model\.hang must be one of allowed, forbidden"):
        Model(hang="maybe")
    p = subprocess.run([sys.executable, "-m", "rb_bullet.scenario", "tower", "--joints", "hinge", "--model",
                        "joints=2dof", "--out", str(tmp_path / "x")], capture_output=True, text=True, timeout=120)
    assert p.returncode == 2 and "--joints hinge and --model joints=2dof disagree" in p.stderr
    assert not (tmp_path / "x").exists()


def test_parameters_are_numbers_that_reach_the_gait_truss_and_spawn():
    got = parse_readings(["flip_budget=400", "margin=0.1", "tet_radius=0.3", "lateral=4"])
    assert got == {"flip_budget": 400, "margin": 0.1, "tet_radius": 0.3, "lateral": 4.0}
    assert isinstance(got["flip_budget"], int)
    m = Model(**got)
    assert (m.gait().max_flips, m.gait().margin) == (400, 0.1)
    assert truss_params(m).tet_radius == 0.3
    assert m.recorded(bridge=False) == {"moment_unit": "diameter", "reversal": "undo", **got}
    for bad, why in (("flip_budget=0", r"model\.flip_budget must be an integer in \[1, 100000\]"),
                     ("flip_budget=2.5", r"model\.flip_budget must be an integer"),
                     ("margin=-1", r"model\.margin must be >= 0"), ("tet_radius=0.5", r"model\.tet_radius must be"),
                     ("lateral=wide", r"model\.lateral must be a number")):
        with pytest.raises(ScenarioError, match=why):
            parse_readings([bad])
    sc = parse({"scenario": {"structure": "tower"}, "model": {"flip_budget": 50, "lateral": 0}})
    assert sc.model.changed() == {"flip_budget": 50, "lateral": 0.0}
    with pytest.raises(ScenarioError, match=r"model\.flip_budget must be an integer"):
        parse({"scenario": {"structure": "tower"}, "model": {"flip_budget": "many"}})
    # a run id names a parameter only when it differs from its default
    plain = sweep.grid("tower", seeds=1, robots=4, F=10.0)[0].run_id
    assert sweep.grid("tower", seeds=1, robots=4, F=10.0, model={"flip_budget": 200})[0].run_id == plain
    more = sweep.grid("tower", seeds=1, robots=4, F=10.0, model={"flip_budget": 400})[0]
    assert more.run_id != plain and ("flip_budget", 400) in more.model


def test_lateral_sets_the_ledge_spawn_band():
    from rb_bullet.core.layout import spawn_pose

    ys = {}
    for band in (0.0, 2.0, 8.0):
        sc = config.get("chain").with_overrides(model={"lateral": band})
        lay = layout(sc)
        obs = Obstacles(lay.env)
        ys[band] = [spawn_pose(sc, lay, 0, Structure(), obs, np.random.default_rng(s)).p[1] for s in range(40)]
    assert np.all(np.array(ys[0.0]) == 0.0)
    assert np.abs(ys[2.0]).max() <= 2.0 and np.abs(ys[8.0]).max() > 2.0 and np.abs(ys[8.0]).max() <= 8.0


def test_nearest_stop_rule_is_algorithm_1_word_for_word():
    from rb_bullet.core.flips import Flip
    from rb_bullet.core.policy import same_nearest

    pose = flat_pose((0.0, 0.0), 0.0)
    c = pose.spheres()
    goal = c[0] + 50.0 * (c[0] - pose.p)             # far beyond sphere 0: sphere 0 is nearest
    params = config.GaitParams(reversal="nearest")
    same = Flip(1, np.zeros(2), 0.5, 2, flat_pose((0.3, 0.0), 0.0), 0.0)
    turned = Flip(1, np.zeros(2), 0.5, 2, flat_pose((0.0, 0.0), np.pi), 0.0)   # a half turn: another sphere leads
    assert int(np.argmin(np.linalg.norm(turned.pose.spheres() - goal, axis=1))) != 0
    assert same_nearest(same, 0.0, params, set(), pose=pose, goal=goal)
    assert not same_nearest(turned, 0.0, params, set(), pose=pose, goal=goal)
    assert same_nearest(turned, 0.0, params, {pose_key(turned.pose)}, pose=pose, goal=goal)   # a return stops too
    assert Model(reversal="nearest").gait().reversal == "nearest"


def test_astride_is_two_spheres_on_one_peer_sphere_and_nothing_else():
    from rb_bullet.core.flips import Flip
    from rb_bullet.core.policy import astride

    env = Environment((Plane(0.0),))
    pose = flat_pose((0.0, 0.0), 0.0, z=10.0)        # high above the floor
    c = pose.spheres()
    mid, half = 0.5 * (c[0] + c[1]), 0.5 * np.linalg.norm(c[1] - c[0])
    peer = mid + np.array([0.0, 0.0, np.sqrt(4.0 - half * half)])   # 2 radii from spheres 0 and 1
    f = Flip(0, np.zeros(2), 0.5, 1, pose, 0.0)
    assert astride(f, Obstacles(env, peer[None], np.array([[7, 1]])), 1e-3)
    # a second peer sphere under sphere 1: two things touched, not astride
    two = np.stack([peer, c[1] - [0.0, 0.0, 2.0]])
    assert not astride(f, Obstacles(env, two, np.array([[7, 1], [8, 0]])), 1e-3)
    # the pivot clear, the two that landed on the one peer sphere: astride (the order does not matter)
    assert astride(Flip(2, np.zeros(2), 0.5, 1, pose, 0.0, also=(0,)), Obstacles(env, peer[None], np.array([[7, 1]])),
                   1e-3)
    # one sphere touching alone is a hang, not a perch
    assert not astride(Flip(0, np.zeros(2), 0.5, -1, pose, 0.0), Obstacles(env, peer[None], np.array([[7, 1]])), 1e-3)
    assert Model(perch="forbidden").gait().perch is False and Model().gait().perch is True
