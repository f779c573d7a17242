"""The gait under joint control in Bullet: five worlds, physical honesty, the trace, the debug command."""
import subprocess
import sys

import numpy as np
import pytest

from rb_bullet.core.config import GaitParams
from rb_bullet.experiments import worlds
from rb_bullet.experiments.worlds import walk
from rb_bullet.sim.climber import STOP_REASONS, ExecParams

SEEDS = range(20)
#: least success over 20 random starts: the summit of a pile (the issue's 80%), the goal elsewhere
NEED = {"floor": 18, "wall": 18, "ceiling": 18, "edge": 18, "pile": 16}


def _walk_all(name):
    out = []
    for seed in SEEDS:
        bonds_ok = []
        c, gw = walk(name, seed, GaitParams(), ExecParams(monitor=True),
                     on_flip=lambda cl, ok=bonds_ok: ok.append(cl.trace[-1].pivot in cl.bonds and len(cl.bonds) >= 1))
        out.append({"success": gw.success(c.pose), "reason": c.stop_reason, "trace": list(c.trace),
                    "bonds_ok": all(bonds_ok)})
        c.world.close()
    return out


@pytest.fixture(scope="module", params=worlds.WORLDS)
def runs(request):
    return request.param, _walk_all(request.param)


def test_world_reaches_its_goal(runs):
    name, rs = runs
    ok = sum(r["success"] for r in rs)
    assert ok >= NEED[name], f"{name}: {ok}/{len(rs)} reached the goal"
    if name == "pile":  # at the summit it stops because the next step would go back, not stuck
        assert sum(r["success"] and r["reason"] == "reversal" for r in rs) >= NEED[name]


def test_physically_honest(runs):
    name, rs = runs
    traces = [t for r in rs for t in r["trace"]]
    assert traces, f"{name}: no flips at all"
    assert max(t.penetration for t in traces) < 0.05, f"{name}: a sphere penetrated"
    assert max(t.drift for t in traces) < 0.01, f"{name}: the held sphere drifted"
    assert all(r["bonds_ok"] for r in rs), f"{name}: the robot lost its pivot bond"
    assert all(r["reason"] in STOP_REASONS for r in rs)


def test_trace_fields_are_data():
    c, _ = walk("wall", 0, max_flips=3)
    try:
        assert len(c.trace) == 3
        d = c.trace[0].as_dict()
        for key in ("pivot", "direction", "angle", "lands", "partner", "sim_steps", "peak_torque", "drift"):
            assert key in d
        assert d["sim_steps"] > 0 and 0 < d["angle"] < 2 * np.pi and d["peak_torque"] > 0
        assert c.stop_reason == "budget"
    finally:
        c.world.close()


def test_same_seed_same_walk():
    a, _ = walk("pile", 3, max_flips=6)
    b, _ = walk("pile", 3, max_flips=6)
    try:
        assert [t.line() for t in a.trace][:6] == [t.line() for t in b.trace][:6] or \
            [(t.pivot, t.lands, t.sim_steps) for t in a.trace] == [(t.pivot, t.lands, t.sim_steps) for t in b.trace]
        assert np.allclose(a.pose.p, b.pose.p)
    finally:
        a.world.close()
        b.world.close()


def test_hinge_baseline_climbs_worse_than_the_adopted_gait():
    def summits(gait):
        n = 0
        for seed in range(6):
            c, gw = walk("pile", seed, gait)
            n += gw.success(c.pose)
            c.world.close()
        return n
    assert summits(GaitParams(joints="hinge")) < summits(GaitParams())


def test_debug_command_prints_the_trace(tmp_path):
    r = subprocess.run([sys.executable, "-m", "rb_bullet.gait", "--world", "wall", "--flips", "4",
                        "--snapshots", str(tmp_path / "snaps")], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    lines = [ln for ln in r.stdout.splitlines() if "pivot" in ln]
    assert len(lines) >= 1 and "stop:" in r.stdout
    pngs = sorted((tmp_path / "snaps").glob("*.png"))
    assert len(pngs) == len(lines)
