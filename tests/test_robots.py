"""The robot interface (core.robots): robots registered by name, chosen by [robot] kind or --robot, one path."""
import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import pytest

from rb_bullet.core import config, cube, robot
from rb_bullet.core.registry import ROBOTS
from rb_bullet.core.robots import RobotKind

REPO = Path(__file__).resolve().parent.parent


def test_bundled_robots_and_their_interface():
    assert list(ROBOTS.bundled) == ["fireant3d", "cube"]
    ant, box = ROBOTS.get("fireant3d"), ROBOTS.get("cube")
    assert isinstance(ant, RobotKind) and isinstance(box, RobotKind)
    assert (ant.n_zones, box.n_zones) == (3, 6)
    assert ant.mass == pytest.approx(3 * robot.SPHERE_MASS + robot.CENTER_MASS) == box.mass == cube.MASS
    assert ant.urdf_path().name == "fireant3d.urdf" and box.urdf_path().name == "cube.urdf"
    assert ant.urdf_path().is_file() and box.urdf_path().is_file()
    from rb_bullet.sim import cube_build, loop

    assert ant.builder() is loop.run and box.builder() is cube_build.build   # FireAnt3D's build is the one loop
    assert "view" in ant.media and "view" not in box.media


def test_scenario_robot_from_file_and_overrides(tmp_path):
    assert config.get("tower").robot == "fireant3d"
    assert config.get("tower").with_overrides(robot="cube").robot == "cube"
    f = tmp_path / "c.toml"
    f.write_text('[scenario]\nstructure = "tower"\n[robot]\nkind = "cube"\n')
    assert config.load(f).robot == "cube"
    f.write_text('[scenario]\nstructure = "tower"\n[robot]\nkind = "moon"\n')
    with pytest.raises(config.ScenarioError, match="robot.kind must be one of fireant3d, cube"):
        config.load(f)


def test_a_robot_registered_from_python_is_run_through_the_same_path():
    """A user's robot kind: valid in a scenario, and sim.build.run calls its build, as it calls FireAnt3D's."""
    from rb_bullet.sim import build

    calls = []

    def my_build(sc, *args, **hooks):
        calls.append((sc.robot, sc.robots, sorted(k for k, v in hooks.items() if v not in (None, False))))
        return "built"

    kind = dataclasses.replace(ROBOTS.get("cube"), name="toy", build=my_build, check=None)
    ROBOTS.register("toy", kind)
    try:
        sc = config.get("tower").with_overrides(robot="toy", robots=4)
        assert build.run(sc, progress=print) == "built"
        assert calls == [("toy", 4, ["progress"])]
    finally:
        ROBOTS._items.pop("toy")
        ROBOTS._names.remove("toy")
    with pytest.raises(config.ScenarioError, match="robot.kind"):
        config.get("tower").with_overrides(robot="toy")


def test_cube_run_from_python_writes_its_files(tmp_path):
    from rb_bullet import api

    res = api.run("tower", robot="cube", robots=6, out=tmp_path / "t")
    assert sorted(p.name for p in (tmp_path / "t").iterdir()) == ["growth.csv", "pivots.json", "structure.json",
                                                                   "summary.json"]
    s = json.loads((tmp_path / "t" / "summary.json").read_text())
    assert s["robot"] == "cube" and s == json.loads(json.dumps(res.summary()))
    assert len((tmp_path / "t" / "growth.csv").read_text().splitlines()) == 1 + 6
    # the same seed, the same run
    assert api.run("tower", robot="cube", robots=6).structure() == res.structure()


def _scenario(*args, cwd):
    return subprocess.run([sys.executable, "-m", "rb_bullet.scenario", *args], cwd=cwd, capture_output=True,
                          text=True, timeout=300)


def test_command_runs_a_cube_bridge_and_refuses_what_it_cannot_make(tmp_path):
    p = _scenario("bridge", "--gap", "20", "--robot", "cube", "--out", "b", "--snapshot", "b.png", cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    s = json.loads((tmp_path / "b" / "summary.json").read_text())
    # a module covers one pitch of 2.4 a step: the gap of 20 takes more than 20 / 2.4 cells' worth of travel
    assert s["crossed"] is True and s["robots_to_cross"] >= 3 and "crossed: True" in p.stdout
    assert (tmp_path / "b.png").stat().st_size > 1000
    for bad, msg in ((["--view"], "--view is not made for the cube robot"),
                     (["--bond-strength", "10"], "bonds do not break"),
                     (["--active", "2"], "one module at a time")):
        p = _scenario("tower", "--robot", "cube", "--out", "x", *bad, cwd=tmp_path)
        assert p.returncode == 2 and msg in p.stderr and p.stderr.count("\n") == 1, p.stderr
        assert not (tmp_path / "x").exists()
