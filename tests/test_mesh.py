"""Mesh environments: files of every format load, distances agree with the primitives, bad input is refused.

The engine-free part (``core.mesh``, ``core.spawn``, the scenario keys) and
the command line's bad-input rows; Bullet's side is ``test_mesh_bullet.py``.
"""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from rb_bullet.core import terrain
from rb_bullet.core.config import GaitParams, ScenarioError, load, parse
from rb_bullet.core.env import Box, Environment, Plane
from rb_bullet.core.flips import Obstacles, find_flips_many
from rb_bullet.core.kinematics import flat_pose
from rb_bullet.core.layout import layout, spawn_pose
from rb_bullet.core.mesh import MeshError, TriMesh, closest_on_triangles, load_mesh
from rb_bullet.core.spawn import drop
from rb_bullet.core.structure import Structure

REPO = Path(__file__).resolve().parent.parent
BOX = Box((1.0, 2.0, -3.0), (6.0, 4.0, 3.0))


def box_mesh(box: Box = BOX) -> TriMesh:
    c, h = np.asarray(box.center), np.asarray(box.half)
    return TriMesh(*terrain.box_union([(c - h, c + h)]))


def probe_points(rng, n=4000, box: Box = BOX) -> np.ndarray:
    c, h = np.asarray(box.center), np.asarray(box.half)
    near = c + rng.uniform(-1.0, 1.0, (n, 3)) * (h + 3.0)                  # around and inside
    on = c + np.sign(rng.uniform(-1, 1, (n, 3))) * h * rng.uniform(0.9, 1.1, (n, 3))   # near faces, edges, corners
    return np.vstack([near, on])


def test_box_mesh_distances_and_closest_points_match_the_box():
    rng = np.random.default_rng(0)
    m, p = box_mesh(), probe_points(rng)
    assert m.n_triangles == 12
    np.testing.assert_allclose(m.sdf(p), BOX.sdf(p), atol=1e-6, rtol=0)
    np.testing.assert_allclose(m.closest(p), BOX.closest(p), atol=1e-6, rtol=0)
    assert (m.sdf(p) < 0).sum() > 100  # the inside was probed, and signed


def test_a_concave_mesh_matches_the_union_of_its_boxes():
    """Slab and pillar: outside, the union's distance is the nearer box's; inside, the sign agrees.

    Near the concave edge where the pillar meets the slab the closest feature is
    that edge or its end vertices, which only the pseudo-normals sign right.
    """
    slab, pillar = Box((0.0, 0.0, -1.0), (10.0, 10.0, 1.0)), Box((0.0, 0.0, 2.0), (2.0, 2.0, 2.0))
    m = TriMesh(*terrain.box_union([(np.asarray(b.center) - b.half, np.asarray(b.center) + b.half)
                                    for b in (slab, pillar)]))
    rng = np.random.default_rng(3)
    p = np.vstack([rng.uniform([-12, -12, -3], [12, 12, 6], (3000, 3)),
                   rng.uniform([-2.5, -2.5, -0.5], [2.5, 2.5, 0.5], (3000, 3))])   # around the pillar's foot
    ref = Environment((slab, pillar)).sdf(p)
    got = m.sdf(p)
    out = ref > 0
    np.testing.assert_allclose(got[out], ref[out], atol=1e-6, rtol=0)
    assert np.all(got[~out] <= 1e-9) and (~out).sum() > 500


def test_sharp_edges_are_signed_by_their_pseudo_normals():
    """A wedge of 20 degrees: near its sharp edge a face's own normal gives the wrong sign; trimesh agrees with ours."""
    trimesh = pytest.importorskip("trimesh")
    t = np.tan(np.radians(10.0))
    prof = np.array([[0.0, 0.0], [10.0, -10.0 * t], [10.0, 10.0 * t]])          # the wedge's edge along y at x = 0
    v = np.array([[x, y, z] for y in (-5.0, 5.0) for x, z in prof])
    f = np.array([[0, 1, 2], [3, 5, 4], [0, 3, 4], [0, 4, 1], [0, 2, 5], [0, 5, 3], [1, 4, 5], [1, 5, 2]])
    wedge = trimesh.Trimesh(v, f, process=True)
    assert wedge.is_watertight and wedge.volume > 0
    m = TriMesh(wedge.vertices, wedge.faces)
    rng = np.random.default_rng(4)
    p = np.c_[rng.uniform(-1.0, 3.0, 3000), rng.uniform(-4, 4, 3000), rng.uniform(-1.0, 1.0, 3000)]
    ref = -trimesh.proximity.signed_distance(wedge, p)           # trimesh: positive inside
    np.testing.assert_allclose(m.sdf(p), ref, atol=1e-6)
    # points nearest the sharp edge, signed through either face that shares it
    edge = np.c_[rng.uniform(-1.0, -0.1, 800), rng.uniform(-4, 4, 800), rng.uniform(-1.0, 1.0, 800)]
    c, s = np.cos(np.radians(10.0)), np.sin(np.radians(10.0))
    edge = edge[(edge @ [c, 0, s] < 0) & (edge @ [c, 0, -s] < 0)]   # beyond both faces: the edge is nearest
    ends = [int(np.flatnonzero(np.all(m.vertices == v[k], axis=1))[0]) for k in (0, 3)]
    shared = [i for i, face in enumerate(m.faces) if set(ends) <= set(face.tolist())]
    assert len(shared) == 2  # one of the top face, one of the bottom
    for i in shared:
        d, _ = m.signed(edge, np.full(len(edge), i))
        np.testing.assert_allclose(d, -trimesh.proximity.signed_distance(wedge, edge), atol=1e-6)


def test_planner_flips_on_a_box_mesh_match_the_box():
    """Every feasible flip of a robot beside a box: the same flips, angles and landings to 1e-6."""
    floor = Box((0.0, 0.0, -5.0), (40.0, 40.0, 5.0))
    wall = Box((6.0, 0.0, 4.0), (2.0, 10.0, 4.0))
    prims = Environment((floor, wall))
    c = [(np.asarray(b.center) - b.half, np.asarray(b.center) + b.half) for b in (floor, wall)]
    mesh = Environment((TriMesh(*terrain.box_union(c)),))
    gait = GaitParams()
    for yaw in (0.0, 0.7, 2.1):
        pose = flat_pose([2.3, 0.4], yaw)
        got = [find_flips_many([(pose, k) for k in range(3)], Obstacles(env), gait) for env in (prims, mesh)]
        assert len(got[0]) == len(got[1]) > 0
        for a, b in zip(got[0], got[1]):
            assert (a.pivot, a.lands) == (b.pivot, b.lands)
            assert abs(a.angle - b.angle) < 1e-6
            np.testing.assert_allclose(a.pose.spheres(), b.pose.spheres(), atol=1e-6)


def test_ericson_regions_cover_every_feature():
    a, ab, ac = np.zeros((7, 3)), np.tile([1.0, 0, 0], (7, 1)), np.tile([0, 1.0, 0], (7, 1))
    p = np.array([[-1, -1, 1], [2, -0.5, 1], [-0.5, 2, 1], [0.5, -1, 1], [-1, 0.5, 1], [1, 1, 1], [0.2, 0.2, 1]])
    q, feat = closest_on_triangles(p.astype(float), a, ab, ac)
    assert feat.tolist() == [0, 1, 2, 3, 4, 5, 6]
    np.testing.assert_allclose(q[5], [0.5, 0.5, 0])
    np.testing.assert_allclose(q[6], [0.2, 0.2, 0])


@pytest.mark.parametrize("suffix", [".obj", ".stl", ".ply", ".glb", ".gltf"])
def test_each_format_loads(tmp_path, suffix):
    trimesh = pytest.importorskip("trimesh")
    v, f = terrain.slab_with_pillar(half=10.0, pillar=(2.0, 2.0, 4.0))
    path = tmp_path / f"pillar{suffix}"
    trimesh.Trimesh(v, f, process=False).export(path)
    m = load_mesh(path, scale=2.0, offset=(1.0, 0.0, -1.0))
    ref = TriMesh(v * 2.0 + [1.0, 0.0, -1.0], f)
    assert m.n_triangles == ref.n_triangles
    rng = np.random.default_rng(1)
    p = rng.uniform([-25, -25, -8], [25, 25, 12], (2000, 3))
    np.testing.assert_allclose(m.sdf(p), ref.sdf(p), atol=1e-5)  # glTF stores float32 vertices
    assert m.top == pytest.approx(7.0)


def test_mesh_keys_and_relative_path(tmp_path):
    (tmp_path / "m").mkdir()
    terrain.write_obj(tmp_path / "m" / "ground.obj", *terrain.slab_with_pillar())
    (tmp_path / "s.toml").write_text('[scenario]\nstructure = "tower"\n[environment]\nkind = "mesh"\n'
                                     'path = "m/ground.obj"\nscale = 1.5\noffset = [0.0, 0.0, 3.0]\n'
                                     '[goal]\npoint = [0.0, 0.0, 20.0]\n[spawn]\narea = [[-20, -20], [-10, 20]]\n')
    sc = load(tmp_path / "s.toml")
    assert Path(sc.environment.path) == (tmp_path / "m" / "ground.obj").resolve()
    m = layout(sc).env.primitives[0]
    assert m.top == pytest.approx(1.5 * 6.0 + 3.0)
    with pytest.raises(ScenarioError, match="apply to kind = 'mesh' only"):
        parse({"scenario": {"structure": "tower"}, "environment": {"kind": "plane", "scale": 2.0}})
    with pytest.raises(ScenarioError, match="needs spawn.area"):
        parse({"scenario": {"structure": "tower"},
               "environment": {"kind": "mesh", "path": str(tmp_path / "m" / "ground.obj")}})


def test_drop_rests_a_robot_on_the_top_surface():
    env = Environment((TriMesh(*terrain.slab_with_pillar(pillar=(3.0, 3.0, 6.0))),))
    on_pillar = drop(env, flat_pose([0.0, 0.0], 0.3))
    assert on_pillar.spheres()[:, 2] == pytest.approx(7.0, abs=1e-6)
    beside = drop(env, flat_pose([8.0, 0.0], 1.0))
    assert beside.spheres()[:, 2] == pytest.approx(1.0, abs=1e-6)
    assert drop(env, flat_pose([60.0, 0.0], 0.0)) is None  # nothing under it
    assert drop(Environment((Plane(0.0),)), flat_pose([5.0, 5.0], 0.0)).p[2] == pytest.approx(1.0)


def test_spawn_area_applies_to_the_plane_too():
    sc = parse({"scenario": {"structure": "tower"}, "spawn": {"area": [[10.0, -2.0], [14.0, 2.0]]}})
    lay = layout(sc)
    rng = np.random.default_rng(5)
    for _ in range(5):
        pose = spawn_pose(sc, lay, 0, Structure(), Obstacles(lay.env), rng)
        assert 10.0 <= pose.p[0] <= 14.0 and -2.0 <= pose.p[1] <= 2.0
        assert pose.spheres()[:, 2] == pytest.approx(1.0, abs=1e-6)


def test_a_bad_mesh_is_a_mesh_error(tmp_path):
    with pytest.raises(MeshError, match="empty"):
        TriMesh(np.zeros((3, 3)), np.zeros((0, 3), int))
    with pytest.raises(MeshError, match="non-finite"):
        TriMesh([[0, 0, 0], [1, 0, 0], [np.nan, 1, 0]], [[0, 1, 2]])
    with pytest.raises(MeshError, match="zero area"):
        TriMesh([[0, 0, 0], [1, 0, 0], [2, 0, 0]], [[0, 1, 2]])
    with pytest.raises(MeshError, match="unknown format"):
        (tmp_path / "x.dae").write_text("x")
        load_mesh(tmp_path / "x.dae")


# -- the command line: one line on stderr, exit 2, nothing written ------------------------------

PILLAR_OBJ = terrain.obj_text(*terrain.slab_with_pillar(half=20.0, pillar=(3.0, 3.0, 6.0)))


def scenario_text(path='"pillar.obj"', scale="1.0", goal="[0.0, 0.0, 12.0]", area="[[-16.0, -16.0], [-10.0, 16.0]]"):
    return (f'[scenario]\nname = "mine"\nstructure = "tower"\nrobots = 2\n[environment]\nkind = "mesh"\n'
            f'path = {path}\nscale = {scale}\n[goal]\npoint = {goal}\n[spawn]\narea = {area}\n')


BAD = {
    "missing.toml": (scenario_text(path='"nowhere.obj"'), "cannot read mesh file"),
    "folder.toml": (scenario_text(path='"folder.obj"'), "not a regular file"),
    "garbage.toml": (scenario_text(path='"garbage.stl"'), "garbage.stl"),
    "empty.toml": (scenario_text(path='"empty.obj"'), "the mesh is empty"),
    "nan.toml": (scenario_text(path='"nan.obj"'), "non-finite vertices"),
    "zero_scale.toml": (scenario_text(scale="0"), "environment.scale must be > 0"),
    "neg_scale.toml": (scenario_text(scale="-2"), "environment.scale must be > 0"),
    "text_scale.toml": (scenario_text(scale='"big"'), "environment.scale must be a number"),
    "goal_inside.toml": (scenario_text(goal="[0.0, 0.0, 3.0]"), "lies inside the environment"),
    "no_surface.toml": (scenario_text(area="[[50.0, 50.0], [60.0, 60.0]]"), "has no surface of the environment"),
    "no_area.toml": (scenario_text().split("[spawn]")[0], "needs spawn.area"),
}


@pytest.mark.parametrize("name", sorted(BAD))
def test_bad_mesh_input_is_one_line_and_exit_2(tmp_path, name):
    text, fragment = BAD[name]
    (tmp_path / "pillar.obj").write_text(PILLAR_OBJ)
    (tmp_path / "folder.obj").mkdir()
    (tmp_path / "garbage.stl").write_bytes(b"solid x\nfacet normal oops\n" + os.urandom(64))
    (tmp_path / "empty.obj").write_text("# nothing\nv 0 0 0\n")
    (tmp_path / "nan.obj").write_text("v 0 0 0\nv 1 0 0\nv nan 1 0\nf 1 2 3\n")
    (tmp_path / name).write_text(text)
    before = sorted(p.name for p in tmp_path.rglob("*"))
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    p = subprocess.run([sys.executable, "-m", "rb_bullet.scenario", "--scenario-file", name], cwd=tmp_path,
                       env=env, capture_output=True, text=True, timeout=120)
    assert "Traceback" not in p.stderr, p.stderr
    assert p.returncode == 2, (p.returncode, p.stderr)
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and fragment in lines[0], p.stderr
    assert sorted(p.name for p in tmp_path.rglob("*")) == before


def test_bundled_mesh_scenarios_load_and_their_meshes_are_current():
    for name in ("stairs", "boulders"):
        sc = load(REPO / "scenarios" / f"{name}.toml")
        assert sc.environment.kind == "mesh" and layout(sc).env.primitives[0].n_triangles > 0
    p = subprocess.run([sys.executable, "tools/make_meshes.py", "--check"], cwd=REPO, capture_output=True,
                       text=True, timeout=120)
    assert p.returncode == 0, p.stderr


def test_a_mesh_runs_view_draws_the_mesh(tmp_path):
    """The view of a mesh run (from its summary alone) holds the mesh: the glb's environment and the page's data."""
    from rb_bullet.media.gltf import glb_bytes, read_glb_json
    from rb_bullet.media.scene import run_scene

    v, f = terrain.slab_with_pillar(half=10.0, pillar=(2.0, 2.0, 4.0))
    terrain.write_obj(tmp_path / "site.obj", v, f)
    summary = {"scenario": "mine", "structure": "tower", "seed": 0, "params": {"J": 5},
               "environment": {"kind": "mesh", "path": str(tmp_path / "site.obj"), "scale": 2.0,
                               "offset": [0.0, 0.0, 1.0], "triangles": len(f)}}
    structure = {"robots": [{"id": 0, "center": [0, 0, 10], "spheres": [[1.2, 0, 10], [-0.6, 1.04, 10],
                                                                         [-0.6, -1.04, 10]], "recruit": 0}],
                 "bonds": []}
    scene = run_scene(structure, summary)
    (env,) = scene.environment
    assert env["kind"] == "mesh" and len(env["faces"]) == len(f)
    assert max(p[2] for p in env["vertices"]) == pytest.approx(2.0 * 4.0 + 1.0)
    doc = read_glb_json(glb_bytes(scene))
    mesh = next(m for m in doc["meshes"] if m["name"] == "environment_0")
    assert doc["accessors"][mesh["primitives"][0]["indices"]]["count"] == 3 * len(f)
    summary["environment"]["path"] = str(tmp_path / "gone.obj")
    with pytest.raises(ValueError, match="the run's mesh environment"):
        run_scene(structure, summary)


def test_a_bridge_on_a_mesh_starts_each_side_in_its_area(tmp_path):
    """Side 0 in the area, side 1 in its mirror image (x negated); both lowered onto the blocks' tops.

    The edges are at the blocks' ends: a gap of 12 between the axes.
    """
    terrain.write_obj(tmp_path / "two.obj", *terrain.box_union([((-40, -15, -10), (-6, 15, 0)),
                                                                ((6, -15, -10), (40, 15, 0))]))
    sc = parse({"scenario": {"structure": "bridge"},
                "environment": {"kind": "mesh", "path": str(tmp_path / "two.obj"), "gap": 12.0},
                "goal": {"point": [5.0, 0.0, 1.0]}, "spawn": {"area": [[-24.0, -4.0], [-16.0, 4.0]]}})
    lay = layout(sc)
    assert lay.sides == 2 and lay.edges == [-6.0, 6.0]
    rng = np.random.default_rng(2)
    for side, (lo, hi) in ((0, (-24.0, -16.0)), (1, (16.0, 24.0))):
        pose = spawn_pose(sc, lay, side, Structure(), Obstacles(lay.env), rng)
        assert lo <= pose.p[0] <= hi and pose.spheres()[:, 2] == pytest.approx(1.0, abs=1e-6)
