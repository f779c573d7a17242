"""The gait under joint control in Bullet: the climb's table, its bounds, the trace, the tally, the command.

The climb's table (``docs/results-summary.md``, "The climb") is ``docs/gait_eval.json`` (written by one
command, ``tools/gait_eval.py --table``); ``test_readme_table_is_the_stored_table`` holds the page to it
cell by cell. The suite walks the default row again
(20 seeds in each of the five worlds) and asserts the stored counts, and a
few small walks of the other rows against the stored per-seed outcomes.
"""
import argparse
import functools
import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from rb_bullet.core.config import GaitParams
from rb_bullet.experiments import worlds
from rb_bullet.experiments.worlds import study_gait, walk
from rb_bullet.sim.climber import STOP_REASONS, ExecParams

REPO = Path(__file__).resolve().parent.parent
# the climb's table and bounds are stated on the documentation site's results page
RESULTS_PAGE = (REPO / "docs" / "results-summary.md").read_text()
TABLE_JSON = REPO / "docs" / "gait_eval.json"
SEEDS = range(20)
HOLD_STEPS = 50   # sim steps a robot is held still after a flip
HOLD_MOVE = 0.01  # how far its center may move meanwhile (sphere radii)


def _gait_eval():
    from rb_bullet.experiments import gait_eval

    return gait_eval


@functools.lru_cache(maxsize=None)
def _stored() -> dict:
    return json.loads(TABLE_JSON.read_text())


def _stored_row(world: str, gait: GaitParams) -> dict:
    rows = [r for r in _stored()["rows"] if r["world"] == world and
            all(r[k] == getattr(gait, k) for k in ("policy", "joints", "lazy", "measure"))]
    assert len(rows) == 1, f"docs/gait_eval.json has {len(rows)} rows for {world} {gait}"
    return rows[0]


def _climb_section() -> str:
    return RESULTS_PAGE.split("\n## The climb\n", 1)[1].split("\n## ", 1)[0]


def _readme_bound(pattern: str) -> float:
    m = re.search(pattern, _climb_section())
    assert m, f"docs/results-summary.md's climb section no longer says {pattern!r}"
    return float(m.group(1))


def _hold(c) -> float:
    """Hold the robot still (its motors keep their last targets) for HOLD_STEPS; how far its center moved."""
    p0 = c.world.read_pose(c.body).p
    for _ in range(HOLD_STEPS):
        c.world.bc.stepSimulation()
    return float(np.linalg.norm(c.world.read_pose(c.body).p - p0))


# -- the default row, walked again: 20 seeds in each world ---------------------------------------------------

@pytest.fixture(scope="module", params=worlds.WORLDS)
def runs(request):
    out = []
    for seed in SEEDS:
        c, gw = walk(request.param, seed, study_gait(), ExecParams(monitor=True))
        try:
            out.append({"success": gw.success(c.pose), "reason": c.stop_reason, "trace": list(c.trace),
                        "bonds": len(c.bonds), "held_move": _hold(c)})
        finally:
            c.world.close()
    return request.param, out


def test_world_reaches_its_goal(runs):
    """The default row's cells, exactly: the stored table's counts (which the results page states)."""
    name, rs = runs
    row = _stored_row(name, study_gait())
    ok = sum(r["success"] for r in rs)
    assert (ok, len(rs)) == (row["success"], row["runs"]), f"{name}: {ok}/{len(rs)}, the table says " \
                                                            f"{row['success']}/{row['runs']}"
    assert [bool(r["success"]) for r in rs] == [w["success"] for w in row["walks"]]
    # at the goal (or the summit) it stops because the next step would go back, not stuck
    assert sum(r["success"] and r["reason"] == "reversal" for r in rs) == row["success_by_reversal"] == ok


def test_physically_honest(runs):
    """The results page's bounds: penetration at most 0.01, drift below 0.007, the bonds hold the robot still."""
    name, rs = runs
    traces = [t for r in rs for t in r["trace"]]
    assert traces, f"{name}: no flips at all"
    pen_max = _readme_bound(r"penetration at most ([0-9.]+)")
    drift_max = _readme_bound(r"drift below ([0-9.]+)")
    assert max(t.penetration for t in traces) <= pen_max, f"{name}: a sphere penetrated"
    assert max(t.drift for t in traces) < drift_max, f"{name}: the held sphere drifted"
    assert all(r["bonds"] >= 1 for r in rs)
    worst = max(r["held_move"] for r in rs)
    assert worst < HOLD_MOVE, f"{name}: held still after its last flip, a robot moved {worst:.3g}"
    assert all(r["reason"] in STOP_REASONS for r in rs)


@pytest.mark.parametrize("world", ["wall", "ceiling"])
def test_bonds_hold_after_every_flip(world):
    """After each flip the robot is held still for 50 steps: on a wall or a ceiling its bonds carry it."""
    moves = []
    c, _ = walk(world, 0, study_gait(), ExecParams(), max_flips=12, on_flip=lambda cl: moves.append(_hold(cl)))
    c.world.close()
    assert len(moves) >= 8
    assert max(moves) < HOLD_MOVE, f"{world}: a robot held after a flip moved {max(moves):.3g}"


# -- the results page's table is the stored one ----------------------------------------------------------------

def _readme_table() -> tuple[list[str], list[tuple[str, list[str]]]]:
    lines = [ln.strip() for ln in _climb_section().splitlines() if ln.strip().startswith("|")]
    head = [c.strip() for c in lines[0].strip("|").split("|")]
    rows = []
    for ln in lines[2:]:
        cells = [c.strip().strip("*").strip() for c in ln.strip("|").split("|")]
        rows.append((cells[0], cells[1:]))
    return head, rows


def _label_gait(label: str) -> GaitParams:
    """A table row's label (``lookahead, 2dof, ... (`lazy=False`)``) as the GaitParams it names."""
    policy, joints = [t.strip() for t in re.split(r"[,(]", label)[:2]]
    kw = {"policy": policy, "joints": joints}
    for key, value in re.findall(r"`(\w+)=(\w+)`", label):
        kw[key] = {"False": False, "True": True}.get(value, value)
    return study_gait(**kw)


def test_readme_table_is_the_stored_table():
    js = _stored()
    head, rows = _readme_table()
    assert [h.split(" ")[0] for h in head[1:]] == js["worlds"] == list(worlds.WORLDS)
    assert js["monitor"] is True and js["seeds"] == list(SEEDS)
    m = re.search(r"`(python tools/gait_eval\.py [^`]*)`", _climb_section())
    assert m and m.group(1) == js["command"], "the results page must quote the command that wrote the table"
    gaits = [_label_gait(label) for label, _ in rows]
    table = _gait_eval().TABLE
    assert gaits == [study_gait(**kw) for kw in table], "the results page's rows are tools/gait_eval.TABLE, in order"
    assert len(js["rows"]) == len(table) * len(js["worlds"])
    for gait, (label, cells) in zip(gaits, rows):
        want = [f"{r['success']}/{r['runs']}" for r in (_stored_row(w, gait) for w in js["worlds"])]
        assert cells == want, f"docs/results-summary.md row {label!r}: {cells}, docs/gait_eval.json: {want}"


def test_stored_table_is_physically_honest():
    """Every stored walk (all seven rows) within the results page's bounds."""
    rows = _stored()["rows"]
    assert all(r["penetration"] is not None and r["drift"] is not None for r in rows)
    assert max(r["penetration"] for r in rows) <= _readme_bound(r"penetration at most ([0-9.]+)")
    assert max(r["drift"] for r in rows) < _readme_bound(r"drift below ([0-9.]+)")


# -- small walks of the other rows, against the stored outcomes ------------------------------------------------

@functools.lru_cache(maxsize=None)
def _summits(gait: GaitParams, seeds: tuple) -> tuple:
    out = []
    for seed in seeds:
        c, gw = walk("pile", seed, gait)
        out.append(bool(gw.success(c.pose)))
        c.world.close()
    return tuple(out)


def _stored_summits(gait: GaitParams, seeds) -> tuple:
    walks = {w["seed"]: w["success"] for w in _stored_row("pile", gait)["walks"]}
    return tuple(walks[s] for s in seeds)


def test_hinge_never_reaches_a_pile_summit():
    seeds = tuple(range(6))
    hinge = _summits(study_gait(joints="hinge"), seeds)
    default = _summits(study_gait(), seeds)
    assert sum(hinge) == 0, f"the 1-DOF hinge reached {sum(hinge)} of {len(seeds)} summits"
    assert sum(default) >= 5, f"the default reached {sum(default)} of {len(seeds)} summits"
    assert hinge == _stored_summits(study_gait(joints="hinge"), seeds)


def test_lookahead_beats_greedy_on_piles():
    seeds = tuple(range(8))
    look = _summits(study_gait(), seeds)
    greedy = _summits(study_gait(policy="greedy"), seeds)
    assert look == _stored_summits(study_gait(), seeds)
    assert greedy == _stored_summits(study_gait(policy="greedy"), seeds)
    assert sum(look) > sum(greedy), f"look-ahead {sum(look)}, greedy {sum(greedy)} of {len(seeds)}"
    # the claim itself rests on the stored table's 20 starts, whose sample above walks again
    stored_look, stored_greedy = (_stored_row("pile", g)["success"]
                                  for g in (study_gait(), study_gait(policy="greedy")))
    assert stored_look >= stored_greedy + 5, f"stored: look-ahead {stored_look}, greedy {stored_greedy} of 20"


def test_always_two_flips_ahead_reaches_the_summit():
    seeds = tuple(range(4))
    gait = study_gait(lazy=False)
    got = _summits(gait, seeds)
    assert got == _stored_summits(gait, seeds) and sum(got) >= 3


def test_naive_policy_stops_at_the_foot_of_a_pile():
    seeds = tuple(range(4))
    got = _summits(study_gait(policy="naive"), seeds)
    assert got == _stored_summits(study_gait(policy="naive"), seeds) == (False,) * len(seeds)


def test_center_measure_walks_the_floor():
    """``measure="center"``: the robot's distance is its center's; it still walks to a goal on the floor."""
    for seed in range(3):
        c, gw = walk("floor", seed, study_gait(measure="center"))
        try:
            assert gw.success(c.pose) and c.stop_reason == "reversal"
            d = [t.distance for t in c.trace]
            assert d[-1] == pytest.approx(float(np.linalg.norm(c.pose.p - gw.goal)))
        finally:
            c.world.close()


def test_search_policy_walks_the_floor():
    for seed in range(2):
        c, gw = walk("floor", seed, study_gait(policy="search"))
        try:
            assert gw.success(c.pose) and c.stop_reason == "reversal"
        finally:
            c.world.close()


# -- the trace, the tally tool, the debug command --------------------------------------------------------------

def test_trace_fields_are_data():
    c, _ = walk("wall", 0, exe=ExecParams(monitor=True), max_flips=3)
    try:
        assert len(c.trace) == 3
        d = c.trace[0].as_dict()
        for key in ("pivot", "direction", "angle", "lands", "partner", "sim_steps", "peak_torque", "drift",
                    "penetration"):
            assert key in d
        assert d["sim_steps"] > 0 and 0 < d["angle"] < 2 * np.pi and d["peak_torque"] > 0
        assert 0 <= d["drift"] < 0.01 and 0 <= d["penetration"] <= 0.01
        assert c.stop_reason == "budget"
    finally:
        c.world.close()


def test_same_seed_same_walk():
    a, _ = walk("pile", 3, exe=ExecParams(monitor=True), max_flips=6)
    b, _ = walk("pile", 3, exe=ExecParams(monitor=True), max_flips=6)
    try:
        def strip(c):
            return [{k: v for k, v in t.as_dict().items() if k != "wall_s"} for t in c.trace]

        assert len(a.trace) == 6 and strip(a) == strip(b)
        assert np.array_equal(a.pose.p, b.pose.p) and np.array_equal(a.pose.q, b.pose.q)
    finally:
        a.world.close()
        b.world.close()


def test_tally_reports_unmeasured_values_as_not_measured(tmp_path, capsys):
    ge = _gait_eval()
    plain = ge.evaluate("floor", [0], study_gait(), monitor=False)
    assert plain["penetration"] is None and plain["drift"] is None and plain["peak_torque"] is None
    watched = ge.evaluate("floor", [0], study_gait(), monitor=True)
    assert 0 < watched["peak_torque"] <= ExecParams().torque_limit + 1e-9
    assert 0 <= watched["penetration"] <= 0.01 and 0 <= watched["drift"] < 0.01
    assert plain["success"] == watched["success"] == 1 and plain["walks"] == watched["walks"]

    out = tmp_path / "t.json"
    assert ge.main(["--worlds", "floor", "--seeds", "1", "--out", str(out)]) == 0
    line = capsys.readouterr().out
    assert "pen n/a" in line and "drift n/a" in line and "torque n/a" in line
    row = json.loads(out.read_text())["rows"][0]
    assert row["penetration"] is None and row["drift"] is None and row["peak_torque"] is None
    assert ge.main(["--worlds", "floor", "--seeds", "1", "--monitor", "--out", str(out)]) == 0
    assert "n/a" not in capsys.readouterr().out
    row = json.loads(out.read_text())["rows"][0]
    assert row["peak_torque"] > 0 and row["drift"] is not None and row["penetration"] is not None


def test_tally_rows_cover_the_options():
    ge = _gait_eval()
    rows = ge.rows_of(argparse.Namespace(table=False, policies="lookahead,greedy", joints="2dof", lazy="on,off",
                                         measures="center"))
    assert [(g.policy, g.lazy, g.measure) for g in rows] == [
        ("lookahead", True, "center"), ("lookahead", False, "center"),
        ("greedy", True, "center"), ("greedy", False, "center")]
    assert len(ge.rows_of(argparse.Namespace(table=True))) == len(ge.TABLE) == 7


def test_debug_command_prints_the_trace(tmp_path):
    r = subprocess.run([sys.executable, "-m", "rb_bullet.gait", "--world", "wall", "--flips", "4",
                        "--snapshots", str(tmp_path / "snaps")], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    lines = [ln for ln in r.stdout.splitlines() if "pivot" in ln]
    assert len(lines) == 4 and "stop: budget" in r.stdout
    pngs = sorted((tmp_path / "snaps").glob("*.png"))
    assert len(pngs) == len(lines)
