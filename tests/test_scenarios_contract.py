"""The output contract, for every bundled scenario file.

Every file in ``scenarios/`` (found through ``config.registry()``, so a new
file is covered without touching this test) loads, runs a few robots through
the command line, and writes the three files of the contract: parseable, with
every key and column, finite, every robot accounted for, and the same bytes
(wall times aside) for the same seed. Three CLI runs per scenario, shared by
all the assertions (module-scoped fixtures).
"""
from __future__ import annotations

import csv
import io
import json
import math
import os
import subprocess
import sys
from collections import Counter
from pathlib import Path

import pytest

from rb_bullet.core import config
from rb_bullet.core.config import get, registry
from rb_bullet.core.output import GROWTH_COLUMNS
from rb_bullet.sim.climber import STOP_REASONS

REPO = Path(__file__).resolve().parent.parent
ROBOTS = 3
NAMES = sorted(registry())

SUMMARY_KEYS = {"scenario", "seed", "params", "robots", "joined", "stop_reasons", "peak_stress",
                "wall_s", "sim_steps", "version"}
BRIDGE_KEYS = {"crossed", "robots_to_cross"}
CONTRACT_COLUMNS = {"n", "peak_stress", "max_sensed_force", "max_recruit", "stop_reason", "sim_steps", "wall_s"}


def _reject_constant(name):
    raise ValueError(f"non-finite number {name} in JSON")


def _json(path: Path):
    """Parsed JSON; NaN and Infinity (which json.loads accepts by default) are errors."""
    return json.loads(path.read_text(), parse_constant=_reject_constant)


def _cli(name: str, seed: int, out: Path) -> dict:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]))
    p = subprocess.run([sys.executable, "-m", "rb_bullet.scenario", name, "--robots", str(ROBOTS),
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
    return name, {"a": _cli(name, 0, root / "a"), "b": _cli(name, 0, root / "b"), "c": _cli(name, 1, root / "c")}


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
    assert sc.robots >= 1 and sc.metric in config.METRICS.values()


def test_summary_keys(runs):
    name, r = runs
    sc = get(name)
    s = r["a"]["summary"]
    need = SUMMARY_KEYS | {sc.metric} | (BRIDGE_KEYS if sc.structure == "bridge" else set())
    assert need <= set(s), f"missing {need - set(s)}"
    assert s["scenario"] == sc.name and s["seed"] == 0 and s["robots"] == ROBOTS
    params = {"F", "B", "J"} | ({"gap"} if sc.structure == "bridge" else set())
    assert set(s["params"]) == params
    assert s["params"]["F"] == sc.params.F and s["params"]["B"] == sc.params.B and s["params"]["J"] == sc.params.J
    assert s["interrupted"] is False
    assert isinstance(s["sim_steps"], int) and s["sim_steps"] > 0
    if sc.structure == "bridge":
        assert s["params"]["gap"] == sc.environment.gap
        assert isinstance(s["crossed"], bool)
        assert (s["robots_to_cross"] is None) == (not s["crossed"])


def test_growth_rows_and_columns(runs):
    name, r = runs
    metric = get(name).metric
    run = r["a"]
    assert CONTRACT_COLUMNS | {metric} <= set(run["columns"])
    assert run["columns"] == [c.format(metric=metric) for c in GROWTH_COLUMNS]
    assert len(run["rows"]) == run["summary"]["robots"] == ROBOTS
    assert [int(row["n"]) for row in run["rows"]] == list(range(1, ROBOTS + 1))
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
    assert _no_wall(r["a"])[1] != _no_wall(r["c"])[1]
