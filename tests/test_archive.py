"""Packed sweep records (``experiments.archive``) and the fidelity report that reads them."""
from __future__ import annotations

import gzip
import json
import subprocess
import sys
from pathlib import Path

from rb_bullet.core import config
from rb_bullet.experiments import archive
from rb_bullet.experiments.sweep import RecordStore

REPO = Path(__file__).resolve().parent.parent


def _recs():
    return [{"run_id": f"{i:012x}", "scenario": "tower", "seed": i, "value": 1.5 * i, "error": None}
            for i in (3, 1, 2)]


def test_pack_is_sorted_deduplicated_and_byte_reproducible(tmp_path):
    a, b = tmp_path / "a.jsonl.gz", tmp_path / "b.jsonl.gz"
    recs = _recs()
    assert archive.pack(recs + [dict(recs[0], value=99.0)], a) == 3
    archive.pack(list(reversed(recs)), b)
    assert a.read_bytes() == b.read_bytes()              # no timestamp, order-free
    got = archive.read(a)
    assert [r["run_id"] for r in got] == sorted(r["run_id"] for r in recs)
    assert got[-1]["value"] == 4.5                        # the first record of a run id is kept
    lines = gzip.decompress(a.read_bytes()).decode().splitlines()
    assert len(lines) == 3 and json.loads(lines[0])["seed"] == 1


def test_load_reads_folders_and_packed_files_alike(tmp_path):
    store = RecordStore(tmp_path / "sweep")
    recs = _recs()
    for r in recs[:2]:
        store.write(r)
    packed = tmp_path / "p.jsonl.gz"
    archive.pack(recs[1:], packed)
    got = archive.load(tmp_path / "sweep", packed)
    assert sorted(r["run_id"] for r in got) == sorted(r["run_id"] for r in recs)
    assert archive.load(packed) == archive.read(packed)


def test_fidelity_bad_input(tmp_path):
    for args, msg in ((["--records", str(tmp_path / "none")], "not a folder"),
                      (["--records", str(tmp_path), "--out", str(tmp_path / "x" / "f.md")], "parent folder")):
        p = subprocess.run([sys.executable, "tools/fidelity.py", *args], cwd=REPO, capture_output=True, text=True,
                           env={"PYTHONPATH": str(REPO), "PATH": "/usr/bin:/bin"}, timeout=120)
        assert p.returncode == 2 and msg in p.stderr and "Traceback" not in p.stderr


def test_fidelity_renders_the_stored_screen(tmp_path):
    out = tmp_path / "f.md"
    screen = "docs/records/before-d106fce/fidelity-screen.jsonl.gz"
    p = subprocess.run([sys.executable, "tools/fidelity.py", "--records", screen,
                        "--out", str(out)], cwd=REPO, capture_output=True, text=True,
                       env={"PYTHONPATH": str(REPO), "PATH": "/usr/bin:/bin"}, timeout=120)
    assert p.returncode == 0, p.stderr
    text = out.read_text()
    # those bridges' gaps were measured between the faces, the default then
    # the tables name each group by what differs from today's defaults (moments in diameters, the literal reversal)
    old = "moment_unit=radius, reversal=progress"
    rows = [line for line in text.splitlines() if line.startswith(f"| gap_measure=faces, {old} |")]
    assert rows and "0/3" in rows[0]                        # it crosses no gap-25 bridge at F=10
    assert f"| force_unit=robot, gap_measure=faces, {old} |" in text
    assert "| gap_measure=faces, moment_unit=radius |" in text   # the literal reversal: today's


def test_fidelity_pairs_bridges_with_the_other_structures_of_their_reading(monkeypatch):
    """A bridge-only reading leaves towers as they are: each bridge group gets the towers of its reading."""
    monkeypatch.setattr(config, "DEFAULTS", {**config.RECORD_BASE, "gap_measure": "axes"})
    from rb_bullet.experiments import fidelity

    def rec(i, scenario, gap=None, **model):
        return {"run_id": f"{i:012x}", "scenario": scenario, "gap": gap, "model": model, "error": None}

    recs = [rec(1, "tower"), rec(2, "bridge", 25.0, gap_measure="axes"), rec(3, "bridge", 25.0),
            rec(4, "tower", force_unit="robot"), rec(5, "bridge", 25.0, force_unit="robot")]
    groups = {k: sorted(int(r["run_id"], 16) for r in v) for k, v in fidelity.by_reading(recs).items()}
    assert groups == {"default": [1, 2], "force_unit=robot": [4],
                      "force_unit=robot, gap_measure=faces": [4, 5], "gap_measure=faces": [1, 3]}


def test_unpack_writes_a_sweep_folder_that_resumes(tmp_path):
    """A packed file unpacked into a sweep folder gives back its records; records already there are kept."""
    packed = tmp_path / "p.jsonl.gz"
    recs = _recs()
    archive.pack(recs, packed)
    store = RecordStore(tmp_path / "sweep")
    store.write(dict(recs[0], value=-1.0))                 # already there: kept, not replaced
    assert archive.unpack(packed, tmp_path / "sweep") == 2
    assert store.done() == {r["run_id"] for r in recs}
    assert {r["run_id"]: r["value"] for r in archive.load(tmp_path / "sweep")}[recs[0]["run_id"]] == -1.0
    env = {"PYTHONPATH": str(REPO), "PATH": "/usr/bin:/bin"}
    cmd = [sys.executable, "-m", "rb_bullet.experiments.archive", "--unpack"]
    ok = subprocess.run(cmd + [str(packed), str(tmp_path / "other")], capture_output=True, text=True, env=env)
    assert ok.returncode == 0 and "wrote 3 records" in ok.stdout
    second = tmp_path / "q.jsonl.gz"
    archive.pack([dict(recs[0], run_id="e" * 12)], second)
    two = subprocess.run(cmd + [str(packed), str(second), str(tmp_path / "both")], capture_output=True, text=True,
                         env=env)
    assert two.returncode == 0 and "wrote 4 records" in two.stdout
    truncated = tmp_path / "t.jsonl.gz"
    truncated.write_bytes(packed.read_bytes()[:-12])
    for bad in ([str(tmp_path / "missing.jsonl.gz"), str(tmp_path / "x")], [str(packed)],
                [str(packed), str(truncated), str(tmp_path / "half")], [str(packed), str(second)]):
        p = subprocess.run(cmd + bad, capture_output=True, text=True, env=env)
        assert p.returncode == 2 and len(p.stderr.splitlines()) == 1 and "Traceback" not in p.stderr, p.stderr
    assert not (tmp_path / "half" / "records").exists() or not any((tmp_path / "half" / "records").iterdir())


def test_a_truncated_pack_and_mixed_readings_are_one_line(tmp_path):
    packed = tmp_path / "p.jsonl.gz"
    archive.pack(_recs(), packed)
    bad = tmp_path / "bad.jsonl.gz"
    bad.write_bytes(packed.read_bytes()[:-12])
    mixed = tmp_path / "mixed.jsonl.gz"
    archive.pack(_recs() + [{"run_id": "f" * 12, "model": {"force_unit": "robot"}, "error": None}], mixed)
    env = {"PYTHONPATH": str(REPO), "PATH": "/usr/bin:/bin"}
    for records, msg in ((bad, "cannot read the records"), (mixed, "2 readings of the paper")):
        p = subprocess.run([sys.executable, "tools/results.py", "--records", str(records), "--out",
                            str(tmp_path / "r.md")], cwd=REPO, capture_output=True, text=True, env=env, timeout=120)
        assert p.returncode == 2 and msg in p.stderr and "Traceback" not in p.stderr, p.stderr
    assert not (tmp_path / "r.md").exists()
    assert len(archive.load_checked([mixed])) == 4       # fidelity.py reads several readings


def test_fidelity_f_by_f_rows_are_the_records_figures():
    """The F-by-F table: one row per F from the stored records, each figure recomputed here; None when incomplete."""
    import numpy as np

    from rb_bullet.experiments import fidelity
    recs = [r for r in archive.load_checked([str(REPO / "docs/records/fidelity-robot-undo-s0-9.jsonl.gz")])
            if r["B"] == 3.0 and r["J"] == 5]
    rows = fidelity.by_f_rows(recs)
    assert [row[0] for row in rows] == ["1", "2.5", "5", "10", "25"]
    at10 = dict(zip(["F", "tower", "tower_rev", "chain", "chain_rev", "gain", "stall", "reach", "bridge"], rows[3]))
    towers = [r for r in recs if r["scenario"] == "tower" and r["F"] == 10.0]
    assert len(towers) == 10 and at10["tower"] == f"{np.mean([r['value'] for r in towers]):.1f}"
    rev = 100.0 * sum(r["stop_reversal"] for r in towers) / sum(r["n_robots"] for r in towers)
    assert at10["tower_rev"] == f"{rev:.0f}"
    bridges = [r for r in recs if r["scenario"] == "bridge" and r["F"] == 10.0 and r["gap"] == 25.0]
    crossed = sum(1 for r in bridges if r["crossed"] and r["robots_to_cross"] < 100)
    assert at10["bridge"] == f"{crossed}/{len(bridges)}" and len(bridges) == 10
    assert rows[0][-1] == "-"                   # no bridges at F = 1
    assert fidelity.by_f_rows([r for r in recs if not (r["scenario"] == "chain" and r["F"] == 25.0)]) is None
