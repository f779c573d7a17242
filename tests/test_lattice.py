"""The cube module's lattice: the environment as cells, and the pivots, against hand-derived cases.

The edge is 2.4 sphere radii (``cube.EDGE``); cell (i, j, k) is centered at
``origin + 2.4 (i, j, k)``.
"""

import math

import numpy as np
import pytest

from rb_bullet.core import config, cube, lattice
from rb_bullet.core.env import Box, Environment, Plane
from rb_bullet.core.layout import layout

A = cube.EDGE
GROUND = Environment((Plane(0.0),))


def ground_lattice(modules=(), **kw):
    lat = lattice.Lattice(GROUND, (0.0, 0.0, A / 2), **kw)
    for i, c in enumerate(modules):
        lat.place(c, i)
    return lat


def ends(ps):
    return sorted(p.end for p in ps)


def test_tower_origin_rests_modules_on_the_plane():
    lat = lattice.for_layout(layout(config.get("tower")))
    assert np.allclose(lat.center((0, 0, 0)), (0.0, 0.0, 1.2))
    assert lat.free((0, 0, 0)) and lat.is_env((0, 0, -1)) and lat.is_env((5, -3, -2))
    assert lat.cell_of((2.3, -2.5, 1.0)) == (1, -1, 0)


def test_ledge_ends_on_a_cell_boundary_at_the_cylinders_face():
    # ledge: slab top z = 0 for x <= 0, cylinder of radius 1 at x = 0, z = -1: its face at x = 1
    lat = lattice.for_layout(layout(config.get("cantilever")))
    assert np.allclose(lat.origin, (1.0 + 1.2, 0.0, 1.2))
    assert lat.is_env((-1, 0, -1))      # spans x in [-1.4, 1]: the slab and the cylinder
    assert lat.free((0, 0, -1))         # spans x in [1, 3.4]: touches the cylinder at x = 1 only
    assert lat.free((0, 0, -2)) and lat.free((-1, 0, -2))   # below the slab (z < -2): air


def test_far_ledge_of_a_gap_20_bridge_by_each_rule():
    # edges (cylinder axes) at x = -10 and 10; left face at -9 is a boundary: origin x = -7.8,
    # cell i = 7 spans x in [7.8, 10.2]: the far cylinder (x >= 9) overlaps it, but not its center (9, -1.2),
    # 1.02 from the far axis (10, -1)
    lay = layout(config.get("bridge").with_overrides(gap=20.0))
    over, center = lattice.for_layout(lay, "overlap"), lattice.for_layout(lay, "center")
    assert np.isclose(over.origin[0], -7.8)
    assert over.is_env((7, 0, -1)) and not center.is_env((7, 0, -1))
    assert over.is_env((8, 0, -1)) and center.is_env((8, 0, -1))   # center 11.4: inside the slab
    assert all(over.free((i, 0, -1)) for i in range(7))


def test_lattice_refuses_what_it_cannot_take():
    with pytest.raises(ValueError, match="env rule"):
        lattice.Lattice(GROUND, rule="voxel")
    with pytest.raises(ValueError, match="pitch"):
        lattice.Lattice(GROUND, pitch=0.0)
    with pytest.raises(ValueError, match="not free"):
        ground_lattice([(0, 0, 0), (0, 0, 0)])
    with pytest.raises(ValueError, match="mesh"):
        lattice.Lattice(Environment(("a mesh",)))


def test_a_lone_module_steps_four_ways_on_the_ground():
    ps = lattice.pivots(ground_lattice(), (0, 0, 0))
    assert ends(ps) == [(-1, 0, 0), (0, -1, 0), (0, 1, 0), (1, 0, 0)]
    step = next(p for p in ps if p.end == (1, 0, 0))
    # the edge between the bottom face and the +x face; axis t x s = x x -z = +y; a quarter turn
    assert np.allclose(step.edge_point, (1.2, 0.0, 0.0))
    assert np.allclose(step.edge_axis, (0.0, 1.0, 0.0))
    assert step.angle == pytest.approx(math.pi / 2)


def test_every_pivot_turns_its_center_onto_the_target():
    lat = ground_lattice([(0, 0, 0), (0, 0, 1), (1, 0, 0)])
    for start in [(-1, 0, 0), (0, 0, 2), (1, 0, 1), (0, 1, 0)]:
        ps = lattice.pivots(lat, start)
        assert ps
        for p in ps:
            assert np.allclose(lattice.rotate(lat.center(start), p), lat.center(p.end), atol=1e-12)


def test_climbing_a_wall_and_over_a_one_high_step():
    # beside a two-high column: a quarter turn up the wall to (1, 0, 1)
    ps = lattice.pivots(ground_lattice([(0, 0, 0), (0, 0, 1)]), (1, 0, 0))
    up = [p for p in ps if p.end == (1, 0, 1)]
    assert len(up) == 1 and up[0].angle == pytest.approx(math.pi / 2)
    assert np.allclose(up[0].edge_point, (1.2, 0.0, 2.4))     # the wall's edge at its face's top
    # beside one module: (1, 0, 1) would touch nothing; a half turn lands on top, (0, 0, 1)
    ps = lattice.pivots(ground_lattice([(0, 0, 0)]), (1, 0, 0))
    assert (1, 0, 1) not in ends(ps)
    over = [p for p in ps if p.end == (0, 0, 1)]
    assert len(over) == 1 and over[0].angle == pytest.approx(math.pi)
    # the rest: steps on the ground (to (1, +-1, 0) about the ground's edge and about the module's), forward
    # to (2, 0, 0), and half turns about the module's side edges onto its sides, (0, +-1, 0)
    assert len(ps) == 8
    assert set(ends(ps)) == {(0, 0, 1), (1, -1, 0), (1, 1, 0), (2, 0, 0), (0, -1, 0), (0, 1, 0)}


def test_clearance_swept_against_path():
    # a module above blocks every turn of the one below under "swept" (each sweeps the cell up from the
    # start: the ground below, or the module above); "path" takes 4 steps on the ground, 4 quarter turns
    # about the upper module's edges onto the same cells, and 4 half turns up beside the upper module
    lat = ground_lattice([(0, 0, 1)])
    assert lattice.pivots(lat, (0, 0, 0), "swept") == []
    ps = lattice.pivots(lat, (0, 0, 0), "path")
    assert len(ps) == 12
    assert set(ends(ps)) == {(1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0),
                             (1, 0, 1), (-1, 0, 1), (0, 1, 1), (0, -1, 1)}
    # a swept cell held: a module at (1, 0, 1) (up from the target) stops the step to (1, 0, 0)
    assert (1, 0, 0) not in ends(lattice.pivots(ground_lattice([(1, 0, 1)]), (0, 0, 0)))
    assert (1, 0, 0) in ends(lattice.pivots(ground_lattice([(1, 0, 1)]), (0, 0, 0), "path"))


def test_half_turn_needs_the_cells_beyond_the_edge():
    # over the top of a column's edge: (0, 0, 2) -> (1, 0, 1); a module at (2, 0, 1) sits in its sweep
    lat = ground_lattice([(0, 0, 0), (0, 0, 1)])
    assert (1, 0, 1) in ends(lattice.pivots(lat, (0, 0, 2)))
    lat.place((2, 0, 1), 2)
    assert (1, 0, 1) not in ends(lattice.pivots(lat, (0, 0, 2)))


def test_hanging_under_a_ceiling_only_when_allowed():
    # under a ceiling of two modules, far above the ground: a quarter turn to (1, 0, 5) ends with the
    # only contact above; the half turns up beside (0, 0, 6) end with a contact at the side
    lat = ground_lattice([(0, 0, 6), (1, 0, 6)])
    beside = [(-1, 0, 6), (0, -1, 6), (0, 1, 6)]
    assert ends(lattice.pivots(lat, (0, 0, 5), hang=True)) == sorted(beside + [(1, 0, 5)])
    assert ends(lattice.pivots(lat, (0, 0, 5), hang=False)) == beside
    with pytest.raises(ValueError, match="clearance"):
        lattice.pivots(lat, (0, 0, 5), "none")


def test_a_box_wall_is_cells_too():
    env = Environment((Plane(0.0), Box((4.8, 0.0, 2.4), (1.2, 10.0, 2.4))))  # x in [3.6, 6.0], z in [0, 4.8]
    lat = lattice.Lattice(env, (0.0, 0.0, A / 2))
    assert lat.is_env((2, 0, 0)) and lat.is_env((2, 0, 1)) and not lat.is_env((2, 0, 2))
    assert not lat.is_env((1, 0, 0)) and not lat.is_env((3, 0, 0))
    # beside the wall, up it by a quarter turn (the wall's cell (2, 0, 1) touches (1, 0, 1))
    assert (1, 0, 1) in ends(lattice.pivots(lat, (1, 0, 0)))
