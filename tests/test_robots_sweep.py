"""The robot as a sweep axis, and the study of the four structures with either robot (``docs/robots.md``).

Run ids: FireAnt3D's stay as they were; another robot's id names it. A lattice module's record
has the sweep's fields from its own result (module centers, no sphere centers, no engine steps).
The study's tables from hand-made records. Tiny runs (a few modules).
"""
from __future__ import annotations

import hashlib
import os
import subprocess
import sys
from pathlib import Path

import pytest

from rb_bullet.experiments import robots_study as rs
from rb_bullet.experiments import sweep

ROOT = Path(__file__).resolve().parent.parent
TOOLS_ENV = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))


def test_robot_is_an_axis_and_fireant3d_keeps_its_ids():
    # the canonical JSON of the id, written out by hand: the robot's key joins the others only when it is named
    text = '{"B":3.0,"F":1.0,"J":5,"gap":null,"robot":"cube","robots":3,"scenario":"tower","seed":0}'
    assert sweep.RunSpec("tower", 3, 0, 1.0, 3.0, 5, robot="cube").run_id == "c8a8620cdb1b"
    assert hashlib.sha1(text.encode()).hexdigest()[:12] == "c8a8620cdb1b"
    # FireAnt3D by either name keeps the id it had before the axis existed (pinned in tests/test_sweep.py)
    assert sweep.RunSpec("tower", 3, 0, 1.0, 3.0, 5, robot="fireant3d").run_id == "605dd581487e"
    assert sweep.RunSpec("tower", 3, 0, 1.0, 3.0, 5).run_id == "605dd581487e"
    plain = sweep.grid("tower", 2, robots=3, F=[1.0, 5.0])
    assert sweep.grid("tower", 2, robots=3, F=[1.0, 5.0], robot="fireant3d") == plain   # named None in a spec
    both = sweep.grid("tower", 2, robots=3, F=[1.0, 5.0], robot=["fireant3d", "cube"])
    # seed-major, the robot the innermost axis: each cell's FireAnt3D run, then its cube run
    assert len(both) == 8 and [(s.F, s.robot) for s in both[:4]] == [(1.0, None), (1.0, "cube"), (5.0, None),
                                                                     (5.0, "cube")]
    assert {s.run_id for s in both if s.robot is None} == {s.run_id for s in plain}
    assert len({s.run_id for s in both}) == 8
    cube = sweep.preset("tower-F", 1, robots=3, robot="cube")
    assert [s.F for s in cube] == list(sweep.PAPER_F) and {s.robot for s in cube} == {"cube"}


@pytest.mark.parametrize("kw, match", [
    (dict(robot="moon"), "robot.kind"),
    (dict(robot="cube", active=2), "active"),          # what the lattice loop does not take, refused at once
    (dict(robot="cube", bond_strength=5.0), "bond_strength"),
])
def test_grid_refuses_a_robot_or_what_it_does_not_take(kw, match):
    with pytest.raises(ValueError, match=match):
        sweep.grid("tower", 1, robots=3, **kw)


def test_cube_record_has_the_sweep_fields_from_its_own_result():
    spec, = sweep.grid("tower", 1, robots=3, robot="cube")
    rec = sweep.run_one(spec)
    assert rec["error"] is None and rec["robot"] == "cube" and rec["run_id"] == spec.run_id
    assert rec["run_id"] == sweep.run_id(rec)        # a record names its own id (a rerun finds it)
    assert (rec["structure"], rec["metric"], rec["n_robots"], rec["joined"]) == ("tower", "height", 3, 3)
    assert "spheres" not in rec and "sim_steps" not in rec and "sim_time" not in rec
    assert sum(v for k, v in rec.items() if k.startswith("stop_")) == 3
    # modules stand on the plane (z = 0) on a lattice of pitch 2.4 (the edge): centers at z = 1.2 + 2.4 k,
    # and two bonded modules one pitch apart, face to face
    zs = [c[2] for c in rec["centers"]]
    assert len(rec["centers"]) == 3 and all(abs((z - 1.2) / 2.4 - round((z - 1.2) / 2.4)) < 1e-9 for z in zs)
    assert rec["min_center_distance"] == pytest.approx(2.4)
    assert rec["height"] == rec["value"] == pytest.approx(max(zs))       # the tower's metric: its top center
    assert rec["growth"]["n"] == [1, 2, 3] and rec["growth"]["value"][-1] == rec["value"]
    assert rec["growth"]["peak_stress"][-1] == pytest.approx(rec["peak_stress"], abs=1e-6)
    assert rec["max_bond_stress"] > 0 and rec["pivots"] >= 0 and rec["lattice"]["contact"] == "face"
    assert sweep.run_one(spec)["centers"] == rec["centers"]        # the same seed, the same run


def test_cube_bridge_record_ends_at_its_crossing():
    spec, = sweep.grid("bridge", 1, robots=40, F=25.0, gap=20.0, robot="cube")
    rec = sweep.run_one(spec)
    assert rec["error"] is None and rec["crossed"] is True
    # the run ends with the module that crossed: it is the last one added
    assert rec["robots_to_cross"] == rec["n_robots"] == rec["joined"] == len(rec["centers"])
    assert rec["stop_crossed"] == 1 and rec["metric"] == "reach"


def test_sweep_api_and_command_take_the_robot(tmp_path):
    import rb_bullet as rb

    recs = rb.sweep("tower", seeds=1, robots=2, robot="cube", out=tmp_path / "api")
    assert [r["robot"] for r in recs] == ["cube"] and recs[0]["joined"] == 2
    r = subprocess.run([sys.executable, "tools/sweep.py", "--preset", "tower-F", "--robot", "cube", "--seeds", "1",
                        "--robots", "3", "--dry-run"], cwd=ROOT, env=TOOLS_ENV, capture_output=True, text=True,
                       timeout=60)
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert len(lines) == 5 and all('"robot": "cube"' in line for line in lines)
    assert lines[0].split()[0] == sweep.RunSpec("tower", 3, 0, 1.0, 3.0, 5, model=(("moment_unit", "diameter"),
                                                ("reversal", "undo")), robot="cube").run_id
    bad = subprocess.run([sys.executable, "tools/sweep.py", "--scenario", "tower", "--robot", "moon", "--seeds", "1",
                          "--out", str(tmp_path / "o")], cwd=ROOT, env=TOOLS_ENV, capture_output=True, text=True,
                         timeout=60)
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1 and "--robot" in bad.stderr
    assert "Traceback" not in bad.stderr and not (tmp_path / "o").exists()


# -- the study of the four structures (docs/robots.md), from hand-made records --------------------------------

def _records(structure: str, robot: str, seeds, value, stress, crossed=None, robots=None) -> list[dict]:
    """Records named as the study's specs name them: ``value(F, seed)`` and ``stress(F, seed)`` after the last robot."""
    out = []
    for s in rs.specs(structure, robot, seeds, robots=robots):
        n = s.robots
        v, p = value(s.F, s.seed), stress(s.F, s.seed)
        rec = {"run_id": s.run_id, "seed": s.seed, "F": s.F, "B": s.B, "J": s.J, "gap": s.gap, "robots": n,
               "metric": "height", "value": v, "peak_stress": p, "n_robots": n, "error": None,
               # a run growing linearly: after robot k, k/n of the final value and stress
               "growth": {"n": list(range(1, n + 1)), "value": [v * k / n for k in range(1, n + 1)],
                          "peak_stress": [p * k / n for k in range(1, n + 1)]}}
        if crossed is not None:
            rec["crossed"], rec["robots_to_cross"] = crossed(s, s.seed)
            rec["n_robots"] = rec["robots_to_cross"] or n
        out.append(rec)
    return out


def test_study_tables_from_hand_made_records():
    seeds = range(3)
    # seeds 0, 1, 2 give F, 2F, 3F: the median is 2F, the quartiles 1.5F and 2.5F; the stress 10 F^2
    recs = _records("tower", "cube", seeds, lambda F, s: F * (s + 1), lambda F, s: 10 * F * F)
    rows = rs.structure_table(recs, "tower", seeds)
    assert [r["F"] for r in rows] == list(sweep.PAPER_F) and {r["robot"] for r in rows} == {"cube"}
    assert rows[1]["value"] == pytest.approx((5.0, 3.75, 6.25)) and rows[1]["runs"] == 3
    laws = rs.power_laws(rows)["cube"]
    assert laws["value"]["p"] == pytest.approx(1.0) and laws["stress"]["p"] == pytest.approx(2.0)
    # after 60 of 100 robots, a linearly growing run has 0.6 of its final value
    assert rs.structure_table(recs, "tower", seeds, n=60)[0]["value"][0] == pytest.approx(0.6 * 2.0)
    # a record that raised, or a seed not asked for, is not used
    recs[0]["error"] = "RuntimeError: no"
    assert rs.cells(recs, "tower", "cube", seeds)[1] == 1
    assert rs.structure_table(recs, "tower", range(2))[0]["runs"] == 1


def test_study_bridge_cells_score_success_below_100():
    seeds = range(4)
    # FireAnt3D crosses with 10 robots in every seed; the cube with 50 in seeds 0-1 and 150 (over the
    # budget's rule: not a success) in seed 2; seed 3 never
    fa = _records("bridge", "fireant3d", seeds, lambda F, s: 1.0, lambda F, s: 1.0, crossed=lambda sp, s: (True, 10))
    cube = _records("bridge", "cube", seeds, lambda F, s: 1.0, lambda F, s: 1.0,
                    crossed=lambda sp, s: [(True, 50), (True, 50), (True, 150), (False, None)][s])
    rows = rs.bridge_table(fa + cube, seeds)
    assert len(rows) == 21 and rows[0]["cell"] == (5.0, 3.0, 5, 20.0) and rows[-1]["cell"] == (10.0, 6.0, 5, 30.0)
    assert all(r["fireant3d"]["success_rate"] == 1.0 and r["fireant3d"]["median"] == 10 for r in rows)
    assert all(r["cube"]["success_rate"] == 0.5 and r["cube"]["crossed"] == 3 for r in rows)
    text = rs.markdown(fa + cube, seeds)
    assert "| F=5 B=3 J=5 gap 20 | 100% (4/4) | 10.0 | 50% (3/4) |" in text
    assert "FireAnt3D in 21 cells, the cube in 0 (of 21)" in text


def test_study_command_draws_its_figures_and_refuses_bad_input(tmp_path):
    from rb_bullet.experiments import archive

    seeds = range(2)
    recs = []
    for s in ("tower", "chain", "cantilever"):
        for robot in rs.ROBOTS:
            recs += _records(s, robot, seeds, lambda F, k: F ** 0.5 + k, lambda F, k: 10 * F + k)
    folder = tmp_path / "records"
    folder.mkdir()
    for name in {rs.CUBE_FILE, *(f for f, _ in rs.SOURCES.values())}:   # each file holds them all: found by id
        archive.pack(recs, folder / name)
    figs = tmp_path / "figs"
    figs.mkdir()
    assert rs.main(["--records", str(folder), "--seeds", "2", "--figures", str(figs),
                    "--markdown", str(tmp_path / "r.md")]) == 0
    assert sorted(p.name for p in figs.iterdir()) == ["robots_growth.png", "robots_structures.png",
                                                      "robots_table1.png"]
    assert "**tower** (100 robots)" in (tmp_path / "r.md").read_text()
    for args, match in ((["--records", str(tmp_path / "nope")], "not a folder"),
                        (["--records", str(figs)], rs.CUBE_FILE),
                        (["--records", str(folder), "--figures", str(tmp_path / "nope")], "--figures")):
        r = subprocess.run([sys.executable, "tools/robots_study.py", *args], cwd=ROOT, env=TOOLS_ENV,
                           capture_output=True, text=True, timeout=120)
        assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and match in r.stderr, r.stderr


def test_stored_cube_records_rerun_to_the_same_record():
    """The stored cube records keep their meaning: a bridge and a 100-module chain come back field for field."""
    from rb_bullet.experiments import archive

    stored = {r["run_id"]: r for r in archive.read(ROOT / "docs" / "records" / rs.CUBE_FILE)}
    assert len(stored) == 360 and not any(r["error"] for r in stored.values())
    bridge = next(s for s in rs.specs("bridge", "cube", [3]) if (s.F, s.gap) == (10.0, 25.0))
    chain = next(s for s in rs.specs("chain", "cube", [2]) if s.F == 2.5)
    for spec in (bridge, chain):
        got, want = sweep.run_one(spec), stored[spec.run_id]
        skip = ("wall_s", "cpu_s", "version")   # the version that made them aside
        assert {k: v for k, v in got.items() if k not in skip} == {k: v for k, v in want.items() if k not in skip}
