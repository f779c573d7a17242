"""Every loop of a run has a budget, and a run that spends one ends cleanly.

robots per run: ``Scenario.robots``; flips per robot: ``GaitParams.max_flips``
(the stop reason ``budget``); sim steps per flip: ``ExecParams.step_budget``.
"""
from __future__ import annotations

import dataclasses

import pytest

from rb_bullet.core.config import GaitParams, get
from rb_bullet.experiments import worlds
from rb_bullet.sim import build
from rb_bullet.sim.climber import STOP_REASONS, Climber, ExecParams
from rb_bullet.sim.world import World


def test_tiny_flip_budget_ends_with_budget():
    sc = dataclasses.replace(get("tower"), robots=3)
    res = build.run(sc, gait=GaitParams(policy="lookahead", max_flips=1))
    s = res.summary()
    assert s["robots"] == len(res.rows) == res.structure.n_robots == 3
    assert sum(s["stop_reasons"].values()) == 3
    assert all(row["flips"] <= 1 for row in res.rows)
    assert s["stop_reasons"].get("budget", 0) >= 1
    assert {row["stop_reason"] for row in res.rows} <= set(STOP_REASONS)
    assert not s["interrupted"]


def test_robots_per_run_is_the_scenarios():
    sc = dataclasses.replace(get("tower"), robots=2)
    res = build.run(sc, gait=GaitParams(policy="lookahead", max_flips=2))
    assert len(res.rows) == 2 and [r["n"] for r in res.rows] == [1, 2]


def _one_flip(exe: ExecParams):
    gw = worlds.make("floor", 0)
    w = World(gw.env)
    try:
        c = Climber(w, gw.start, gw.goal, GaitParams(policy="lookahead"), exe)
        flip, reason = c.next_flip()
        assert flip is not None, reason
        try:
            c.execute(flip)
        except RuntimeError:  # a rushed flip may miss its landing; the budget still holds
            pass
        return c.sim_steps, w.sim_steps
    finally:
        w.close()


def test_a_flip_takes_its_natural_length_within_the_default_budget():
    steps, world_steps = _one_flip(ExecParams())
    assert 8 < steps <= ExecParams().step_budget and world_steps == steps


@pytest.mark.parametrize("budget", [10, 20, 30])
def test_a_flip_never_exceeds_step_budget(budget):
    natural, _ = _one_flip(ExecParams())
    assert natural > budget, "the flip must be longer than the budget for this test to mean anything"
    steps, world_steps = _one_flip(ExecParams(step_budget=budget))
    assert steps <= budget and world_steps == steps


def test_step_budget_and_settle_steps_are_validated():
    with pytest.raises(ValueError, match="step_budget must be an integer >= 10"):
        ExecParams(step_budget=5)
    with pytest.raises(ValueError, match="settle_steps must be an integer in"):
        ExecParams(step_budget=20, settle_steps=20)
    with pytest.raises(ValueError, match="settle_steps must be an integer in"):
        ExecParams(settle_steps=-1)


def test_step_budget_bounds_every_robot_of_a_build():
    sc = dataclasses.replace(get("tower"), robots=2)
    exe = ExecParams(step_budget=30)
    res = build.run(sc, gait=GaitParams(policy="lookahead", max_flips=3), exe=exe)
    for row in res.rows:
        # a flip that missed its landing ("stuck") spent its steps without joining the trace
        flips = row["flips"] + (row["stop_reason"] == "stuck")
        assert row["sim_steps"] <= flips * exe.step_budget
        assert row["flips"] <= 3
