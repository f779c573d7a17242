"""The truss preconditioner reused across joins gives the answers of a fresh solve.

A structure grows a robot at a time, each solve given the last result as its
guess (as ``core.join`` does): the grown preconditioner must be used (no
fresh one built) and every answer must equal a solve from scratch and the
direct solve, after plain joins, after a join that makes a new ground
contact, after one that grounds a floating robot (the grounded tetrahedra
are then no longer the old ones followed by new ones: a fresh one is
built), and after a fallback to the direct solve.
"""

import numpy as np
import pytest
from test_truss import assert_same_result, flat_spheres

from rb_bullet.core import truss_solver
from rb_bullet.core.robot import ARM
from rb_bullet.core.structure import Structure, bond_touching
from rb_bullet.core.truss import solve

D = 2.0 + 2.0 * ARM                         # center spacing of touching flat robots
A1, A2 = D * np.array([1.5, np.sqrt(3) / 2]), D * np.array([0.0, np.sqrt(3)])


def site(i: int, j: int, layer: int, turned: bool = False) -> tuple:
    """(center, spheres) of a flat robot on the honeycomb site (i, j), ``turned`` the other sublattice."""
    xy = i * A1 + j * A2 + (np.array([D, 0.0]) if turned else 0.0)
    c = np.array([*xy, 1.0 + 2.0 * layer])
    return c, flat_spheres(c, np.pi / 3 if turned else 0.0)


def structure(placements) -> Structure:
    s = Structure()
    for c, sp in placements:
        s.add_robot(c, sp)
    bond_touching(s, ground_z=0.0)
    return s


#: a small pile: a ground ring, a second layer on it, a third on that
PILE = ([site(i, j, 0, t) for i, j, t in [(0, 0, 0), (0, 0, 1), (0, 1, 0), (1, 0, 0), (-1, 0, 1), (0, -1, 1),
                                          (1, -1, 0), (-1, 1, 1)]]
        + [site(i, j, 1, t) for i, j, t in [(0, 0, 0), (0, 0, 1), (0, 1, 0), (1, 0, 0), (-1, 0, 1)]]
        + [site(i, j, 2, t) for i, j, t in [(0, 0, 0), (0, 0, 1), (0, 1, 0)]])


@pytest.fixture(autouse=True)
def builds(monkeypatch):
    """CG and reuse at every size; counts of fresh preconditioners built and of grown ones."""
    monkeypatch.setattr(truss_solver, "DIRECT_BELOW", 0)
    monkeypatch.setattr(truss_solver, "REUSE_FROM", 0)
    count = {"fresh": 0, "grown": 0}
    real_init, real_grown = truss_solver._TwoLevel.__init__, truss_solver._TwoLevel.grown

    def init(self, *a, **k):
        count["fresh"] += 1
        real_init(self, *a, **k)

    def grown(self, *a, **k):
        count["grown"] += 1
        return real_grown(self, *a, **k)
    monkeypatch.setattr(truss_solver._TwoLevel, "__init__", init)
    monkeypatch.setattr(truss_solver._TwoLevel, "grown", grown)
    return count


def grow(placements, start: int, builds):
    """Solve the structures of the first ``start`` .. all ``placements``, each from the last result.

    The first from the solve of one robot fewer (not counted in ``builds``).
    """
    prev = solve(structure(placements[:start - 1]))
    assert prev.reuse is None                               # not warm-started: nothing to reuse
    builds.update(fresh=0, grown=0)
    results = []
    for m in range(start, len(placements) + 1):
        prev = solve(structure(placements[:m]), guess=prev)
        results.append(prev)
    return results


def check_against_fresh(placements, start: int, results) -> None:
    for m, r in zip(range(start, len(placements) + 1), results):
        s = structure(placements[:m])
        assert_same_result(r, solve(s, method="direct"))
        assert_same_result(r, solve(s))


def test_below_reuse_from_or_without_a_guess_nothing_is_reused(builds, monkeypatch):
    prev = solve(structure(PILE[:-1]))
    assert prev.reuse is None
    monkeypatch.setattr(truss_solver, "REUSE_FROM", 4 * len(PILE) + 1)
    r = solve(structure(PILE), guess=solve(structure(PILE[:-1]), guess=prev))
    assert r.reuse is None and builds == {"fresh": 3, "grown": 0}


def test_joins_reuse_the_preconditioner_and_give_the_fresh_answers(builds, monkeypatch):
    monkeypatch.setattr(truss_solver, "REUSE_EXCESS_PER_ROOT_FILL", 1e9)     # no rebuild for extra iterations
    results = grow(PILE, 4, builds)
    assert builds == {"fresh": 1, "grown": len(PILE) - 4}       # one built, then grown at every join
    assert [r.reuse.solves for r in results] == list(range(1, len(PILE) - 2))
    assert all(r.iterations is not None for r in results)
    check_against_fresh(PILE, 4, results)


def test_a_join_with_a_new_ground_contact_reuses_it(builds):
    placements = PILE + [site(2, -1, 0, True), site(2, 0, 0, True)]    # on the ground beside the pile
    results = grow(placements, len(PILE), builds)
    s = structure(placements)
    env = [b for b in s.bonds if b.b is None and b.a[0] >= len(PILE)]
    assert env, "the new robots touch the ground"
    assert builds == {"fresh": 1, "grown": 2}
    check_against_fresh(placements, len(PILE), results)


def test_grounding_a_floating_robot_builds_a_fresh_one(builds):
    floating = site(3, -2, 1, True)                        # up in the air beside the pile
    bridge = [site(3, -2, 0, True)]                        # ... until a robot below it touches the ground
    placements = PILE[:-1] + [floating, PILE[-1]] + bridge
    results = grow(placements, len(PILE) - 1, builds)
    f = len(PILE) - 1
    assert [r.floating for r in results] == [(), (f,), (f,), ()]
    assert builds == {"fresh": 2, "grown": 2}              # the grounded robots changed order: a fresh one
    assert [r.reuse.solves for r in results] == [1, 2, 3, 1]
    check_against_fresh(placements, len(PILE) - 1, results)


def test_after_a_fallback_to_the_direct_solve_the_next_solve_starts_afresh(builds, monkeypatch):
    first = solve(structure(PILE[:-2]), guess=solve(structure(PILE[:-3])))
    with monkeypatch.context() as m:
        m.setattr(truss_solver, "CG_MAXITER", 1)               # CG cannot finish: the direct solve answers
        fell_back = solve(structure(PILE[:-1]), guess=first)
    assert fell_back.iterations is None and fell_back.reuse is None
    assert builds == {"fresh": 3, "grown": 1}               # the grown one failed, then a fresh one
    after = solve(structure(PILE), guess=fell_back)
    assert after.reuse.solves == 1 and builds["fresh"] == 4
    assert_same_result(fell_back, solve(structure(PILE[:-1]), method="direct"))
    assert_same_result(after, solve(structure(PILE), method="direct"))


def test_a_guess_from_another_structure_is_not_reused(builds):
    moved = [(c + [0.0, 0.0, 0.0], sp) for c, sp in PILE]
    moved[0] = site(5, 5, 0)                                # robot 0 elsewhere: the old preconditioner is not its
    prev = solve(structure(PILE), guess=solve(structure(PILE[:-1])))
    assert prev.reuse.solves == 1
    r = solve(structure(moved), guess=prev)
    assert builds == {"fresh": 3, "grown": 0} and r.reuse.solves == 1
    assert_same_result(r, solve(structure(moved), method="direct"))


def test_extra_iterations_add_up_until_a_rebuild_pays(builds):
    """A grown preconditioner counts the iterations beyond its first solve's; at its excess_limit it is rebuilt."""
    results = grow(PILE, 4, builds)
    assert all(r.reuse.excess_limit > 0 for r in results)
    for prev, r in zip(results, results[1:]):
        if prev.reuse.excess >= prev.reuse.excess_limit:
            assert r.reuse.solves == 1 and r.reuse.excess == 0             # rebuilt
        else:
            assert r.reuse.solves == prev.reuse.solves + 1
            first = prev.reuse.first_iterations
            assert r.reuse.excess == prev.reuse.excess + max(0, r.iterations - first)
    assert any(r.reuse.excess > 0 for r in results), "grown preconditioners need more iterations than fresh ones"
    last = results[-1]
    last.reuse.excess = last.reuse.excess_limit             # as if its solves had needed that many more
    fresh_before = builds["fresh"]
    again = solve(structure(PILE), guess=last)
    assert builds["fresh"] == fresh_before + 1 and again.reuse.solves == 1 and again.reuse.excess == 0
    assert_same_result(again, solve(structure(PILE), method="direct"))
    check_against_fresh(PILE, 4, results)
