"""The studies in the package (experiments/*_study.py): their scenarios made in Python, stored runs rerun."""
from pathlib import Path

import pytest

from rb_bullet.experiments import archive, geometry_study

REPO = Path(__file__).resolve().parent.parent


def test_geometry_case_is_a_scenario_made_in_python(tmp_path):
    """A case's scenario: the mesh written once, the goal over the ground, the records' readings."""
    sc = geometry_study.write_case(tmp_path, "tower-slope", 6, 15)
    assert (tmp_path / "tower-slope.obj").is_file() and sc.environment.kind == "mesh"
    # the slope rises at 15 degrees from x = 4: at the goal's x = 15 the ground is 11 tan 15 up; the goal 30 above
    assert sc.goal == pytest.approx((15.0, 0.0, 11 * 0.267949192 + 30.0), abs=1e-6)
    assert (sc.robots, sc.seed, sc.structure) == (15, 6, "tower")
    assert sc.model.moment_unit == "radius" and sc.model.reversal == "progress"   # the record base
    assert geometry_study.write_case(tmp_path, "chain-ledge", 0, 5).environment.kind == "ledge"


def test_geometry_study_reruns_a_stored_record(tmp_path):
    """A stored run on the slope mesh comes back: the same spheres, reasons and height (stress to 1e-9)."""
    stored = next(r for r in archive.read(REPO / "docs" / "records" / "geometry.jsonl.gz")
                  if r["run_id"] == "tower-slope-s6")
    got = geometry_study.one_run("tower-slope", 6, stored["robots"], tmp_path)
    assert got["peak_stress"] == pytest.approx(stored["peak_stress"], rel=1e-9)
    skip = ("cpu_s", "peak_stress")
    assert {k: v for k, v in got.items() if k not in skip} == {k: v for k, v in stored.items() if k not in skip}
