"""ReactiveBuild end to end: the tower grows, F controls stress, recruitment acts, J matters."""
import numpy as np
import pytest

from rb_bullet.core import config, recruitment, truss
from rb_bullet.core.layout import layout
from rb_bullet.sim import build


def _tower(robots=30, seed=0, **kw):
    return build.run(config.get("tower").with_overrides(robots=robots, seed=seed, **kw))


@pytest.fixture(scope="module")
def tower30():
    return _tower()


def test_every_robot_joins_and_the_tower_grows(tower30):
    res = tower30
    assert res.structure.n_robots == 30 == len(res.rows)
    h = [r["height"] for r in res.rows]
    assert h[-1] > h[4] > 1.0
    assert all(b >= a - 1e-9 for a, b in zip(h, h[1:])), "a tower never gets lower as robots join"
    assert res.structure.connected_to_env().all()


def test_recruitment_happens_and_matches_the_fem(tower30):
    res = tower30
    reasons = [r["stop_reason"] for r in res.rows]
    assert "recruited" in reasons and "reversal" in reasons
    sc = res.scenario
    fem = truss.solve(res.structure)
    rv = recruitment.recruit_value(fem.sensed_force, sc.params.F, sc.params.B, sc.params.J)
    zones = recruitment.propagate(np.atleast_1d(rv), [(b.a, b.b) for b in res.structure.robot_bonds()])
    assert np.array_equal(zones, res.zones)
    assert np.allclose(fem.sensed_force, res.fem.sensed_force)


def test_threshold_force_controls_stress_and_height():
    lo, hi = _tower(40, F=2.5), _tower(40, F=25.0)
    assert hi.summary()["peak_stress"] > lo.summary()["peak_stress"]
    assert hi.metric() > lo.metric()


def test_jurisdiction_changes_the_tower():
    a, b = _tower(25, J=1), _tower(25, J=5)
    ra = [(r["stop_reason"], r["height"]) for r in a.rows]
    rb = [(r["stop_reason"], r["height"]) for r in b.rows]
    assert ra != rb


def test_same_seed_same_build_different_seed_differs():
    a, b, c = _tower(8, seed=4), _tower(8, seed=4), _tower(8, seed=5)

    def strip(s):
        return {k: v for k, v in s.items() if k != "wall_s"}

    assert strip(a.summary()) == strip(b.summary())
    assert [r["height"] for r in a.rows] == [r["height"] for r in b.rows]
    assert strip(a.summary()) != strip(c.summary())


def test_bridge_crossing_is_on_the_far_top():
    res = build.run(config.get("bridge").with_overrides(gap=6.0, robots=20, seed=0))
    s = res.summary()
    assert s["crossed"] and s["robots_to_cross"] == s["robots"] <= 20
    assert res.rows[-1]["stop_reason"] == "crossed"


def test_layout_rejects_a_goal_inside_the_ledge():
    from rb_bullet.core.config import ScenarioError
    sc = config.get("cantilever")
    import dataclasses
    with pytest.raises(ScenarioError, match="inside the environment"):
        layout(dataclasses.replace(sc, goal=(-5.0, 0.0, -1.0)))
