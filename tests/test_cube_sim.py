"""The lattice module in Bullet: one Pivot under joint control, landings against hand geometry, a replay.

Cells are centered at ``ORIGIN + 2.4 * (i, j, k)`` with ``ORIGIN = (0, 0, 1.2)``, so cell (0, 0, 0)
rests on the floor z = 0 and every expected center below is worked out by hand from the edge
2.4 (half 1.2). Lengths in sphere radii, angles in radians.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from rb_bullet.core import cube
from rb_bullet.core.env import Environment, Plane
from rb_bullet.sim import cube as sc
from rb_bullet.sim import cube_replay as cr
from rb_bullet.sim.world import World

A, H = 2.4, 1.2
FLOOR = Environment((Plane(),))
#: By hand, the ramp's steps: a quarter turn is max(8, ceil((pi/2)/0.05) = 32,
#: ceil(pi * sqrt((pi/2) / 0.006)) = 51) = 51 steps, a half turn max(8, 63, ceil(71.9) = 72) = 72,
#: each with 4 settling steps after.
QUARTER_STEPS, HALF_STEPS = 51 + 4, 72 + 4


def ry(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


@pytest.fixture
def world():
    w = World(FLOOR)
    try:
        yield w
    finally:
        w.close()


def _frozen(world, cells) -> list[int]:
    return [sc.add_frozen_cube(world, sc.cell_center(c)) for c in cells]


# ---------------------------------------------------------------- one pivot

# (direction of the step, the edge's point, its axis): the bottom edge on the side of the step;
# by the right-hand rule a +pi/2 turn about (t x down) tips the cube toward t
FLAT = [((1, 0, 0), (H, 0, 0), (0, 1, 0)), ((-1, 0, 0), (-H, 0, 0), (0, -1, 0)),
        ((0, 1, 0), (0, H, 0), (-1, 0, 0)), ((0, -1, 0), (0, -H, 0), (1, 0, 0))]


@pytest.mark.parametrize("t, point, axis", FLAT)
def test_flat_step_lands_one_edge_over(world, t, point, axis):
    r = sc.execute_pivot(world, cube.Pivot((0, 0, 0), t, point, axis, math.pi / 2))
    hand = np.array([A * t[0], A * t[1], H])  # one edge over, still on the floor
    np.testing.assert_allclose(r.center, hand, atol=1e-3)
    assert r.target == pytest.approx(tuple(hand))
    assert r.position_error < 1e-3 and r.turn_error < 1e-3
    assert r.steps == QUARTER_STEPS
    assert r.hinge == pytest.approx(math.pi / 2, abs=1e-3)
    # nothing came closer than the clearance: the floor's gap is 0.01, the edge turned on included
    assert r.closest >= 0.01 - 1e-6 and r.hits == () and r.ok
    if t == (1, 0, 0):
        # the cube link's start frame (x along the edge, +y; y toward the cell's center, -x; z up),
        # turned by +pi/2 about +y
        begin = np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1]], dtype=float)
        np.testing.assert_allclose(r.orientation, ry(math.pi / 2) @ begin, atol=1e-3)
    assert world.bc.getNumBodies() == 1  # the multibody is gone: only the floor is left


def test_climb_onto_a_neighbours_top_face(world):
    """Beside a frozen module, a half turn over the shared top edge: onto the neighbour's top."""
    (n,) = _frozen(world, [(1, 0, 0)])
    r = sc.execute_pivot(world, cube.Pivot((0, 0, 0), (1, 0, 1), (H, 0, A), (0, 1, 0), math.pi))
    np.testing.assert_allclose(r.center, [A, 0, A + H], atol=1e-3)  # on top of the neighbour at x = 2.4
    assert r.ok and r.hits == () and r.steps == HALF_STEPS
    # the shared edge and the landing face keep twice the clearance (both boxes keep 0.01 inside their cells)
    assert r.closest >= 0.01 - 1e-6 and n not in r.hits


def test_quarter_turn_along_the_tops_onto_a_neighbours_top_face(world):
    _frozen(world, [(0, 0, 0), (1, 0, 0)])
    # on top of (0,0,0): a quarter turn about the edge its bottom shares with (1,0,0)'s top
    r = sc.execute_pivot(world, cube.Pivot((0, 0, 1), (1, 0, 1), (H, 0, A), (0, 1, 0), math.pi / 2))
    np.testing.assert_allclose(r.center, [A, 0, A + H], atol=1e-3)
    assert r.ok and r.steps == QUARTER_STEPS


def test_quarter_turn_up_a_wall(world):
    _frozen(world, [(0, 0, 0), (1, 0, 0), (1, 0, 1)])
    # on top of (0,0,0) beside the wall (1,0,1): a quarter turn about the wall's top -x edge (1.2, 4.8)
    # takes the center from 1.2 left of and 1.2 below the edge to 1.2 left of and 1.2 above: (0, 0, 6)
    r = sc.execute_pivot(world, cube.Pivot((0, 0, 1), (0, 0, 2), (H, 0, 2 * A), (0, 1, 0), math.pi / 2))
    np.testing.assert_allclose(r.center, [0, 0, 6.0], atol=1e-3)
    assert r.ok and r.steps == QUARTER_STEPS


def test_convex_half_turn_down_a_side(world):
    """From the top of a frozen module, a half turn over its +x top edge lands beside it on the floor."""
    _frozen(world, [(0, 0, 0)])
    r = sc.execute_pivot(world, cube.Pivot((0, 0, 1), (1, 0, 0), (H, 0, A), (0, 1, 0), math.pi))
    # by hand: the center starts at (0, 0, 3.6), 1.2 left of and 1.2 above the edge (1.2, 2.4); a half
    # turn puts it 1.2 right of and 1.2 below: (2.4, 0, 1.2)
    np.testing.assert_allclose(r.center, [2.4, 0, 1.2], atol=1e-3)
    begin = np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1]], dtype=float)  # as for the flat step: x +y, y -x, z up
    np.testing.assert_allclose(r.orientation, ry(math.pi) @ begin, atol=1e-3)
    assert r.ok and r.hits == () and r.penetration == 0.0 and r.steps == HALF_STEPS


def test_side_face_slides_past_neighbours_untouched(world):
    """A flat step along a row of neighbours: the +y face turns in its own plane, against theirs."""
    _frozen(world, [(0, 1, 0), (1, 1, 0)])
    r = sc.execute_pivot(world, cube.Pivot((0, 0, 0), (1, 0, 0), (H, 0, 0), (0, 1, 0), math.pi / 2))
    np.testing.assert_allclose(r.center, [A, 0, H], atol=1e-3)
    assert r.ok and r.hits == () and r.closest >= 0.01 - 1e-6


# ---------------------------------------------------------------- what it should not touch

def test_pivot_into_an_occupied_cell_is_reported(world):
    _, blocker = _frozen(world, [(0, 0, 0), (1, 0, 0)])
    r = sc.execute_pivot(world, cube.Pivot((0, 0, 1), (1, 0, 0), (H, 0, A), (0, 1, 0), math.pi))
    assert not r.ok
    assert blocker in r.hits and r.penetration > 0.05
    assert r.position_error > 1.0  # it never got there


@pytest.mark.parametrize("height, touches", [(0.007, True), (0.004, False)])
def test_a_touch_inside_the_clearance_is_a_hit_even_on_a_good_landing(height, touches):
    """A floor raised into the clearance: 0.01 - 0.007 = 0.003 < touch_gap 0.005 is a touch; 0.006 is not."""
    w = World(Environment((Plane(height=height),)))
    try:
        r = sc.execute_pivot(w, cube.Pivot((0, 0, 0), (1, 0, 0), (H, 0, 0), (0, 1, 0), math.pi / 2))
    finally:
        w.close()
    assert r.position_error < 1e-3 and r.turn_error < 1e-3  # it landed either way
    assert r.closest == pytest.approx(0.01 - height, abs=1e-4)
    assert r.hits == ((0,) if touches else ())
    assert r.ok is not touches


def test_blocked_pivot_stalls_where_it_was(world):
    (above,) = _frozen(world, [(0, 0, 1)])  # a module on top: the turning cube's top face meets it at once
    r = sc.execute_pivot(world, cube.Pivot((0, 0, 0), (1, 0, 0), (H, 0, 0), (0, 1, 0), math.pi / 2))
    assert not r.ok and r.hits == (above,)
    assert r.position_error == pytest.approx(A, abs=0.05)  # still in its start cell, one edge short
    assert abs(r.hinge) < 0.05
    assert r.peak_torque == pytest.approx(sc.CubeExec().torque_limit)


def test_non_lattice_pivots_are_refused(world):
    with pytest.raises(ValueError, match="unit lattice axis"):
        sc.execute_pivot(world, cube.Pivot((0, 0, 0), (1, 0, 0), (H, 0, 0), (0.6, 0.8, 0), math.pi / 2))
    with pytest.raises(ValueError, match="not an edge of start cell"):
        sc.execute_pivot(world, cube.Pivot((0, 0, 0), (1, 0, 0), (H, 0, H), (0, 1, 0), math.pi / 2))
    with pytest.raises(ValueError, match=r"not to end cell \(1, 0, 0\)"):
        sc.execute_pivot(world, cube.Pivot((0, 0, 0), (1, 0, 0), (H, 0, 0), (0, 1, 0), -math.pi / 2))
    with pytest.raises(ValueError, match="starts and ends in cell"):
        sc.execute_pivot(world, cube.Pivot((0, 0, 0), (0, 0, 0), (H, 0, 0), (0, 1, 0), 2 * math.pi))
    assert world.bc.getNumBodies() == 1  # nothing was loaded


# ---------------------------------------------------------------- a replay

def _step(cell, t):
    """A flat step on the floor from ``cell`` toward +x or -x (``t`` = +1 or -1)."""
    i = cell[0]
    return cube.Pivot((i, 0, 0), (i + t, 0, 0), (A * i + t * H, 0, 0), (0, t, 0), math.pi / 2)


RUN = [((-2, 0, 0), (_step((-2,), 1), _step((-1,), 1))),            # module 0 walks to (0, 0, 0)
       ((-2, 0, 0), (_step((-2,), 1),                                # module 1 walks to (-1, 0, 0),
                     cube.Pivot((-1, 0, 0), (0, 0, 1), (-H, 0, A), (0, 1, 0), math.pi)))]  # and climbs on top


def test_replay_builds_a_stack():
    res = cr.replay(FLOOR, RUN)
    assert res.ok and res.failures() == []
    assert res.cells == [(0, 0, 0), (0, 0, 1)]
    assert res.modules == [0, 0, 1, 1]
    np.testing.assert_allclose(res.results[-1].center, [0, 0, A + H], atol=1e-3)
    assert res.sim_steps == 3 * QUARTER_STEPS + HALF_STEPS
    assert res.worst()["penetration"] < 0.01


def test_replay_is_deterministic_and_leaves_frozen_boxes():
    w = World(FLOOR)
    try:
        first = cr.replay(None, RUN, world=w)
        assert w.bc.getNumBodies() == 1 + 2  # the floor and the two frozen modules; no multibody left
    finally:
        w.close()
    again = cr.replay(FLOOR, RUN)
    assert [r.center for r in first.results] == [r.center for r in again.results]


def test_replay_frames():
    seen = []
    cr.replay(FLOOR, RUN[:1], on_frame=lambda w, pts, cap: seen.append((pts.shape, cap)), frame_every=10)
    # by hand, each quarter turn's 55 steps give frames at steps 0, 10, ..., 50 and its last (54): 7;
    # then one when the module is frozen
    assert len(seen) == 2 * 7 + 1
    assert seen[0] == ((8, 3), "module 0  pivot 1/2  +90 deg  (-2, 0, 0) -> (-1, 0, 0)")
    assert seen[-1] == ((8, 3), "module 0 frozen at (0, 0, 0)")
    assert cr.planned_frames(RUN[:1], 10) == 2 * 7 + 1
    # at most 9 frames: 4 a quarter turn and the freeze; steps 0, e, 2e and 54 need 3e >= 54
    assert cr.frame_every_for(RUN[:1], 9) == 18
    assert cr.frame_every_for(RUN[:1], 1) == QUARTER_STEPS  # 5 frames at the least: each pivot's ends, the freeze


def test_replay_refuses_an_inconsistent_run():
    with pytest.raises(ValueError, match=r"module 0, pivot 1: starts in cell \(-2, 0, 0\)"):
        cr.replay(FLOOR, [((-2, 0, 0), (_step((-2,), 1), _step((-2,), 1)))])
    with pytest.raises(ValueError, match=r"module 1 spawns in cell \(0, 0, 0\), which is occupied"):
        cr.replay(FLOOR, [((0, 0, 0), ()), ((0, 0, 0), ())])


def test_recorded_replay_writes_frames(tmp_path):
    from rb_bullet.media.cube_video import record_replay

    res, errors = record_replay(FLOOR, RUN[:1], video=tmp_path / "v.mp4", snap_dir=tmp_path / "f",
                                size=(64, 48), max_frames=7)
    assert res.ok and errors == []
    frames = sorted((tmp_path / "f").glob("frame_*.png"))
    # at most 7: 3 a quarter turn (steps 0, e and 54 for 27 <= e < 54: e = 27) and the freeze
    assert len(frames) == 2 * 3 + 1
    assert (tmp_path / "v.mp4").stat().st_size > 0


def test_replay_of_a_planned_tower_lands_every_pivot():
    """The engine-free build loop's run, replayed: every pivot lands where the planner put it."""
    import dataclasses

    from rb_bullet.core import config, lattice_build

    res = lattice_build.run(dataclasses.replace(config.get("tower"), robots=4, seed=0))
    mods = cr.modules_of(res)
    assert [m.spawn for m in mods] == [tuple(i["start"]) for i in res.robot_info]
    rp = cr.replay(res.layout.env, mods, origin=res.lattice.origin)
    assert rp.ok, rp.failures()
    assert rp.cells == [tuple(c) for c in res.cells]
    assert len(rp.results) == sum(len(p) for p in res.pivots) > 0
    assert rp.sim_steps == cr.planned_steps(mods)


@pytest.mark.parametrize("signum", ["SIGTERM", "SIGINT"])
def test_an_interrupted_cube_video_keeps_the_data_and_leaves_no_partial_video(tmp_path, signum):
    """A signal while the replay is filmed: the run's files stay, the partial MP4 goes, one line, 128 + signal."""
    import signal
    import subprocess
    import sys
    import time

    cmd = [sys.executable, "-m", "rb_bullet.scenario", "tower", "--robot", "cube", "--robots", "20",
           "--video", str(tmp_path / "v.mp4"), "--out", str(tmp_path / "o")]
    proc = subprocess.Popen(cmd, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while not (tmp_path / "o" / "summary.json").exists() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    assert proc.poll() is None, "the video ended before the signal: filming took too little time for the test"
    time.sleep(0.5)   # inside the replay
    sig = getattr(signal, signum)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 128 + sig, err
    assert err.strip().splitlines() == [f"interrupted: the run's files were written to {tmp_path / 'o'}/; "
                                        "the media were not"]
    assert sorted(p.name for p in (tmp_path / "o").iterdir()) == ["growth.csv", "pivots.json", "structure.json",
                                                                  "summary.json"]
    assert [p.name for p in tmp_path.iterdir() if p.name != "o"] == []
