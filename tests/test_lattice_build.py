"""ReactiveBuild on the lattice module: Algorithm 2's face zones, Algorithm 1's climb, and the build loop.

Expected cells and values are derived by hand from the rules in
``core.lattice`` and ``core.lattice_climb`` (cells of edge 2.4).
"""

import dataclasses
import math

import numpy as np
import pytest

from rb_bullet.core import config, cube, lattice
from rb_bullet.core.config import ScenarioError
from rb_bullet.core.env import Environment, Plane
from rb_bullet.core.lattice_build import LatticeParams, run
from rb_bullet.core.lattice_climb import ClimbParams, climb, recruited, zone_values

A = cube.EDGE
PX, MX, PY = 0, 1, 2


def ground(modules=()):
    lat = lattice.Lattice(Environment((Plane(0.0),)), (0.0, 0.0, A / 2))
    for i, c in enumerate(modules):
        lat.place(c, i)
    return lat


def rng():
    return np.random.default_rng(0)


def test_zone_values_drop_one_a_hop():
    # three in a row, 0 -(+x)- 1 -(+x)- 2, module 0 recruits 3: its six faces 3; module 1's face on it
    # (-x) 2 and its other faces 1 (a bond and a move inside the module); module 2's face on module 1's
    # +x face (value 1) gets 0
    z = zone_values([3, 0, 0], [(0, PX, 1), (1, PX, 2), (0, 5, None)], 3)
    assert z[0].tolist() == [3] * 6
    assert z[1].tolist() == [1, 2, 1, 1, 1, 1]
    assert z[2].tolist() == [0] * 6
    # two sources, 2 and 4 either side of module 1: its +x face 3 (a bond from 4), every other face 2 (from
    # 4 through its +x face; from 2 its -x face would get only 1)
    z = zone_values([2, 0, 4], [(0, PX, 1), (1, PX, 2)], 3)
    assert z[1].tolist() == [3, 2, 2, 2, 2, 2]
    with pytest.raises(ValueError, match=">= 0"):
        zone_values([-1], [], 1)


def test_a_climber_is_recruited_by_the_face_it_touches():
    lat = ground([(0, 0, 0), (1, 0, 0), (2, 0, 0)])
    z = zone_values([3, 0, 0], [(0, PX, 1), (1, PX, 2)], 3)
    assert recruited(lat, (1, 1, 0), z)            # on module 1's +y face, value 1
    assert not recruited(lat, (2, 1, 0), z)        # on module 2's +y face, value 0
    assert not recruited(lat, (1, 1, 0), None)
    # the face touched is the module's own: module 1's -y face (on module 3, recruiting 2) holds 1, its +y
    # face 0; a climber at (1, 1, 0) touches the +y face
    lat = ground([(0, 0, 0), (1, 0, 0), (2, 0, 0), (1, -1, 0)])
    z = zone_values([0, 0, 0, 2], [(0, PX, 1), (1, PX, 2), (3, PY, 1)], 4)
    assert z[1].tolist() == [0, 0, 0, 1, 0, 0]
    assert not recruited(lat, (1, 1, 0), z) and recruited(lat, (1, -2, 0), z)


def test_walks_to_the_goal_and_stops_past_it():
    # the goal over cell (0, 0, 0) at its height: three steps, then every step is farther
    c = climb(ground(), (3, 0, 0), (0.0, 0.0, A / 2), None, ClimbParams(), rng())
    assert [p.end for p in c.pivots] == [(2, 0, 0), (1, 0, 0), (0, 0, 0)]
    assert c.cell == (0, 0, 0) and c.reason == "reversal"
    assert all(p.angle == pytest.approx(math.pi / 2) for p in c.pivots)
    c = climb(ground(), (3, 0, 0), (0.0, 0.0, A / 2), None, ClimbParams(max_flips=2), rng())
    assert c.cell == (1, 0, 0) and c.reason == "budget"


def test_climbs_a_column_and_stops_on_top_or_goes_over():
    # a column (0, 0, 0), (0, 0, 1); from (-1, 0, 0): up its -x face to (-1, 0, 1), over onto the top
    # (0, 0, 2); from there every pivot is a half turn down a side, each 2.4 sqrt 2 farther than the top
    col = [(0, 0, 0), (0, 0, 1)]
    goal = (0.0, 0.0, 65.0)
    c = climb(ground(col), (-1, 0, 0), goal, None, ClimbParams(reversal="progress", ties="first"), rng())
    assert [p.end for p in c.pivots] == [(-1, 0, 1), (0, 0, 2)] and c.reason == "reversal"
    # undo: the first of the tied half turns goes down the +x side, a cell not visited; from there the best
    # pivot is back onto the top: visited, so it stops at (1, 0, 1)
    c = climb(ground(col), (-1, 0, 0), goal, None, ClimbParams(reversal="undo", ties="first"), rng())
    assert [p.end for p in c.pivots] == [(-1, 0, 1), (0, 0, 2), (1, 0, 1)] and c.reason == "reversal"
    # last: the same stop (the top is the cell it just left)
    c = climb(ground(col), (-1, 0, 0), goal, None, ClimbParams(reversal="last", ties="first"), rng())
    assert c.cell == (1, 0, 1)


def test_the_three_reversal_readings():
    from rb_bullet.core.lattice_climb import _reverses

    # the best pivot lands on (0, 0, 0), visited two pivots ago; the module just left (2, 0, 0)
    best = lattice.pivots(ground(), (1, 0, 0))[1]
    assert best.end == (0, 0, 0)
    visited, prev = {(0, 0, 0), (2, 0, 0), (1, 0, 0)}, (2, 0, 0)
    assert _reverses(best, 1.0, 2.0, visited, prev, ClimbParams(reversal="undo"))
    assert not _reverses(best, 1.0, 2.0, visited, prev, ClimbParams(reversal="last"))
    # progress: not visited, but 2.0 is no closer than the best so far, 2.0
    assert _reverses(best, 2.0, 2.0, set(), prev, ClimbParams(reversal="progress"))
    assert not _reverses(best, 1.9, 2.0, set(), prev, ClimbParams(reversal="progress"))
    assert _reverses(best, 1.9, 2.0, set(), prev, ClimbParams(reversal="progress", margin=0.2))


def test_a_recruiting_face_stops_the_climb():
    # module 1 recruits 1 (its own faces 1): a climber stepping beside it at (1, 1, 0) stops there
    lat = ground([(0, 0, 0), (1, 0, 0)])
    z = zone_values([0, 1], [(0, PX, 1)], 2)
    c = climb(lat, (1, 3, 0), (1 * A, -50.0, A / 2), z, ClimbParams(), rng())
    assert [p.end for p in c.pivots] == [(1, 2, 0), (1, 1, 0)] and c.reason == "recruited"


def test_crossing_test_stops_the_climb():
    c = climb(ground(), (3, 0, 0), (-100.0, 0.0, A / 2), None, ClimbParams(), rng(), lambda cell: cell[0] == 1)
    assert c.cell == (1, 0, 0) and c.reason == "crossed"


def replayed(res):
    """Rebuild the run in join order and check each module's pivots were legal when it made them."""
    lat = lattice.Lattice(res.lattice.env, res.lattice.origin, res.lattice.rule)
    cp = res.params.climb
    for i, (cell, info, ps) in enumerate(zip(res.cells, res.robot_info, res.pivots)):
        here = info["start"]
        for p in ps:
            assert p.start == here
            assert p in lattice.pivots(lat, here, cp.clearance, cp.hang)
            assert np.allclose(lattice.rotate(lat.center(here), p), lat.center(p.end), atol=1e-9)
            here = p.end
        assert here == cell
        lat.place(cell, i)
    return True


def tower(robots, seed=0):
    return dataclasses.replace(config.get("tower"), robots=robots, seed=seed)


def test_the_first_modules_of_a_tower():
    res = run(tower(2))
    # the first stops where its walk toward the goal (0, 0, 65) ends; each later one on the structure
    assert res.rows[0]["height"] == pytest.approx(A / 2)
    assert res.rows[0]["peak_stress"] == pytest.approx(cube.MASS / A**2)
    assert [r["n"] for r in res.rows] == [1, 2]
    assert res.cells[0] == (0, 0, 0) and res.cells[1] == (0, 0, 1)
    assert res.rows[1]["height"] == pytest.approx(1.5 * A)
    assert res.rows[1]["peak_stress"] == pytest.approx(2 * cube.MASS / A**2)
    assert res.bonds == [(0, 5, None), (1, 5, 0)]
    assert replayed(res)


def test_same_seed_same_run_and_the_pivots_replay():
    a, b, c = run(tower(15)), run(tower(15)), run(tower(15, seed=1))
    strip = lambda s: {k: v for k, v in s.items() if k != "wall_s"}  # noqa: E731
    assert strip(a.summary()) == strip(b.summary())
    assert a.pivot_log() == b.pivot_log() and a.cells == b.cells
    assert [r["start"] for r in a.robot_info] != [r["start"] for r in c.robot_info]
    assert replayed(a) and replayed(c)
    s = a.summary()
    assert s["robot"] == "cube" and s["robots"] == s["joined"] == 15
    assert s["pivots"] == len(a.pivot_log()) == sum(r["flips"] for r in a.rows)
    assert s["height"] == pytest.approx(max(a.centers[:, 2])) and s["peak_stress"] == max(a.fem.bond_stress)
    st = a.structure()
    assert len(st["modules"]) == 15 and len(st["bonds"]) == len(a.bonds)


def test_every_structure_kind_builds_and_replays():
    for name, kw in [("chain", {}), ("cantilever", {}), ("bridge", {"gap": 20.0})]:
        sc = config.get(name).with_overrides(robots=12, **kw)
        res = run(sc)
        assert 1 <= len(res.cells) <= 12 and res.summary()[sc.metric] == res.rows[-1][sc.metric]
        assert replayed(res)
        if name == "bridge":
            sides = [r["side"] for r in res.robot_info]
            assert sides == [i % 2 for i in range(len(sides))]


def test_a_bridge_crosses_onto_the_far_ledge():
    res = run(config.get("bridge").with_overrides(gap=20.0))
    s = res.summary()
    assert s["crossed"] and s["end"] == "crossed" and s["robots_to_cross"] == s["robots"]
    last = res.cells[-1]
    side = res.robot_info[-1]["side"]
    below = lattice.add(last, (0, 0, -1))
    # it rests on an environment cell beyond the middle, on the far side from where it started
    assert res.lattice.is_env(below) and (1 if side == 0 else -1) * res.lattice.center(below)[0] > 0
    assert res.rows[-1]["stop_reason"] == "crossed"


def test_what_the_lattice_does_not_take():
    with pytest.raises(ScenarioError, match="active"):
        run(dataclasses.replace(tower(3), active=2))
    with pytest.raises(ScenarioError, match="bond_strength"):
        run(tower(3).with_overrides(bond_strength=5.0))
    with pytest.raises(ValueError, match="env_rule"):
        LatticeParams(env_rule="nearest")
    with pytest.raises(ValueError, match="reversal"):
        ClimbParams(reversal="back")


def test_the_run_files():
    import json

    res = run(tower(4))
    f = res.files()
    assert set(f) == {"summary.json", "growth.csv", "structure.json", "pivots.json"}
    lines = f["growth.csv"].splitlines()
    assert lines[0].split(",")[:3] == ["n", "height", "peak_stress"] and len(lines) == 5
    assert lines[1].startswith("1,1.2,0.538194,")      # one module on the ground: W / a^2
    piv = json.loads(f["pivots.json"])
    assert len(piv) == res.summary()["pivots"] and piv[0]["start"] == list(res.robot_info[0]["start"])
    # a column of four: the ground carries 4 W, a stress of 4 W / a^2
    assert res.cells == [(0, 0, k) for k in range(4)]
    assert json.loads(f["structure.json"])["bonds"][0] == {"a": [0, 5], "b": "env", "point": [0.0, 0.0, 0.0],
                                                           "stress": round(4 * cube.MASS / A**2, 6)}
