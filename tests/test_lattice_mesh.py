"""The lattice on a mesh environment and starts in a spawn area (``core.lattice_mesh``).

Expected cells come from hand counts: cell ``i`` of pitch 2.4 about origin 0
spans ``(2.4 i - 1.2, 2.4 i + 1.2)`` along each axis, and an axis-aligned box
overlaps it when their open intervals meet on every axis.
"""

import dataclasses
import json

import numpy as np
import pytest

from rb_bullet.core import cube, lattice, lattice_build, terrain
from rb_bullet.core.config import ScenarioError, get, parse
from rb_bullet.core.lattice_mesh import (
    MeshLattice,
    area_cell,
    for_layout,
    ground_z,
    mesh_cells,
    triangles_cross_box,
    underside,
)
from rb_bullet.core.layout import layout
from rb_bullet.core.mesh import TriMesh

A = cube.EDGE


def box_mesh(lo, hi):
    return TriMesh(*terrain.box_union([(lo, hi)]))


def test_a_box_mesh_gives_the_hand_counted_cells():
    # x (-1.0, 3.7) meets cells 0 (-1.2, 1.2), 1 (1.2, 3.6) and 2 (3.6, 6.0), not -1 (ends at -1.2 < -1.0);
    # y (-1.2, 1.2) only cell 0 (touching its neighbours is not overlapping); z (-5, 0.5) cells 0, -1, -2
    got = mesh_cells(box_mesh((-1.0, -1.2, -5.0), (3.7, 1.2, 0.5)), (0.0, 0.0, 0.0))
    assert got == {(i, 0, k) for i in (0, 1, 2) for k in (0, -1, -2)}
    # the center rule: centers 0 and 2.4 in x (4.8 > 3.7), 0 in y, 0, -2.4 and -4.8 in z
    got = mesh_cells(box_mesh((-1.0, -1.2, -5.0), (3.7, 1.2, 0.5)), (0.0, 0.0, 0.0), rule="center")
    assert got == {(i, 0, k) for i in (0, 1) for k in (0, -1, -2)}


def test_a_solid_inside_a_cell_away_from_its_center_is_found():
    # a small box in cell (1, 0, 0)'s corner: its center (2.4, 0, 0) lies outside, the surface crosses the cell
    got = mesh_cells(box_mesh((2.6, 0.3, 0.3), (3.3, 1.0, 1.0)), (0.0, 0.0, 0.0))
    assert got == {(1, 0, 0)}
    # the same box, cell centers moved to x = 2.0 + 2.4 i: cell 0 spans (0.8, 3.2) and cell 1 (3.2, 5.6), both met
    got = mesh_cells(box_mesh((2.6, 0.3, 0.3), (3.3, 1.0, 1.0)), (2.0, 0.0, 0.0))
    assert got == {(0, 0, 0), (1, 0, 0)}


def test_a_slanted_face_by_the_separating_axes():
    # the triangle in the plane x + y + z = 3 with corners (3, 0, 0), (0, 3, 0), (0, 0, 3) meets the open cube
    # |x| < h at the origin when the plane passes inside it (3 < 3 h): h = 1.5 yes, h = 1 (the plane through
    # its corner (1, 1, 1) only) no
    a, b, c = (np.array([[3.0, 0, 0]]), np.array([[0, 3.0, 0]]), np.array([[0, 0, 3.0]]))
    assert triangles_cross_box(a, b, c, (0, 0, 0), 1.5).tolist() == [True]
    assert triangles_cross_box(a, b, c, (0, 0, 0), 1.0).tolist() == [False]
    # a triangle beside the cube, its box overlapping the cube's but the triangle not: (2.5, -1, 0.5),
    # (-1, 2.5, 0.5), (2.5, 2.5, 0.5): its hypotenuse x + y = 1.5 passes the corner (1, 1) of the cube h = 1
    # at distance (2 - 1.5) / sqrt 2 inside, so they meet; with x + y = 2.5 they do not
    for s, want in ((1.5, True), (2.5, False)):
        a, b, c = (np.array([[s + 1, -1.0, 0.5]]), np.array([[-1.0, s + 1, 0.5]]), np.array([[s + 1, s + 1, 0.5]]))
        assert triangles_cross_box(a, b, c, (0, 0, 0), 1.0).tolist() == [want]


def test_ground_and_underside():
    m = box_mesh((-5.0, -5.0, -2.0), (5.0, 5.0, 1.5))
    z = ground_z(m, [[0.0, 0.0], [4.9, -4.9], [6.0, 0.0]])
    assert z[0] == pytest.approx(1.5, abs=1e-9) and z[1] == pytest.approx(1.5, abs=1e-9) and np.isnan(z[2])
    # a sphere of radius 1 at height 2 over r = 0.6: 2 - sqrt(1 - 0.36) = 1.2; a module's bottom face 1.2 below
    xy = np.array([[0.6, 0.0], [3.0, 0.0]])
    assert underside([[0.0, 0.0, 2.0]], "sphere", xy, 1.0)[0] == pytest.approx(1.2)
    assert np.isinf(underside([[0.0, 0.0, 2.0]], "sphere", xy, 1.0)[1])
    assert underside([[0.0, 0.0, 2.0]], "cube", xy, 1.2)[0] == pytest.approx(0.8)


def mesh_tower(tmp_path, robots=12, seed=0):
    # a floor (top z = 0) with a block on it, x and y (-1.2, 1.2), z up to 2.0: cells (0, 0, 0) and the floor's
    path = tmp_path / "block.obj"
    terrain.write_obj(path, *terrain.box_union([((-12.0, -12.0, -2.0), (12.0, 12.0, 0.0)),
                                                ((-1.2, -1.2, 0.0), (1.2, 1.2, 2.0))]))
    return parse({"scenario": {"name": "block", "structure": "tower", "robots": robots, "seed": seed},
                  "robot": {"kind": "cube"}, "environment": {"kind": "mesh", "path": str(path)},
                  "goal": {"point": [0.0, 0.0, 10.0]}, "spawn": {"area": [[-10.0, -3.0], [-6.0, 3.0]]}},
                 source="<block>")


def env_by_hand(cell):
    # the floor: x, y (-12, 12), z (-2, 0); the block: x, y (-1.2, 1.2), z (0, 2); origin z 1.2 (the floor's top
    # a cell boundary): cell k spans z (2.4 k, 2.4 k + 2.4)
    i, j, k = cell

    def meets(c, lo, hi):
        return c - 1.2 < hi - 1e-9 and c + 1.2 > lo + 1e-9

    x, y, z = A * i, A * j, A * k + 1.2
    floor = meets(x, -12, 12) and meets(y, -12, 12) and meets(z, -2, 0)
    block = meets(x, -1.2, 1.2) and meets(y, -1.2, 1.2) and meets(z, 0, 2)
    return floor or block


def test_the_lattice_of_a_mesh_layout(tmp_path):
    sc = mesh_tower(tmp_path)
    lat = for_layout(layout(sc), area=sc.spawn.area)
    assert isinstance(lat, MeshLattice)
    assert lat.origin.tolist() == pytest.approx([0.0, 0.0, 1.2])
    for cell in [(i, j, k) for i in range(-6, 7) for j in range(-6, 7) for k in range(-2, 3)]:
        assert lat.is_env(cell) == env_by_hand(cell), cell
    rng = np.random.default_rng(3)
    for _ in range(20):  # starts over the area's floor, layer 0, in columns of the area
        c = area_cell(sc.spawn.area, lat, 0, rng)
        assert c[2] == 0 and -10.0 - 1.2 <= A * c[0] <= -6.0 + 1.2 and abs(A * c[1]) <= 3.0 + 1.2


def test_a_start_rests_on_the_highest_environment_cell(tmp_path):
    sc = mesh_tower(tmp_path)
    lat = for_layout(layout(sc), area=sc.spawn.area)
    # an area of one column over the block (cell (0, 0, 0) is the block's): the start is (0, 0, 1)
    assert area_cell(((-0.5, -0.5), (0.5, 0.5)), lat, 0, np.random.default_rng(0)) == (0, 0, 1)
    lat.place((0, 0, 1), 0)
    with pytest.raises(Exception, match="spawn area"):  # held: no start after every try
        area_cell(((-0.5, -0.5), (0.5, 0.5)), lat, 0, np.random.default_rng(0))


def strip(files):
    s = json.loads(files["summary.json"])
    s.pop("wall_s")
    rows = [line.rsplit(",", 1)[0] for line in files["growth.csv"].splitlines()]  # wall_s is the last column
    return s, rows, files["structure.json"], files["pivots.json"]


def test_a_cube_run_on_a_mesh_is_deterministic_and_rests_on_the_environment(tmp_path):
    sc = mesh_tower(tmp_path)
    a, b = lattice_build.run(sc), lattice_build.run(sc)
    assert strip(a.files()) == strip(b.files())
    assert len(a.cells) == 12 and a.end == "robots"
    cells = set(a.cells)
    for c in a.cells:
        assert not env_by_hand(c)
        # each module touches the environment or another module, face to face
        assert any(env_by_hand(lattice.add(c, n)) or lattice.add(c, n) in cells for n in lattice.FACES)
    env_bonds = [(m, f) for m, f, who in a.bonds if who is None]
    assert env_bonds
    for m, f in env_bonds:  # every environment bond is a face on a cell of the mesh's solid
        assert env_by_hand(lattice.add(a.cells[m], lattice.FACES[f]))
    # the tower stands on the block: a module above (0, 0, 0), the block's cell
    assert (0, 0, 1) in cells


def test_the_existing_runs_do_not_change(monkeypatch):
    # the plain layouts' lattices and starts, as before: core.lattice.for_layout and the kind's spawn rule
    def plain(sc):
        return {k: strip(lattice_build.run(dataclasses.replace(get(k), robots=8, seed=sc)).files())
                for k in ("tower", "bridge")}

    now = plain(1)
    monkeypatch.setattr(lattice_build, "for_layout", lambda lay, rule, area=None: lattice.for_layout(lay, rule))
    monkeypatch.setattr(lattice_build, "area_cell", None)  # no scenario of these has an area
    assert plain(1) == now


def test_the_lattice_takes_meshes_and_areas_but_not_several_active():
    boulders = dataclasses.replace(get("boulders"), robot="cube", robots=2)
    lattice_build.check(boulders)  # a mesh and a spawn area: taken
    with pytest.raises(ScenarioError, match="active"):
        lattice_build.check(dataclasses.replace(boulders, active=2))


def test_the_footprint_measures_by_hand():
    from rb_bullet.core.env import Environment, Plane
    from rb_bullet.experiments.uneven_study import conformance

    flat = Environment((Plane(0.0),))
    # a module resting on the plane: its square 2.4 x 2.4, every column on the ground
    got = conformance(flat, "cube", [[0.0, 0.0, 1.2]])
    assert got["footprint"] == pytest.approx(5.76, abs=0.01)
    assert got["contact_share"] == 1.0 and got["clearance"] == pytest.approx(0.0) and got["depth"] == 0.0
    # one edge up (resting on a cell the ground only grazes): every column 2.4 above the ground, none in contact
    got = conformance(flat, "cube", [[0.0, 0.0, 3.6]])
    assert got["contact_share"] == 0.0 and got["clearance"] == pytest.approx(2.4)
    # a sphere resting on the plane: the gap 1 - sqrt(1 - r^2) over its disk (area pi) averages 1/3; within 0.2
    # where r < 0.6, a share 0.36
    got = conformance(flat, "sphere", [[0.0, 0.0, 1.0]])
    assert got["footprint"] == pytest.approx(np.pi, rel=0.02)
    assert got["clearance"] == pytest.approx(1 / 3, abs=0.01) and got["contact_share"] == pytest.approx(0.36, abs=0.02)
    # half an edge sunk into the ground: every column 1.2 inside
    got = conformance(flat, "cube", [[0.0, 0.0, 0.0]])
    assert got["inside_share"] == 1.0 and got["depth"] == pytest.approx(1.2)


def test_a_stored_uneven_record_reruns():
    from rb_bullet.experiments import archive, uneven_study

    stored = next(r for r in archive.read(uneven_study.RECORDS) if r["run_id"] == "boulders-cube-s0")
    again = uneven_study.one_run("boulders", "cube", 0)
    for rec in (stored, again):
        rec.pop("cpu_s")
    assert again == stored


def test_the_lattice_stands_on_the_lowest_ground_under_the_area(tmp_path):
    from rb_bullet.core.lattice_mesh import ground_height

    lay = layout(mesh_tower(tmp_path))
    # over the block (top 2.0) and the floor around it (top 0): the floor; over the block alone: its top
    assert ground_height(lay, ((-3.0, -3.0), (3.0, 3.0))) == pytest.approx(0.0, abs=1e-9)
    assert ground_height(lay, ((-1.0, -1.0), (1.0, 1.0))) == pytest.approx(2.0, abs=1e-9)
    assert ground_height(lay, ((30.0, 30.0), (40.0, 40.0))) is None  # beyond the mesh


def test_a_cube_run_on_a_mesh_replays_in_bullet_touching_nothing(tmp_path):
    from rb_bullet.sim.cube_replay import modules_of, replay

    res = lattice_build.run(mesh_tower(tmp_path, robots=6))
    rr = replay(res.layout.env, modules_of(res), origin=tuple(res.lattice.origin))
    assert rr.results and rr.ok, rr.failures()[:2]  # every pivot lands on its cell and enters no solid
    assert [tuple(c) for c in rr.cells] == list(res.cells)
