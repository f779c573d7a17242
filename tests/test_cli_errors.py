"""Bad input to every command: one line on stderr, exit status 2, no traceback, nothing written.

One table: each row is a command line and a fragment of the message it must
print. Every command runs in a subprocess with ``cwd=tmp_path``, so a default
output folder (``runs/...``) would show up there; the test asserts that the
folder is left exactly as it was.
"""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent

# Files each row may refer to (relative to tmp_path).
FILES = {
    "unknown_key.toml": '[scenario]\nstructure = "tower"\ncolour = "red"\n',
    "unknown_section.toml": '[scenario]\nstructure = "tower"\n[weather]\nwind = 3\n',
    "wrong_type.toml": '[scenario]\nstructure = "tower"\nrobots = "many"\n',
    "invalid.toml": '[scenario\nstructure = "tower"\n',
    "goal_inside.toml": ('[scenario]\nstructure = "cantilever"\n[environment]\nkind = "ledge"\n'
                         '[goal]\npoint = [-5.0, 0.0, -1.0]\n'),
    "goal_scalar.toml": '[scenario]\nstructure = "tower"\n[goal]\npoint = 5\n',
    "name_path.toml": '[scenario]\nname = "../escape"\nstructure = "tower"\n',
    "binary.toml": b"\xff\xfe\x00[scenario]",
    "a_file": "not a folder\n",
    # run folders for the view command
    "empty_run/growth.csv": "n\n",
    "bad_json_run/structure.json": '{"robots": [',
    "bad_json_run/summary.json": '{"scenario": "tower", "structure": "tower"}',
    "bad_robot_run/structure.json": '{"robots": [{"id": 0, "center": [0, 0], "spheres": []}], "bonds": []}',
    "bad_robot_run/summary.json": '{"scenario": "tower", "structure": "tower"}',
    "no_summary_run/structure.json": '{"robots": [], "bonds": []}',
    "moon_run/structure.json": '{"robots": [], "bonds": []}',
    "moon_run/summary.json": '{"scenario": "moon", "structure": "moon"}',
    "lava_run/structure.json": '{"robots": [], "bonds": []}',
    "lava_run/summary.json": '{"scenario": "tower", "structure": "tower", "environment": {"kind": "lava"}}',
    "good_run/structure.json": ('{"robots": [{"id": 0, "center": [0, 0, 1], "spheres": [[1.2, 0, 1], [-0.6, 1.04, 1], '
                                '[-0.6, -1.04, 1]], "recruit": 0, "sensed_force": 0.5, "stop_reason": "reversal"}], '
                                '"bonds": []}'),
    "good_run/summary.json": '{"scenario": "tower", "structure": "tower", "seed": 0, "params": {"J": 5}}',
    "huge_j.toml": '[scenario]\nstructure = "tower"\n[params]\nJ = 9007199254740993\n',
    "far_goal.toml": '[scenario]\nstructure = "tower"\n[goal]\npoint = [0.0, 0.0, 1e308]\n',
    "active_text.toml": '[scenario]\nstructure = "tower"\nactive = "4"\n',
    "active_half.toml": '[scenario]\nstructure = "tower"\nactive = 2.5\n',
    "active_zero.toml": '[scenario]\nstructure = "tower"\nactive = 0\n',
    "active_load.toml": '[scenario]\nstructure = "tower"\nactive_load = "half"\n',
    "weak_bonds.toml": '[scenario]\nstructure = "tower"\n[params]\nbond_strength = -5.0\n',
    "text_bonds.toml": '[scenario]\nstructure = "tower"\n[params]\nbond_strength = "strong"\n',
    "inf_bonds.toml": '[scenario]\nstructure = "tower"\n[params]\nbond_strength = inf\n',
}

SCENARIO_ROWS = [
    (["scenario", "nosuch"], "unknown scenario 'nosuch'"),
    (["scenario", "tower", "--F", "abc"], "--F: not a number: 'abc'"),
    (["scenario", "tower", "--F", "nan"], "--F: not a finite number: 'nan'"),
    (["scenario", "tower", "--F", "inf"], "--F: not a finite number: 'inf'"),
    (["scenario", "tower", "--F", "0"], "--F: must be > 0"),
    (["scenario", "tower", "--F", "-2"], "--F: must be > 0"),
    (["scenario", "tower", "--B", "1"], "B must be > 1 (with B <= 1 the recruit value never grows past 1)"),
    (["scenario", "tower", "--B", "0.5"], "B must be > 1 (with B <= 1"),
    (["scenario", "tower", "--J", "0"], "--J: must be a positive integer"),
    (["scenario", "tower", "--J", "2.5"], "--J: not an integer: '2.5'"),
    (["scenario", "bridge", "--gap", "-1"], "--gap: must be > 0"),
    (["scenario", "bridge", "--gap", "1.5"], "gap must exceed the cylinders' diameter (2), got 1.5"),
    (["scenario", "bridge", "--gap", "1e6"], "gap must be <= 200"),
    (["scenario", "tower", "--gap", "5"], "--gap applies to a bridge only, not a tower"),
    (["scenario", "tower", "--active", "0"], "--active: must be a positive integer, got 0"),
    (["scenario", "tower", "--active=-2"], "--active: must be a positive integer, got -2"),
    (["scenario", "tower", "--active", "1.5"], "--active: not an integer: '1.5'"),
    (["scenario", "tower", "--active", "four"], "--active: not an integer: 'four'"),
    (["scenario", "tower", "--active", "65"], "active must be an integer in [1, 64], got 65"),
    (["scenario", "tower", "--model", "flip_budget=0"], "model.flip_budget must be an integer in [1, 100000], got 0"),
    (["scenario", "chain", "--model", "lateral=wide"], "model.lateral must be a number, got 'wide'"),
    (["scenario", "tower", "--model", "perch=sometimes"], "model.perch must be one of"),
    (["scenario", "tower", "--model", "tet_radius=0.5"], "model.tet_radius must be <= 0.49, got 0.5"),
    (["scenario", "tower", "--active-load", "half"], "--active-load: invalid choice: 'half'"),
    (["scenario", "--scenario-file", "active_text.toml"], "active must be an integer, got '4'"),
    (["scenario", "--scenario-file", "active_half.toml"], "active must be an integer, got 2.5"),
    (["scenario", "--scenario-file", "active_zero.toml"], "active must be an integer in [1, 64], got 0"),
    (["scenario", "--scenario-file", "active_load.toml"], "scenario.active_load must be one of contacts, none"),
    (["scenario", "tower", "--robots", "0"], "--robots: must be a positive integer"),
    (["scenario", "tower", "--robots", "-3"], "--robots: must be a positive integer"),
    (["scenario", "tower", "--seed", "-1"], "--seed: must be a non-negative integer"),
    (["scenario", "--scenario-file", "unknown_key.toml"], "unknown key scenario.colour"),
    (["scenario", "--scenario-file", "unknown_section.toml"], "unknown section [weather]"),
    (["scenario", "--scenario-file", "wrong_type.toml"], "robots must be an integer, got 'many'"),
    (["scenario", "--scenario-file", "invalid.toml"], "invalid.toml: not valid TOML"),
    (["scenario", "--scenario-file", "goal_inside.toml"], "lies inside the environment"),
    (["scenario", "--scenario-file", "goal_scalar.toml"], "goal.point must be three numbers, got 5"),
    (["scenario", "--scenario-file", "name_path.toml"], "scenario.name must be letters"),
    (["scenario", "--scenario-file", "binary.toml"], "binary.toml: not a text (UTF-8) file"),
    (["scenario", "--scenario-file", "missing.toml"], "cannot read scenario file missing.toml"),
    (["scenario", "tower", "--scenario-file", "unknown_key.toml"], "not both"),
    (["scenario"], "name a scenario"),
    (["scenario", "tower", "--out", "no_such_dir/run"], "parent folder no_such_dir does not exist"),
    (["scenario", "tower", "--out", "a_file"], "--out a_file exists and is not a folder"),
    (["scenario", "tower", "--video", "no_such_dir/v.mp4"], "--video no_such_dir/v.mp4: parent folder"),
    (["scenario", "tower", "--video", "v.avi"], "--video must name a .mp4 file"),
    (["scenario", "tower", "--snapshot", "no_such_dir/s.png"], "--snapshot no_such_dir/s.png: parent folder"),
    # issue 20: every value in a sane range up front, every output path checked, nothing else read
    (["scenario", "tower", "--J", "1" + "0" * 30], "J must be an integer in [1, 9007199254740992]"),
    (["scenario", "--scenario-file", "huge_j.toml"], "J must be an integer in [1, 9007199254740992]"),
    (["scenario", "tower", "--F", "5e-324"], "F must be >= 1e-06"),
    (["scenario", "--scenario-file", "far_goal.toml"], "goal.point must be <= 1e+06, got 1e+308"),
    (["scenario", "--scenario-file", "/dev/zero"], "scenario file /dev/zero is not a regular file"),
    (["scenario", "--scenario-file", "."], "scenario file . is not a regular file"),
    (["scenario", "--scenario-file", ""], "scenario file: give a file name, got an empty one"),
    (["scenario", "tower", "--active-load", "none"], "--active-load applies to several robots at once"),
    (["scenario", "tower", "--out", ""], "--out needs a folder name, got an empty one"),
    (["scenario", "tower", "--snapshot", "s.gif"], "--snapshot must name a .png, .jpg or .jpeg file"),
    (["scenario", "tower", "--video", "x.mp4", "--snapshot", "x.mp4"], "--video and --snapshot name the same file"),
    # issue 15: the bond strength
    (["scenario", "tower", "--bond-strength", "0"], "--bond-strength: must be > 0"),
    (["scenario", "tower", "--bond-strength", "-150"], "--bond-strength: must be > 0"),
    (["scenario", "tower", "--bond-strength", "nan"], "--bond-strength: not a finite number: 'nan'"),
    (["scenario", "tower", "--bond-strength", "inf"], "--bond-strength: not a finite number: 'inf'"),
    (["scenario", "tower", "--bond-strength", "strong"], "--bond-strength: not a number: 'strong'"),
    (["scenario", "--scenario-file", "weak_bonds.toml"], "bond_strength must be > 0"),
    (["scenario", "--scenario-file", "text_bonds.toml"], "bond_strength must be a number, got 'strong'"),
    (["scenario", "--scenario-file", "inf_bonds.toml"], "bond_strength must be finite"),
]

GAIT_ROWS = [
    (["gait", "--world", "moon"], "invalid choice: 'moon'"),
    (["gait", "--flips", "0"], "--flips: must be a positive integer"),
    (["gait", "--seed", "-1"], "--seed: must be a non-negative integer"),
    (["gait", "--snapshots", "no_such_dir/snaps"],
     "--snapshots no_such_dir/snaps: parent folder no_such_dir does not exist"),
    (["gait", "--snapshots", "a_file"], "--snapshots a_file exists and is not a folder"),
    (["gait", "--video", "no_such_dir/w.mp4"], "--video no_such_dir/w.mp4: parent folder"),
    (["gait", "--video", "w.avi"], "--video must name a .mp4 file"),
    (["gait", "--snapshots", ""], "--snapshots needs a folder name, got an empty one"),
]

VIEW_ROWS = [
    (["view", "no_such_run"], "run folder no_such_run does not exist"),
    (["view", "a_file"], "a_file is not a folder"),
    (["view", "empty_run"], "empty_run: no structure.json (not a run folder)"),
    (["view", "bad_json_run"], "bad_json_run/structure.json: not valid JSON"),
    (["view", "bad_robot_run"], "robot 0 needs a center (3 numbers) and 3 spheres"),
    (["view", "no_summary_run"], "no_summary_run: no summary.json"),
    (["view", "moon_run"], "structure 'moon' is not one of tower, chain, cantilever, bridge"),
    (["view", "lava_run"], "summary.json: environment is a mesh run's"),
    (["view", "good_run", "--color", "heat"], "unknown --color 'heat'; choose from recruit, stress, sensed"),
    (["view", "good_run", "--out", "no_such_dir/view"], "--out no_such_dir/view: parent folder no_such_dir"),
    (["view", "good_run", "--out", "a_file"], "--out a_file exists and is not a folder"),
    (["view"], "the following arguments are required: RUN_DIR"),
    (["scenario", "tower", "--view", "--out", "no_such_dir/run"], "parent folder no_such_dir does not exist"),
]

SOAK_ROWS = [
    (["tools/soak.py", "--seeds", "0"], "--seeds: must be a positive integer"),
    (["tools/soak.py", "--scenarios", "moon"], "unknown scenario 'moon'"),
    (["tools/soak.py", "--json", "no_such_dir/soak.json"], "--json no_such_dir/soak.json: parent folder"),
    (["tools/soak.py", "--interrupt", "2"], "--interrupt must be a probability in [0, 1], got 2"),
    (["tools/soak.py", "--signals", "HUP"], "--signals: choose from INT, TERM, KILL, got HUP"),
    (["tools/soak.py", "--robots-max", "5"], "--robots-max needs --robots"),
]

# ---- rows for tools/sweep.py and tools/figures.py ----
# A row's first item ending in ".py" runs that script from the checkout.
SWEEP_ROWS: list = [
    (["tools/sweep.py", "--scenario", "moon", "--out", "sweep"], "unknown scenario 'moon'"),
    (["tools/sweep.py", "--preset", "moon", "--out", "sweep"], "unknown preset 'moon'"),
    (["tools/sweep.py", "--scenario", "tower", "--F", "0", "--out", "sweep"], "--F: must be > 0"),
    (["tools/sweep.py", "--scenario", "tower", "--F", "10", "--out", "no_such_dir/sweep"], "does not exist"),
    # issue 20: J and the seed range checked before any run (they were error records, exit 0)
    (["tools/sweep.py", "--scenario", "tower", "--J", "1" + "0" * 30, "--out", "sweep"],
     "J must be an integer in [1, 9007199254740992]"),
    (["tools/sweep.py", "--scenario", "tower", "--seed-start", str(2**63 - 1), "--seeds", "2", "--out", "sweep"],
     "runs past the largest seed"),
    (["tools/sweep.py", "--scenario", "tower", "--out", ""], "--out needs a folder name"),
    (["tools/sweep.py", "--scenario", "tower", "--model", "margin=-1", "--out", "sweep"], "model.margin must be >= 0"),
    (["tools/sweep.py", "--scenario", "tower", "--workers", "100000", "--out", "sweep"],
     "--workers must be at most 256"),
    (["tools/sweep.py", "--scenario", "tower", "--scheduler", "", "--out", "sweep"],
     "--scheduler needs an address"),
]
FIGURES_ROWS: list = [  # figures read records and take no F: bad record folders and output paths instead
    (["tools/figures.py", "--records", "no_such_dir", "--out", "figs"], "--records no_such_dir: not a folder"),
    (["tools/figures.py", "--records", ".", "--out", "figs"], "no finished records"),
    (["tools/figures.py", "--records", ".", "--out", "no_such_dir/figs"], "does not exist"),
    (["tools/figures.py", "--records", ".", "--out", "a_file"], "--out a_file exists and is not a folder"),
]
# ---- end of sweep and figures rows ----

# The research tools: counts and seeds checked as the commands' are, in one line (some raised a traceback)
RESEARCH_ROWS: list = [
    (["tools/bonds.py", "run", "--F", "5", "--S", "100", "--out", "b.jsonl.gz", "--robots", "0"],
     "--robots: must be a positive integer, got 0"),
    (["tools/bonds.py", "run", "--F", "5", "--S", "100", "--out", "b.jsonl.gz", "--workers", "0"],
     "--workers: must be a positive integer, got 0"),
    (["tools/bonds.py", "run", "--F", "5", "--S", "100", "--out", "b.jsonl.gz", "--seed-start", "-1"],
     "--seed-start: must be a non-negative integer, got -1"),
    (["tools/bonds.py", "run"], "the following arguments are required"),
    (["tools/geometry_study.py", "run", "--seeds", "0"], "--seeds: must be a positive integer, got 0"),
    (["tools/geometry_study.py", "run", "--robots", "0"], "--robots: must be a positive integer, got 0"),
    (["tools/uneven_study.py", "run", "--first", "-1"], "--first: must be a non-negative integer, got -1"),
    (["tools/crowd.py", "run", "--out", "c", "--workers", "0"], "--workers: must be a positive integer, got 0"),
    (["tools/gait_eval.py", "--first-seed", "-1"], "--first-seed: must be a non-negative integer, got -1"),
    (["tools/join_cost.py", "--seed", "-1"], "--seed: must be a non-negative integer, got -1"),
    (["tools/shapes.py", "--records", ".", "--seed", "-1"], "--seed: must be a non-negative integer, got -1"),
    (["tools/sweep.py", "--preset", "tower-F", "--seeds", "0", "--out", "sweep"],
     "--seeds: must be a positive integer, got 0"),
]

# Output paths and counts of the reports, the benchmarks and the archive (some raised a traceback, or packed
# nothing and exited 0)
OUTPUT_ROWS: list = [
    (["tools/results.py", "--records", ".", "--out", "empty_run"], "--out empty_run is a folder, not a file"),
    (["tools/fidelity.py", "--records", ".", "--out", "empty_run"], "--out empty_run is a folder, not a file"),
    (["tools/shapes.py", "--records", ".", "--out", "s.md", "--figure", "f.txt"],
     "--figure must name a .png, .pdf or .svg file"),
    (["tools/fidelity.py", "--records", ".", "--note-file", "no_such_note.md", "--out", "f.md"],
     "--note-file no_such_note.md: cannot read it: No such file or directory"),
    (["tools/bench.py", "crowd", "--crowd-seeds", "0"], "--crowd-seeds 0: give a positive count"),
    (["tools/bench.py", "tower", "--tower-max", "-1"], "--tower-max -1: give a positive count"),
    (["tools/bench.py", "fem", "--report", "empty_run"], "--report empty_run is a folder, not a file"),
    (["tools/bench.py", "fem", "--report", "no_such_dir/r.json"], "parent folder no_such_dir does not exist"),
    (["experiments.archive", "no_such_dir", "o.jsonl.gz"], "no such sweep folder or packed file: no_such_dir"),
    (["experiments.archive", "empty_run", "o.jsonl.gz"], "no records under empty_run"),
    (["tools/crowd.py", "report", "--records", "no_such_dir"], "--records no_such_dir: no such sweep folder"),
    (["tools/crowd.py", "pack", "--out", "no_such_dir", "--dest", "c.jsonl.gz"],
     "--out no_such_dir: not a sweep folder"),
    (["tools/crowd.py", "run", "--out", "a_file"], "--out a_file exists and is not a folder"),
    (["tools/join_cost.py", "--plot", "a_file"], "a_file: not a join-cost record file"),
    (["tools/join_cost.py", "--robots", "1", "--out", "no_such_dir/o"],
     "--out no_such_dir/o: parent folder no_such_dir does not exist"),
    (["tools/gait_eval.py", "--out", "empty_run", "--seeds", "1"], "--out empty_run is a folder, not a file"),
    (["experiments.matrix100", "run", "--out", "a_file", "--dry-run"], "--out a_file exists and is not a folder"),
]

# every row runs: a tool missing from the checkout fails its rows (test_every_tool_row_names_a_tool)
ROWS = SCENARIO_ROWS + GAIT_ROWS + VIEW_ROWS + SOAK_ROWS + SWEEP_ROWS + FIGURES_ROWS + RESEARCH_ROWS + OUTPUT_ROWS


def test_every_tool_row_names_a_tool():
    tools = sorted({r[0][0] for r in ROWS if r[0][0].endswith(".py")})
    assert tools == ["tools/bench.py", "tools/bonds.py", "tools/crowd.py", "tools/fidelity.py", "tools/figures.py",
                     "tools/gait_eval.py", "tools/geometry_study.py", "tools/join_cost.py", "tools/results.py",
                     "tools/shapes.py", "tools/soak.py", "tools/sweep.py", "tools/uneven_study.py"]
    for t in tools:
        assert (REPO / t).is_file(), f"{t} is missing"


def _command(argv: list[str]) -> list[str]:
    if argv[0].endswith(".py"):
        return [sys.executable, str(REPO / argv[0]), *argv[1:]]
    return [sys.executable, "-m", f"rb_bullet.{argv[0]}", *argv[1:]]


def _tree(root: Path) -> dict:
    return {str(p.relative_to(root)): (p.is_dir(), p.stat().st_size if p.is_file() else 0)
            for p in root.rglob("*")}


@pytest.mark.parametrize("argv, fragment", ROWS, ids=[" ".join(a) for a, _ in ROWS])
def test_bad_input(tmp_path, argv, fragment):
    for name, text in FILES.items():
        (tmp_path / name).parent.mkdir(exist_ok=True)
        (tmp_path / name).write_bytes(text if isinstance(text, bytes) else text.encode())
    before = _tree(tmp_path)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]))
    p = subprocess.run(_command(argv), cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120)
    assert "Traceback" not in p.stderr + p.stdout, p.stderr
    assert p.returncode == 2, (p.returncode, p.stderr)
    lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, p.stderr
    assert fragment in lines[0], lines[0]
    assert _tree(tmp_path) == before, "bad input created or changed files"
