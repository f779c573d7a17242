"""The output contract, for every bundled scenario file.

Every file in ``scenarios/`` (found through ``scenario.registry()``, so a new
file is covered without touching this test) loads, runs through the command
line, and writes the three files of the contract: parseable, with exactly
the keys and columns docs/outputs.md lists (written out here, not taken from the
implementation), finite, every robot accounted for, the files agreeing with
each other, and the same bytes (wall times aside) for the same seed. Three
CLI runs per scenario (30 robots twice, so that recruitment and the
warm-started truss solve are exercised; a few robots of another seed),
shared by all the assertions (module-scoped fixtures).
"""
from __future__ import annotations

import csv
import dataclasses
import io
import json
import math
import os
import re
import subprocess
import sys
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from rb_bullet.core import config, robot
from rb_bullet.core.config import get, registry
from rb_bullet.sim.climber import STOP_REASONS

REPO = Path(__file__).resolve().parent.parent
#: The bundled structure kinds' metrics.
_METRICS = [config.STRUCTURES.get(name).metric for name in config.STRUCTURES.bundled]
ROBOTS = 30       # the seed-0 runs
ROBOTS_OTHER = 5  # the seed-1 run
NAMES = sorted(registry())

# The contract, as docs/outputs.md's "Outputs of a run" states it ({metric}: height, depth or reach).
SUMMARY_KEYS = ["scenario", "structure", "seed", "params", "model", "robots", "joined", "stop_reasons",
                "peak_stress", "max_sensed_force", "{metric}", "end", "sim_steps", "wall_s", "interrupted", "version"]
BRIDGE_KEYS = ["crossed", "robots_to_cross"]
MESH_KEYS = ["environment"]
ENDS = ["robots", "crossed", "no_start", "interrupted"]
GROWTH_COLUMNS = ["n", "{metric}", "peak_stress", "max_sensed_force", "max_recruit", "stop_reason", "flips",
                  "sim_steps", "wall_s"]
ROBOT_KEYS = ["id", "center", "spheres", "sensed_force", "recruit", "zones", "stop_reason"]
BOND_KEYS = ["a", "b", "point", "stress"]


def _joined(summary: dict) -> int:
    """The robots a seed-0 run joins: ROBOTS, or fewer where a bridge crossed (the crossing robot the last)."""
    return summary["robots_to_cross"] if summary.get("crossed") else ROBOTS


def _reject_constant(name):
    raise ValueError(f"non-finite number {name} in JSON")


def _json(path: Path):
    """Parsed JSON; NaN and Infinity (which json.loads accepts by default) are errors."""
    return json.loads(path.read_text(), parse_constant=_reject_constant)


def _cli(name: str, seed: int, out: Path, robots: int = ROBOTS) -> dict:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]))
    p = subprocess.run([sys.executable, "-m", "rb_bullet.scenario", name, "--robots", str(robots),
                        "--seed", str(seed), "--out", str(out), "--quiet"],
                       cwd=out.parent, env=env, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    assert "Traceback" not in p.stderr
    files = {f: out / f for f in ("summary.json", "growth.csv", "structure.json")}
    for f in files.values():
        assert f.is_file(), f"{f.name} missing"
    rows = list(csv.DictReader(io.StringIO(files["growth.csv"].read_text())))
    return {"dir": out, "summary": _json(files["summary.json"]), "growth_text": files["growth.csv"].read_text(),
            "rows": rows, "columns": list(rows[0]) if rows else [], "structure": _json(files["structure.json"])}


@pytest.fixture(scope="module", params=NAMES)
def runs(request, tmp_path_factory):
    """Seed 0 twice and seed 1 once, for one scenario."""
    name = request.param
    root = tmp_path_factory.mktemp(name)
    return name, {"a": _cli(name, 0, root / "a"), "b": _cli(name, 0, root / "b"),
                  "c": _cli(name, 1, root / "c", ROBOTS_OTHER)}


def _finite_numbers(obj, where=""):
    if isinstance(obj, dict):
        for k, v in obj.items():
            _finite_numbers(v, f"{where}.{k}")
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            _finite_numbers(v, f"{where}[{i}]")
    elif isinstance(obj, float):
        assert math.isfinite(obj), f"{where} = {obj}"


def _no_wall(run) -> tuple:
    s = {k: v for k, v in run["summary"].items() if k != "wall_s"}
    rows = [{k: v for k, v in r.items() if k != "wall_s"} for r in run["rows"]]
    return json.dumps(s, sort_keys=True), rows


def test_every_scenario_file_is_covered():
    files = sorted(p.stem for p in (REPO / "scenarios").glob("*.toml"))
    assert files and files == NAMES


@pytest.mark.parametrize("name", NAMES)
def test_loads(name):
    sc = get(name)
    assert isinstance(sc, config.Scenario)
    assert sc == config.load(registry()[name])
    assert sc.robots >= 1 and sc.metric in _METRICS


def _bullets(text: str, name: str) -> str:
    # a bullet runs to the next bullet or to a blank line
    m = re.search(rf"^- `{re.escape(name)}`:(.*?)(?=^- `|^$|\Z)", text, flags=re.M | re.S)
    assert m, f"docs/outputs.md's outputs section no longer lists {name}"
    return m.group(1)


def test_readme_states_this_contract():
    """The lists above are the documentation's (docs/outputs.md): every name it gives, and no other."""
    text = (REPO / "docs" / "outputs.md").read_text().split("\n## Outputs of a run", 1)[1].split("\n## ", 1)[0]

    def named(part):
        return re.findall(r"`([a-z_A-Z]+)`", part)

    def top(part):
        return named(re.sub(r"\([^()]*\)", "", part))          # outside parentheses

    def inner(part, after):
        return named(re.search(rf"{after} \(([^()]*)\)", part).group(1))

    summary = _bullets(text, "summary.json")
    assert sorted(top(summary)) == sorted([k for k in SUMMARY_KEYS if k != "{metric}"] + BRIDGE_KEYS + MESH_KEYS)
    assert inner(summary, "`params`") == ["F", "B", "J", "gap"]
    assert inner(summary, "the metric") == ["height", "depth", "reach"]
    assert sorted(set(_METRICS)) == sorted(inner(summary, "the metric"))
    assert inner(summary, "`end`") == ENDS
    growth = _bullets(text, "growth.csv")
    assert top(growth) == [c for c in GROWTH_COLUMNS if c != "{metric}"] and "`n`, the metric," in growth
    robots_part, bonds_part = _bullets(text, "structure.json").split(" and bonds ", 1)
    assert named(robots_part) == ROBOT_KEYS
    assert named(bonds_part) == BOND_KEYS


def test_summary_keys(runs):
    name, r = runs
    sc = get(name)
    s = r["a"]["summary"]
    need = [k.format(metric=sc.metric) for k in SUMMARY_KEYS] + (BRIDGE_KEYS if sc.structure == "bridge" else []) \
        + (MESH_KEYS if sc.environment.kind == "mesh" else [])
    assert set(s) == set(need), f"missing {set(need) - set(s)}, not in the contract {set(s) - set(need)}"
    assert s["scenario"] == sc.name and s["structure"] == sc.structure and s["seed"] == 0
    assert s["robots"] == s["joined"] == _joined(s)
    params = {"F", "B", "J"} | ({"gap"} if sc.structure == "bridge" else set())
    assert set(s["params"]) == params
    assert s["params"]["F"] == sc.params.F and s["params"]["B"] == sc.params.B and s["params"]["J"] == sc.params.J
    assert s["interrupted"] is False
    assert isinstance(s["sim_steps"], int) and s["sim_steps"] > 0
    assert isinstance(s["version"], str) and s["version"]
    assert s["model"] == dataclasses.asdict(sc.model)
    assert s["end"] in ENDS
    if sc.structure == "bridge":
        assert s["params"]["gap"] == sc.environment.gap
        assert isinstance(s["crossed"], bool)
        assert (s["robots_to_cross"] is None) == (not s["crossed"])
        assert s["end"] == ("crossed" if s["crossed"] else "robots")
    else:
        assert s["end"] == "robots"


def test_files_agree(runs):
    """summary.json, growth.csv and structure.json describe the same structure."""
    _, r = runs
    run = r["a"]
    s, rows, st = run["summary"], run["rows"], run["structure"]
    last = rows[-1]
    forces = [rb["sensed_force"] for rb in st["robots"]]
    stresses = [bd["stress"] for bd in st["bonds"]]
    assert s["max_sensed_force"] == pytest.approx(max(forces), abs=1e-6)
    assert float(last["max_sensed_force"]) == pytest.approx(s["max_sensed_force"], abs=1e-6)
    assert s["peak_stress"] == pytest.approx(max(stresses), abs=1e-6)
    assert float(last["peak_stress"]) == pytest.approx(s["peak_stress"], abs=1e-6)
    assert int(last["max_recruit"]) == max(rb["recruit"] for rb in st["robots"])
    assert sum(int(row["flips"]) for row in rows) > 0
    assert [int(row["max_recruit"]) for row in rows] != [0] * len(rows), "30 robots and nobody recruits"


def test_structure_json(runs):
    name, r = runs
    sc = get(name)
    st = r["a"]["structure"]
    assert set(st) == {"robots", "bonds"}
    n = len(st["robots"])
    assert [rb["id"] for rb in st["robots"]] == list(range(n))
    for rb in st["robots"]:
        assert set(rb) == set(ROBOT_KEYS), f"robot keys {list(rb)}"
        c, sp = np.array(rb["center"]), np.array(rb["spheres"])
        assert c.shape == (3,) and sp.shape == (3, 3)
        assert np.allclose(np.linalg.norm(sp - c, axis=1), robot.ARM, atol=1e-3)
        assert isinstance(rb["sensed_force"], float) and rb["sensed_force"] >= 0
        assert len(rb["zones"]) == 3 and all(isinstance(z, int) and 0 <= z <= sc.params.J for z in rb["zones"])
        assert rb["recruit"] == max(rb["zones"])
        assert rb["stop_reason"] in STOP_REASONS
    assert st["bonds"]
    env = 0
    for bd in st["bonds"]:
        assert set(bd) == set(BOND_KEYS), f"bond keys {list(bd)}"
        a = bd["a"]
        assert len(a) == 2 and 0 <= a[0] < n and 0 <= a[1] < 3
        if bd["b"] == "env":
            env += 1
        else:
            assert len(bd["b"]) == 2 and 0 <= bd["b"][0] < n and 0 <= bd["b"][1] < 3 and bd["b"][0] != a[0]
        pt = np.array(bd["point"])
        assert pt.shape == (3,)
        # the contact lies on the surface of the bonded sphere (radius 1)
        sa = np.array(st["robots"][a[0]]["spheres"][a[1]])
        assert abs(np.linalg.norm(pt - sa) - robot.SPHERE_RADIUS) < 0.05
        assert isinstance(bd["stress"], float) and bd["stress"] >= 0
    assert env >= 1


def test_growth_rows_and_columns(runs):
    name, r = runs
    metric = get(name).metric
    run = r["a"]
    assert run["columns"] == [c.format(metric=metric) for c in GROWTH_COLUMNS]
    n = _joined(run["summary"])
    assert len(run["rows"]) == run["summary"]["robots"] == n
    assert [int(row["n"]) for row in run["rows"]] == list(range(1, n + 1))
    assert sum(int(row["sim_steps"]) for row in run["rows"]) == run["summary"]["sim_steps"]
    assert float(run["rows"][-1][metric]) == pytest.approx(run["summary"][metric])


def test_no_nan_or_inf(runs):
    _, r = runs
    for run in r.values():
        _finite_numbers(run["summary"], "summary")
        _finite_numbers(run["structure"], "structure")
        for i, row in enumerate(run["rows"]):
            for k, v in row.items():
                if k != "stop_reason":
                    assert math.isfinite(float(v)), f"growth row {i} {k} = {v}"


def test_every_robot_accounted_for(runs):
    _, r = runs
    for run in r.values():
        s, rows, st = run["summary"], run["rows"], run["structure"]
        assert sum(s["stop_reasons"].values()) == s["robots"] == len(rows)
        assert s["stop_reasons"] == dict(Counter(row["stop_reason"] for row in rows))
        assert s["joined"] == len(st["robots"]) == s["robots"]
        assert [rb["stop_reason"] for rb in st["robots"]] == [row["stop_reason"] for row in rows]


def test_stop_reasons_known(runs):
    _, r = runs
    for run in r.values():
        assert {row["stop_reason"] for row in run["rows"]} <= set(STOP_REASONS)
        assert set(run["summary"]["stop_reasons"]) <= set(STOP_REASONS)


def test_deterministic(runs):
    _, r = runs
    assert _no_wall(r["a"]) == _no_wall(r["b"])
    assert r["a"]["structure"] == r["b"]["structure"]


def test_seed_changes_the_run(runs):
    _, r = runs
    a, c = _no_wall(r["a"])[1], _no_wall(r["c"])[1]
    assert len(c) == ROBOTS_OTHER and a[:ROBOTS_OTHER] != c
