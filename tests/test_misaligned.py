"""A bridge whose far ledge is turned and moved sideways: the keys, the geometry, and the two lattices.

Expected values are worked by hand: turns of 30, 45 and 90 degrees, cells of
edge 2.4 (half 1.2), a turned square's half diagonal 1.2 sqrt 2 = 1.697.
"""

import dataclasses
import math
import subprocess
import sys

import numpy as np
import pytest

from rb_bullet.core import config, cube, lattice_build, lattice_pair
from rb_bullet.core.config import ScenarioError
from rb_bullet.core.env import Box, Cylinder, Environment, Motion, Turned, ledge, rectangles_overlap
from rb_bullet.core.envspec import EnvSpec
from rb_bullet.core.lattice import Lattice
from rb_bullet.core.layout import layout, touches_far
from rb_bullet.experiments.misaligned_study import scenario

A = cube.EDGE
H = A / 2


# -- the keys ---------------------------------------------------------------

@pytest.mark.parametrize("kw, words", [
    (dict(kind="gap", far_yaw=61.0), "environment.far_yaw must be <= 60"),
    (dict(kind="gap", far_yaw=-90), "environment.far_yaw must be >= -60"),
    (dict(kind="gap", far_yaw="ten"), "environment.far_yaw must be a number"),
    (dict(kind="gap", far_yaw=True), "environment.far_yaw must be a number"),
    (dict(kind="gap", far_offset=float("inf")), "environment.far_offset must be finite"),
    (dict(kind="gap", far_offset=30.5), "environment.far_offset must be <= 30"),
    (dict(kind="ledge", far_offset=1.2), "apply to kind = 'gap' only"),
    (dict(kind="plane", far_yaw=5.0), "apply to kind = 'gap' only"),
])
def test_bad_keys_are_refused_naming_the_key(kw, words):
    with pytest.raises(ScenarioError, match=words):
        EnvSpec(**kw)


def test_the_keys_are_read_from_a_scenario_file():
    base = {"scenario": {"name": "b", "structure": "bridge", "robots": 10}, "params": {"F": 25.0},
            "environment": {"kind": "gap", "gap": 20.0, "far_yaw": 15.0, "far_offset": 1.2},
            "goal": {"point": [5.0, 0.0, 1.0]}}
    sc = config.parse(base)
    assert (sc.environment.far_yaw, sc.environment.far_offset) == (15.0, 1.2)


def test_a_bad_key_on_the_command_line_is_one_line_and_status_2(tmp_path):
    f = tmp_path / "b.toml"
    f.write_text('[scenario]\nname = "b"\nstructure = "bridge"\nrobots = 3\n[environment]\nkind = "gap"\n'
                 'gap = 20.0\nfar_yaw = 75.0\n[goal]\npoint = [5.0, 0.0, 1.0]\n')
    cmd = [sys.executable, "-m", "rb_bullet.scenario", "--scenario-file", str(f), "--out", str(tmp_path / "o")]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "far_yaw must be <= 60" in lines[0], out.stderr
    assert not (tmp_path / "o").exists()


# -- the geometry, by hand --------------------------------------------------

def test_a_motion_shifts_along_y_then_turns_about_its_pivot():
    m = Motion.about(math.pi / 2, (10.0, 0.0), 1.2)
    # (11, 0) -> shifted (11, 1.2) -> turned 90 degrees about (10, 0): (10 - 1.2, 1)
    assert np.allclose(m.points(np.array([11.0, 0.0, 3.0])), [8.8, 1.0, 3.0])
    assert np.allclose(m.inverse().points(np.array([8.8, 1.0, 3.0])), [11.0, 0.0, 3.0])


def test_a_turned_box_and_cylinder_by_hand():
    b = Turned(Box((0.0, 0.0, 0.0), (2.0, 1.0, 1.0)), math.pi / 2)   # now 1 along x, 2 along y
    assert float(b.sdf(np.array([3.0, 0.0, 0.0]))) == pytest.approx(2.0)
    assert float(b.sdf(np.array([0.0, 3.0, 0.0]))) == pytest.approx(1.0)
    assert np.allclose(b.closest(np.array([3.0, 0.0, 0.0])), [1.0, 0.0, 0.0])
    c = Turned(Cylinder((0.0, 0.0, 0.0), 1.0, 5.0, "y"), math.pi / 4)  # its axis along (-1, 1) / sqrt 2
    p = np.array([2.0, 2.0, 0.0])                                       # 2 sqrt 2 off the axis, sideways
    assert float(c.sdf(p)) == pytest.approx(2 * math.sqrt(2) - 1)
    assert np.allclose(c.lo[2], -1.0) and np.allclose(c.hi[2], 1.0)
    # the lattice's overlap test: a cell just clear of the turned box's face, and one a hair into it
    assert not b.overlaps_box(np.array([1.0, -0.5, -0.5]), np.array([2.0, 0.5, 0.5]))
    assert b.overlaps_box(np.array([0.99, -0.5, -0.5]), np.array([2.0, 0.5, 0.5]))
    # seen from above the axis is the line x = -y: the cell [0.5, 1.5] x [-1.5, -0.5] straddles it
    assert c.overlaps_box(np.array([0.5, -1.5, -0.5]), np.array([1.5, -0.5, 0.5]))
    # the cell [1, 2]^2 is sqrt 2 from the axis at its corner (1, 1): more than the radius 1
    assert not c.overlaps_box(np.array([1.0, 1.0, -0.5]), np.array([2.0, 2.0, 0.5]))


def test_squares_turned_45_degrees_overlap_as_the_half_diagonal_says():
    # a square of half 1.2 at the origin; another turned 45 degrees reaches 1.697 toward it
    d = math.sqrt(2) * H
    for x, want in ((H + d - 1e-3, True), (H + d + 1e-3, False), (2 * H, True)):
        assert rectangles_overlap((0, 0), (H, H), 0.0, (x, 0.0), (H, H), math.pi / 4) is want
    assert not rectangles_overlap((0, 0), (H, H), 0.0, (2 * H, 0.0), (H, H), 0.0)   # face to face: touching


def test_the_layout_turns_the_far_ledge_and_its_goal():
    lay = layout(scenario(20.0, 30.0, 0.0, 0))
    # side 0's goal: 5 beyond the far edge (x = 10), 1 up, turned 30 degrees about (10, 0)
    assert np.allclose(lay.goals[0], [10 + 5 * math.cos(math.pi / 6), 5 * math.sin(math.pi / 6), 1.0])
    assert np.allclose(lay.goals[1], [-15.0, 0.0, 1.0])
    # the far cylinder's axis runs through (10, 0, -1) along (-sin 30, cos 30)
    env = Environment(lay.ledges[1])
    on_axis = np.array([10 - 4 * math.sin(math.pi / 6), 4 * math.cos(math.pi / 6), -1.0])
    assert float(env.sdf(on_axis + np.array([0.0, 0.0, 2.0]))) == pytest.approx(1.0)
    # a contact on top of the far ledge is a crossing for side 0, not for side 1
    top = [(0, "env", np.array([12.0, 0.0, 0.0]))]
    assert touches_far(top, lay, 0) and not touches_far(top, lay, 1)


def test_angle_0_offset_0_is_the_paper_bridge():
    lay = layout(scenario(20.0, 0.0, 0.0, 0))
    assert lay.far is None
    assert lay.env.primitives == ledge(-10.0, +1, 1.0) + ledge(10.0, -1, 1.0)
    assert np.allclose(lay.goals[0], [15.0, 0.0, 1.0]) and np.allclose(lay.goals[1], [-15.0, 0.0, 1.0])


def test_angle_0_lattice_runs_are_todays():
    for gap, seed in ((20.0, 0), (25.0, 1)):
        sc = scenario(gap, 0.0, 0.0, seed, robots=30)
        a, b = lattice_build.run(sc).files(), lattice_pair.run(sc).files()
        for name in ("structure.json", "pivots.json", "growth.csv"):
            strip = (lambda t: t) if name != "growth.csv" else (lambda t: [r.rsplit(",", 1)[0] for r in t.splitlines()])
            assert strip(a[name]) == strip(b[name]), name


# -- two lattices -----------------------------------------------------------

def _pair(yaw: float, offset: float):
    return lattice_pair.pair(layout(scenario(20.0, yaw, offset, 0)), "overlap")


def test_two_turned_lattices_never_overlap_by_hand():
    near, far = _pair(45.0, 0.0)
    # a far module whose cube sits, in the world, one pitch beyond a near cell along x, turned 45 degrees
    cell = (3, 0, 0)
    goal_world = near.center(cell) + np.array([A, 0.0, 0.0])
    fcell = far.cell_of(far.to_world.inverse().points(goal_world))
    assert np.allclose(far.world(fcell), goal_world, atol=1.3)   # the far cell nearest that point
    far.place(fcell, 0)
    # its turned square reaches 1.697 from its center: every near cell within 1.2 + 1.697 is blocked
    c = far.world(fcell)
    for dx in range(-3, 4):
        for dy in range(-3, 4):
            cc = (cell[0] + dx, dy, 0)
            d = near.center(cc)[:2] - c[:2]
            if max(abs(d)) < H - 1e-6:   # the far module's center inside the near cube: surely overlapping
                assert near.blocked(cc)
            if np.linalg.norm(d) >= H * math.sqrt(2) + math.sqrt(2) * H + 1e-6:   # beyond both circumradii
                assert not near.blocked(cc)
    assert not near.blocked((cell[0], 0, 1))   # a layer up: clear
    assert far.at(fcell) == 0 and near.at(near.cell_of(c)) is None   # not a neighbour to the near side


def _inside(p, center, yaw):
    q = Motion(-yaw).points(np.asarray(p) - center)
    return np.all(np.abs(q) < H - 1e-6, axis=-1)


def test_a_misaligned_run_never_overlaps_and_never_bonds_across():
    sc = scenario(25.0, 15.0, 1.2, 0, robots=40)
    res = lattice_pair.run(sc)
    sides = np.array([r["side"] for r in res.robot_info])
    cen = res.centers
    yaw = [0.0, math.radians(15.0)]
    g = np.linspace(-H + 0.01, H - 0.01, 9)
    grid = np.array([[x, y, z] for x in g for y in g for z in g])
    for i in np.nonzero(sides == 0)[0]:
        pts = cen[i] + grid   # points of the near cube (axis-aligned)
        for j in np.nonzero(sides == 1)[0]:
            if np.linalg.norm(cen[i] - cen[j]) < 2 * A:
                assert not _inside(pts, cen[j], yaw[1]).any(), (i, j)
    assert all(b is None or sides[a] == sides[b] for a, _, b in res.bonds)
    assert len(res.rows) > 2 and (sides == 1).any()


def test_a_turned_far_half_does_not_bond_to_the_near_half():
    for yaw, offset, bonds in ((15.0, 0.0, False), (0.0, 1.2, False), (0.0, 2.4, True)):
        near, far = _pair(yaw, offset)
        cell = (3, 0, 0)
        point = near.center(cell) + np.array([A, 0.0, 0.0])   # where a module face to face would be
        fcell = far.cell_of(far.to_world.inverse().points(point))
        far.place(fcell, 7)
        touching = [who for _, who in near.contacts(cell)]
        assert (7 in touching) is bonds, (yaw, offset)


def test_the_study_command_refuses_bad_seeds_in_one_line():
    out = subprocess.run([sys.executable, "tools/misaligned_study.py", "run", "--seeds", "x", "--out", "a.jsonl.gz"],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 2 and len(out.stderr.strip().splitlines()) == 1
    assert "--seeds must be a whole number" in out.stderr


def test_same_seed_same_misaligned_run():
    sc = dataclasses.replace(scenario(20.0, 30.0, 1.2, 4, robots=20))
    a, b = lattice_pair.run(sc).files(), lattice_pair.run(sc).files()
    assert a["structure.json"] == b["structure.json"] and a["pivots.json"] == b["pivots.json"]


def test_a_plain_lattice_is_unchanged_by_the_support_rule():
    # the support test reads at(): a plain lattice's at() is None exactly where free() is True
    lat = Lattice(Environment((Box((0.0, 0.0, -1.0), (10.0, 10.0, 1.0)),)), (0.0, 0.0, H))
    lat.place((0, 0, 0), 0)
    for c in ((0, 0, 0), (0, 0, -1), (1, 0, 0), (0, 0, 1)):
        assert (lat.at(c) is None) == lat.free(c)


def test_stored_records_rerun():
    from pathlib import Path

    from rb_bullet.experiments.archive import read
    from rb_bullet.experiments.misaligned_study import run_one

    stored = Path(__file__).resolve().parent.parent / "docs" / "records" / "robots-misaligned.jsonl.gz"
    recs = {(r["robot"], r["gap"], r["far_yaw"], r["far_offset"], r["seed"]): r for r in read(stored)}
    for key in (("cube", 20.0, 45.0, 1.2, 3), ("cube", 25.0, 0.0, 0.0, 2), ("fireant3d", 20.0, 45.0, 0.0, 1)):
        new, old = run_one(*key), recs[key]
        for f in ("crossed", "robots_to_cross", "robots", "halves_bonded", "stop_reasons", "reach"):
            assert new[f] == old[f], (key, f)


def test_the_view_draws_the_turned_far_ledge():
    from rb_bullet.media.scene import _clip_environment, run_environment

    summary = {"structure": "bridge", "scenario": "bridge", "params": {"gap": 20.0, "far_yaw": 30.0,
                                                                       "far_offset": 1.2}}
    env = run_environment(summary)
    assert env.primitives == layout(scenario(20.0, 30.0, 1.2, 0)).env.primitives
    meshes = [d for d in _clip_environment(env, np.array([[0.0, 0.0, 1.0]])) if d["kind"] == "mesh"]
    assert len(meshes) == 3   # the far ledge's slab, cylinder and the ground behind, turned
    turned = [p for p in env.primitives if isinstance(p, Turned)]
    for d, prim in zip(meshes, turned):
        v = np.array(d["vertices"])
        assert np.abs(prim.sdf(v)).max() < 1e-5   # every vertex on the primitive's surface


def test_a_misaligned_cube_bridge_is_not_replayed_for_media(tmp_path):
    f = tmp_path / "b.toml"
    f.write_text('[scenario]\nname = "b"\nstructure = "bridge"\nrobots = 3\n[robot]\nkind = "cube"\n'
                 '[environment]\nkind = "gap"\ngap = 20.0\nfar_yaw = 15.0\n[goal]\npoint = [5.0, 0.0, 1.0]\n')
    cmd = [sys.executable, "-m", "rb_bullet.scenario", "--scenario-file", str(f), "--out", str(tmp_path / "o"),
           "--snapshot", str(tmp_path / "s.png")]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert out.returncode == 2 and len(out.stderr.strip().splitlines()) == 1, out.stderr
    assert "one lattice" in out.stderr and not (tmp_path / "s.png").exists()
    assert not (tmp_path / "o").exists()   # refused before anything is created, the output folder too


def test_the_one_lattice_loop_refuses_a_moved_far_ledge():
    with pytest.raises(ScenarioError, match="core.lattice_pair.run"):
        lattice_build.run(scenario(20.0, 5.0, 0.0, 0, robots=3))
