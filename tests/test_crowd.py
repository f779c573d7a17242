"""Several robots climbing at once (sim.loop).

K = 1 is the paper's loop; determinism; no interpenetration; the deadlock
breaker; the active-load option; the new output fields.
"""
from __future__ import annotations

import csv
import dataclasses
import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from rb_bullet.core import output
from rb_bullet.core.config import RECORD_BASE, get
from rb_bullet.core.crowd import CrowdParams
from rb_bullet.sim import build
from rb_bullet.sim import loop as crowd
from rb_bullet.sim.climber import STOP_REASONS

REPO = Path(__file__).resolve().parent.parent


def _tower(n: int, seed: int, active=None):
    return dataclasses.replace(get("tower").with_overrides(robots=n, seed=seed), active=active)


def _plain(res) -> tuple:
    """A run's records without its wall times and the fields only K robots at once have."""
    s = {k: v for k, v in res.summary().items() if k not in ("wall_s", "active", "sim_time", "waits")}
    rows = [{k: v for k, v in r.items() if k not in ("wall_s", "t")} for r in res.rows]
    return s, rows, json.dumps(output.structure_json(res))


def test_one_active_is_the_one_at_a_time_loop():
    sc = _tower(8, 1)
    old, new = build.run(sc), build.run(dataclasses.replace(sc, active=1))
    assert _plain(new) == _plain(old)
    assert new.waits == 0 and new.active == 1
    # with one robot the sim time is the sum of the robots' climbs
    assert new.sim_time == pytest.approx(sum(r["sim_steps"] for r in old.rows) / 15.0)
    assert [r["t"] for r in new.rows] == sorted(r["t"] for r in new.rows)


def _min_center_gap(res) -> float:
    c = res.structure.spheres.reshape(-1, 3)
    own = np.repeat(np.arange(len(c) // 3), 3)
    d = np.linalg.norm(c[:, None] - c[None], axis=-1)
    d[own[:, None] == own[None]] = np.inf
    return float(d.min())


def test_crowded_run_never_interpenetrates_and_is_deterministic():
    """4 robots on a small pile: penetration checked at every Bullet step; twice the same run."""
    sc = _tower(12, 2, active=4)
    worst, most = [0.0], [0]

    def on_step(world, climbers):
        most[0] = max(most[0], len(climbers))
        for c in climbers:
            worst[0] = max(worst[0], world.penetration(c.body))

    a = crowd.run(sc, on_step=on_step)
    b = build.run(sc, visual=True)     # and the bodies a video needs do not change the run
    assert most[0] == 4                       # the robots did climb at once
    assert worst[0] <= 0.05
    assert a.structure.n_robots == 12 and _min_center_gap(a) >= 1.9
    assert _plain(a) == _plain(b) and a.sim_time == b.sim_time and a.waits == b.waits
    assert [r["t"] for r in a.rows] == [r["t"] for r in b.rows]
    assert a.rows[-1]["t"] == pytest.approx(a.sim_time)
    one = build.run(dataclasses.replace(sc, active=1))
    assert a.sim_time < 0.8 * one.sim_time     # climbing together takes less simulated time


def test_deadlock_breaker_ends_every_wait():
    """Every path is blocked by any other active robot: the wait limit, then the stop, end the run."""
    sc = _tower(6, 0, active=3)
    params = CrowdParams(wait_steps=2, wait_limit=2, clearance=100.0)

    def too_long(*_):
        raise TimeoutError("the crowd loop did not end")

    old = signal.signal(signal.SIGALRM, too_long)
    signal.alarm(240)
    try:
        res = crowd.run(sc, crowd=params)
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)
    assert res.structure.n_robots == 6
    assert res.waits >= 1
    assert res.summary()["stop_reasons"].get("blocked", 0) >= 1
    assert {r["stop_reason"] for r in res.rows} <= set(STOP_REASONS)


def test_active_load_option_changes_only_the_solves_with_climbers():
    sc = _tower(8, 3, active=3)
    on = crowd.run(sc)
    off = crowd.run(dataclasses.replace(sc, active_load="none"))
    # the last join has nobody else climbing: where the runs' motions agree, so does the last solve;
    # a solve with climbers on the structure carries their weight
    assert [r["n"] for r in on.rows] == [r["n"] for r in off.rows]
    assert any(a["max_sensed_force"] != b["max_sensed_force"] for a, b in zip(on.rows, off.rows))


def test_cli_active_fields(tmp_path):
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]))
    out = tmp_path / "run"
    p = subprocess.run([sys.executable, "-m", "rb_bullet.scenario", "tower", "--robots", "5", "--seed", "1",
                        "--active", "2", "--out", str(out)], capture_output=True, text=True, env=env, timeout=300)
    assert p.returncode == 0, p.stderr
    s = json.loads((out / "summary.json").read_text())
    assert s["active"] == 2 and isinstance(s["waits"], int) and s["sim_time"] > 0
    assert s["joined"] == 5 and sum(s["stop_reasons"].values()) == 5
    with open(out / "growth.csv") as f:
        rows = list(csv.DictReader(f))
    assert list(rows[0])[-1] == "t"
    ts = [float(r["t"]) for r in rows]
    assert ts == sorted(ts) and ts[-1] == pytest.approx(s["sim_time"])
    assert "2 active: sim time" in p.stdout


@pytest.mark.parametrize("path, run_id", [("before-d106fce/fidelity-bj-robot", "449ee03c4b95"),
                                          ("before-d106fce/fidelity-matrix", "179c61243947"),
                                          ("fidelity-radius-progress-s0-9", "a085a8d2f952"),
                                          ("fidelity-radius-progress-s0-9", "6e67312c4b4f"),
                                          ("results-matrix", "82dbbe91569f"),
                                          ("fidelity-gap-faces-s0-9", "6085be8f612a"),
                                          ("fidelity-signed-s0-9", "3edc77c86d27"),
                                          # the 100-seed matrix's, made at today's defaults on a frozen commit
                                          ("m100-tower-F", "a3fffd8d8c4c"),
                                          ("m100-chain-F", "64adee555061")])
def test_one_active_reruns_stored_sweep_records(path, run_id):
    """Records of the one-at-a-time loop (docs/records) rerun with ``active = 1``: same steps, stress, spheres."""
    from rb_bullet.experiments import archive

    rec = next(r for r in archive.read(REPO / "docs" / "records" / f"{path}.jsonl.gz") if r["run_id"] == run_id)
    sc = get(rec["scenario"]).with_overrides(robots=rec["robots"], seed=rec["seed"], F=rec["F"], B=rec["B"],
                                              J=rec["J"], gap=rec["gap"],
                                              model={**RECORD_BASE, **(rec.get("model") or {})})
    res = build.run(dataclasses.replace(sc, active=1))
    assert res.sim_steps == rec["sim_steps"] and res.structure.n_robots == rec["joined"]
    # to 1e-6: the older records predate solver changes that move the stress in its ninth digit; the
    # 100-seed matrix's are of the current solver, and rerun to the bit
    exact = path.startswith("m100-")
    assert res.summary()["peak_stress"] == pytest.approx(rec["peak_stress"], rel=0 if exact else 1e-6)
    spheres = [[round(float(c), 2) for c in p] for p in res.structure.spheres.reshape(-1, 3)]
    assert spheres == rec["spheres"]
    assert res.sim_time == pytest.approx(rec["sim_steps"] / 15.0)


def test_several_robots_at_once_with_bonds_that_break(tmp_path):
    """``--active 3 --bond-strength 150``: bonds break, parts fall, and every robot added is joined or lost."""
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]))
    out = tmp_path / "run"
    p = subprocess.run([sys.executable, "-m", "rb_bullet.scenario", "tower", "--robots", "24", "--F", "25", "--seed",
                        "4", "--active", "3", "--bond-strength", "150", "--out", str(out)],
                       capture_output=True, text=True, env=env, timeout=600)
    assert p.returncode == 0, p.stderr
    s = json.loads((out / "summary.json").read_text())
    assert s["active"] == 3 and s["bonds_broken"] > 0 and s["collapses"] > 0
    assert s["joined"] + s["robots_lost"] == s["robots"] == 24
    st = json.loads((out / "structure.json").read_text())
    assert len(st["robots"]) == s["joined"]


def test_one_active_with_bonds_that_break_is_the_one_robot_loop():
    """K = 1 with a bond strength: the falls, the losses and every sphere as the one-robot loop has them."""
    sc = get("tower").with_overrides(robots=30, seed=4, F=25, bond_strength=150)
    one, k1 = build.run(sc), build.run(dataclasses.replace(sc, active=1))
    assert one.collapses > 0 and one.robots_lost > 0
    assert (k1.collapses, k1.robots_lost, k1.bonds_broken) == (one.collapses, one.robots_lost, one.bonds_broken)
    assert k1.structure.spheres.tolist() == one.structure.spheres.tolist()
    assert [r["stop_reason"] for r in k1.rows] == [r["stop_reason"] for r in one.rows]
