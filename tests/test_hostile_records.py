"""Records of another version given to ``tools/results.py`` (issue 39, case 13), through the real script.

The records are a stored sweep's (``docs/records/results-matrix.jsonl.gz``), one of them changed by hand:
the scorecard names the record and the field it cannot read, in one line, exit 2, and writes nothing.
"""
from __future__ import annotations

import subprocess

import pytest
from _procs import REPO, command, env, one_line

from rb_bullet.experiments import archive

STORED = REPO / "docs" / "records" / "results-matrix.jsonl.gz"


def _changed(tmp_path, change):
    recs = archive.read(STORED)
    victim = next(r for r in recs if not r.get("error") and r["scenario"] == "bridge")
    change(victim)
    packed = tmp_path / "changed.jsonl.gz"
    archive.pack(recs, packed)
    return packed, victim["run_id"]


def _drop(key):
    return lambda r: r.pop(key)


def _set(key, value):
    def f(r):
        r[key] = value
    return f


def _short_growth(r):
    r["growth"]["value"] = r["growth"]["value"][:-1]


@pytest.mark.parametrize("change, says", [
    (_drop("growth"), "has no 'growth' (a record of another version?)"),
    (_drop("peak_stress"), "has no 'peak_stress'"),
    (_set("value", "12.5"), "'value' is str '12.5', not int or float"),
    (_set("F", True), "'F' is bool"),
    (_set("crossed", "yes"), "'crossed' is str"),
    (_set("growth", {"n": [1], "value": ["a"], "peak_stress": [1.0]}), "growth 'value' is not a list of numbers"),
    (_short_growth, "growth's series differ in length"),
    (_set("spheres", [[1.0, 2.0]]), "'spheres' is not a list of [x, y, z] numbers"),
    (_set("spheres", [["a", "b", "c"]]), "'spheres' is not a list of [x, y, z] numbers"),
    (_set("spheres", [[1.0, 2.0, None]]), "'spheres' is not a list of [x, y, z] numbers"),
    (_set("spheres", [[10 ** 400, 2.0, 3.0]]), "'spheres' is not a list of [x, y, z] numbers"),
    (_set("value", float("nan")), "'value' is float 'nan', not a finite number"),
    (_set("peak_stress", float("inf")), "'peak_stress' is float 'inf', not a finite number"),
    (_set("growth", {"n": [1], "value": [float("nan")], "peak_stress": [1.0]}),
     "growth 'value' is not a list of numbers"),
])
def test_a_record_of_another_version_is_named(tmp_path, change, says):
    """Case 13: a missing field or a field of another type: one line naming the record, exit 2, no file."""
    packed, rid = _changed(tmp_path, change)
    p = subprocess.run(command(["tools/results.py", "--records", str(packed), "--out", str(tmp_path / "r.md")]),
                       cwd=REPO, env=env(), capture_output=True, text=True, timeout=180)
    assert p.returncode == 2
    line = one_line(p)
    assert f"record {rid}" in line and says in line, line
    assert not (tmp_path / "r.md").exists()


@pytest.mark.parametrize("tool, out", [("tools/figures.py", "figs"), ("tools/shapes.py", "s.md"),
                                       ("tools/fidelity.py", "f.md")])
def test_the_other_record_commands_name_a_bad_sphere(tmp_path, tool, out):
    """The figures, shapes and fidelity commands read spheres too: one line naming the record, exit 2, nothing."""
    towers = [r for r in archive.read(STORED) if not r.get("error") and r["scenario"] == "tower"][:20]
    towers[3]["spheres"] = [[1.0, 2.0]]
    packed = tmp_path / "towers.jsonl.gz"
    archive.pack(towers, packed)
    p = subprocess.run(command([tool, "--records", str(packed), "--out", str(tmp_path / out)]),
                       cwd=REPO, env=env(), capture_output=True, text=True, timeout=180)
    assert p.returncode == 2
    line = one_line(p)
    assert f"record {towers[3]['run_id']}" in line and "'spheres' is not a list of [x, y, z] numbers" in line, line
    assert not (tmp_path / out).exists()
