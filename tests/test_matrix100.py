"""The 100-seed matrix's tool (experiments.matrix100): its parts, status, packing and command line."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from rb_bullet.experiments import archive, grid
from rb_bullet.experiments import matrix100 as m
from rb_bullet.experiments.records import RecordStore

ROOT = Path(__file__).resolve().parent.parent
ENV = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))


def _cli(*args, cwd=ROOT):
    return subprocess.run([sys.executable, str(ROOT / "tools" / "matrix100.py"), *args], cwd=cwd, env=ENV,
                          capture_output=True, text=True, timeout=120)


def _record(spec, error=None):
    return {"run_id": spec.run_id, "scenario": spec.scenario, "F": spec.F, "B": spec.B, "J": spec.J,
            "seed": spec.seed, "gap": spec.gap, "robots": spec.robots, "error": error}


def test_the_parts_are_the_issue_s_7200_runs_with_the_shared_cells_counted_once(tmp_path):
    rows = {r["part"]: r for r in m.status(tmp_path)}
    assert list(rows) == list(m.PARTS)
    assert {p: r["runs"] for p, r in rows.items()} == {
        "tower-F": 500, "chain-F": 500, "cantilever-F": 500, "table1-F": 900, "tower-B": 600, "tower-J": 600,
        "chain-B": 600, "cantilever-B": 600, "cantilever-J": 600, "chain-J": 600, "table1-BJ": 1200}
    assert sum(r["runs"] for r in rows.values()) == 7200
    assert all(r["recorded"] == r["raised"] == 0 for r in rows.values())


def test_status_counts_recorded_and_raised_runs_and_pack_splits_by_structure_and_family(tmp_path):
    store = RecordStore(tmp_path / "sw")
    tower = grid.preset("tower-B", seeds=m.SEEDS, robots=m.ROBOTS, model=dict(m.MODEL))
    shared = [s for s in tower if s.B == 3.0][:2]        # B = 3, J = 5: tower-F's cells
    own = [s for s in tower if s.B != 3.0][:3]
    bridge = grid.preset("table1-BJ", seeds=m.SEEDS, robots=m.ROBOTS, model=dict(m.MODEL))[:1]
    for s in shared + own:
        store.write(_record(s))
    store.write(_record(bridge[0], error="RuntimeError: boom"))
    rows = {r["part"]: r for r in m.status(tmp_path / "sw")}
    assert (rows["tower-F"]["recorded"], rows["tower-B"]["recorded"]) == (2, 3)
    assert (rows["table1-BJ"]["recorded"], rows["table1-BJ"]["raised"]) == (1, 1)
    out = tmp_path / "packed"
    out.mkdir()
    assert m.pack(tmp_path / "sw", out) == {"m100-table1-BJ": 1, "m100-tower-BJ": 3, "m100-tower-F": 2}
    assert {r["run_id"] for r in archive.read(out / "m100-tower-BJ.jsonl.gz")} == {s.run_id for s in own}
    first = (out / "m100-tower-F.jsonl.gz").read_bytes()
    m.pack(tmp_path / "sw", out)
    assert (out / "m100-tower-F.jsonl.gz").read_bytes() == first


def test_the_packed_tower_records_are_the_parts_own_runs(tmp_path):
    # the run ids of today's presets are those the frozen checkout recorded: a resumed part skips them
    archive.unpack([str(ROOT / "docs" / "records" / "m100-tower-F.jsonl.gz")], tmp_path / "sw")
    rows = {r["part"]: r for r in m.status(tmp_path / "sw")}
    assert (rows["tower-F"]["runs"], rows["tower-F"]["recorded"], rows["tower-F"]["raised"]) == (500, 500, 0)
    assert rows["tower-B"]["recorded"] == 0
    # so running the part again (at low priority) runs nothing and says it is complete
    r = _cli("run", "--out", str(tmp_path / "sw"), "--parts", "tower-F", "--low-priority")
    assert r.returncode == 0, r.stderr
    assert r.stdout.splitlines()[-1] == "tower-F: 500 of 500 runs recorded"
    assert len(list((tmp_path / "sw" / "records").iterdir())) == 500


def test_the_command_line(tmp_path):
    r = _cli("run", "--out", "m100", "--dry-run", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert len(lines) == len(m.PARTS)
    assert all(f"--preset {p} --seeds 100 --robots 100 --workers 2" in ln for p, ln in zip(m.PARTS, lines))
    assert all("--model moment_unit=diameter --model reversal=undo" in ln for ln in lines)
    assert all(ln.endswith(f"--out {tmp_path / 'm100'}") for ln in lines)   # the caller's folder, made absolute
    for args, fragment in ((["run", "--out", "x", "--parts", "tower-Q"], "unknown part(s) tower-Q"),
                           (["run", "--out", "x", "--code", str(tmp_path)], "no tools/sweep.py there"),
                           (["run", "--out", "no/such/x"], "parent folder"),
                           (["status", "--records", str(tmp_path)], "not a sweep folder"),
                           (["pack", "--records", str(tmp_path), "--into", "."], "not a sweep folder"),
                           (["run", "--out", "x", "--workers", "0"], "must be a positive integer")):
        r = _cli(*args, cwd=tmp_path)
        assert r.returncode == 2 and len(r.stderr.splitlines()) == 1 and fragment in r.stderr, (args, r.stderr)
    assert not any(tmp_path.iterdir())
    (tmp_path / "sw" / "records" / "x.json").mkdir(parents=True)   # a folder where a record should be
    r = _cli("status", "--records", str(tmp_path / "sw"))
    assert r.returncode == 2 and len(r.stderr.splitlines()) == 1 and "is not a file" in r.stderr, r.stderr
