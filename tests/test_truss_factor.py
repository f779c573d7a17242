"""The truss kept factored across joins (``core.truss_factor``) gives the direct solve's answers.

A structure grows a robot at a time, each solve given the last result as its
guess (as ``core.join`` does), with the factored path on at every size. Every
answer must be within 1e-9 (relative to its largest displacement) of a
direct solve of the same structure from scratch, through plain joins, a join
that grounds a floating robot, a broken bond and a fall (a robot gone); the
factor must be updated, not refactorized, on plain joins, and refactorized
at the three events and when the update block passes ``UPDATE_MAX``. A
structure whose predicted fill passes ``FILL_MAX`` stays on conjugate
gradients (the same check against the direct solve), its CG reuse handed
on, and is predicted again every ``RECHECK_SOLVES`` solves.
"""

import numpy as np
import pytest
from scipy import sparse
from scipy.linalg import solve_triangular
from test_truss_reuse import PILE, site, structure

from rb_bullet.core import truss_factor, truss_solver
from rb_bullet.core.structure import Structure
from rb_bullet.core.truss import solve

RTOL = 1e-9


@pytest.fixture(autouse=True)
def factored_everywhere(monkeypatch):
    monkeypatch.setattr(truss_solver, "DIRECT_BELOW", 0)
    monkeypatch.setattr(truss_factor, "FACTOR_FROM", 0)


def without_bond(s: Structure, index: int) -> Structure:
    """``s`` with its bond ``index`` broken (the others as they were, in order)."""
    out = Structure()
    for c, sp in zip(s.centers, s.spheres):
        out.add_robot(c, sp)
    for i, b in enumerate(s.bonds):
        if i != index:
            out.add_bond(b.a, b.b, b.point)
    return out


def assert_direct(r, s: Structure) -> None:
    """``r`` is within RTOL of a direct solve of ``s``: displacements, forces and sensed forces."""
    d = solve(s, method="direct")
    assert r.floating == d.floating
    u, ud = r.node_displacements, d.node_displacements
    assert np.abs(u - ud).max() <= RTOL * np.abs(ud).max()
    weight = 3.0 * (len(d.sensed_force) - len(d.floating))
    for name in ("sensed_force", "arm_axial", "bond_force", "bond_moment"):
        assert np.abs(getattr(r, name) - getattr(d, name)).max() <= RTOL * weight, name


def test_plain_joins_update_the_factor_and_match_the_direct_solve(monkeypatch):
    monkeypatch.setattr(truss_factor, "UPDATE_MAX", 10 ** 6)
    monkeypatch.setattr(truss_factor, "REFACTOR_WORK", np.inf)
    prev = solve(structure(PILE[:3]), guess=solve(structure(PILE[:2])))
    assert isinstance(prev.reuse, truss_factor.Factored) and prev.reuse.solves == 1 and prev.iterations is None
    for m in range(4, len(PILE) + 1):
        s = structure(PILE[:m])
        r = solve(s, guess=prev)
        assert r.reuse.lu is prev.reuse.lu, "the same factorization, updated"
        assert r.reuse.solves == prev.reuse.solves + 1
        assert len(r.reuse.s_tets) >= len(prev.reuse.s_tets) > 0 or m == 4
        assert_direct(r, s)
        prev = r
    assert prev.reuse.solves == len(PILE) - 2


def test_a_large_update_block_is_refactorized(monkeypatch):
    monkeypatch.setattr(truss_factor, "UPDATE_MAX", 150)            # about two joins of 48 + 12 unknowns
    monkeypatch.setattr(truss_factor, "REFACTOR_WORK", np.inf)
    prev = solve(structure(PILE[:4]), guess=solve(structure(PILE[:3])))
    sizes = []
    for m in range(5, len(PILE) + 1):
        s = structure(PILE[:m])
        r = solve(s, guess=prev)
        assert 12 * len(r.reuse.s_tets) + 12 * (4 * m - len(r.reuse.tets)) <= 150   # s + m within the bound
        sizes.append(r.reuse.solves)
        assert_direct(r, s)
        prev = r
    assert 1 in sizes[1:] and max(sizes) >= 2                       # refactorized on the way, updated between


def test_updates_past_the_work_of_a_factorization_refactorize(monkeypatch):
    monkeypatch.setattr(truss_factor, "REFACTOR_WORK", 0.0)         # any update costs more than a factorization
    prev = solve(structure(PILE[:4]), guess=solve(structure(PILE[:3])))
    for m in range(5, len(PILE) + 1):
        r = solve(structure(PILE[:m]), guess=prev)
        assert r.reuse.solves == 1 and r.reuse.lu is not prev.reuse.lu
        assert_direct(r, structure(PILE[:m]))
        prev = r
    monkeypatch.setattr(truss_factor, "REFACTOR_WORK", 1e-3)
    r = solve(structure(PILE), guess=solve(structure(PILE[:-1]), guess=prev))
    assert r.reuse.factor_work > 0 and r.reuse.work <= 1e-3 * r.reuse.factor_work


def test_grounding_a_broken_bond_and_a_fall_refactorize_and_match(monkeypatch):
    monkeypatch.setattr(truss_factor, "UPDATE_MAX", 10 ** 6)
    monkeypatch.setattr(truss_factor, "REFACTOR_WORK", np.inf)
    floating = site(3, -2, 1, True)                                 # up in the air beside the pile
    bridge = site(3, -2, 0, True)                                   # ... until a robot below it touches the ground
    placements = PILE[:-1] + [floating, PILE[-1], bridge]
    f = len(PILE) - 1
    prev = solve(structure(placements[:f]), guess=solve(structure(placements[:f - 1])))
    steps = []
    for m in range(f + 1, len(placements) + 1):                     # the floating robot joins, then the bridge
        s = structure(placements[:m])
        prev = solve(s, guess=prev)
        steps.append((prev.floating, prev.reuse.solves))
        assert_direct(prev, s)
    assert steps[0][0] == (f,) and steps[-1][0] == ()
    assert [n for _, n in steps] == [2, 3, 4]       # the robot grounded comes after the factor's: an update
    prev = solve(structure(placements[:f + 2]), guess=solve(structure(placements[:f + 1])))
    assert prev.reuse.solves == 1 and prev.floating == (f,)         # a factor with robot f + 1 in it
    prev = solve(structure(placements), guess=prev)
    assert prev.reuse.solves == 1                                    # grounded: the free set changed
    assert_direct(prev, structure(placements))
    full = structure(placements)
    broken = next(without_bond(full, i) for i, b in enumerate(full.bonds)
                  if b.b is not None and without_bond(full, i).connected_to_env().all())
    r = solve(broken, guess=prev)
    assert r.reuse.solves == 1                                       # a block among the old ones changed
    assert_direct(r, broken)
    fallen = structure(placements[:3] + placements[4:])             # robot 3 fell: the numbering moved
    r2 = solve(fallen, guess=r)
    assert r2.reuse.solves == 1
    assert_direct(r2, fallen)
    again = structure(placements[:3] + placements[4:] + [site(-1, 1, 1, True)])   # and the pile grows on
    r3 = solve(again, guess=r2)
    assert r3.reuse.lu is r2.reuse.lu and r3.reuse.solves == 2
    assert_direct(r3, again)


def test_a_failed_backward_error_check_refactorizes(monkeypatch):
    monkeypatch.setattr(truss_factor, "UPDATE_MAX", 10 ** 6)
    monkeypatch.setattr(truss_factor, "REFACTOR_WORK", np.inf)
    prev = solve(structure(PILE[:-1]), guess=solve(structure(PILE[:-2])))
    real = truss_factor.Factored.updated

    def spoiled(self, *a):
        u, state = real(self, *a)
        return u * (1 + 1e-6), state                                 # an answer off by 1e-6
    monkeypatch.setattr(truss_factor.Factored, "updated", spoiled)
    r = solve(structure(PILE), guess=prev)
    assert r.reuse.solves == 1 and r.reuse.lu is not prev.reuse.lu
    assert_direct(r, structure(PILE))


def test_a_singular_update_block_refactorizes(monkeypatch):
    monkeypatch.setattr(truss_factor, "REFACTOR_WORK", np.inf)
    prev = solve(structure(PILE[:-1]), guess=solve(structure(PILE[:-2])))

    def singular(self, *a):
        raise RuntimeError("Factor is exactly singular")            # as SuperLU says it of C
    monkeypatch.setattr(truss_factor.Factored, "updated", singular)
    r = solve(structure(PILE), guess=prev)
    assert r.reuse.solves == 1 and r.reuse.lu is not prev.reuse.lu
    assert_direct(r, structure(PILE))


def test_below_factor_from_the_solve_is_as_before(monkeypatch):
    monkeypatch.setattr(truss_factor, "FACTOR_FROM", 4 * len(PILE) + 1)
    prev = solve(structure(PILE[:-1]), guess=solve(structure(PILE[:-2])))
    r = solve(structure(PILE), guess=prev)
    assert not isinstance(r.reuse, truss_factor.Factored) and r.iterations is not None


def test_the_sparse_forward_solve_matches_a_dense_triangular_solve():
    rng = np.random.default_rng(3)
    n = 40
    low = np.tril(rng.normal(size=(n, n)) * (rng.random((n, n)) < 0.1), -1) + np.eye(n)
    csc = sparse.csc_matrix(low)
    starts = np.array([5, 17, 30], dtype=np.int64)
    mark, pos = np.zeros(n, dtype=np.bool_), np.empty(n, dtype=np.int64)
    for kernel in (truss_factor._forward_reach, truss_factor._kernel()):
        rows, x = kernel(csc.indptr, csc.indices, csc.data, starts, mark, pos)
        full = solve_triangular(low, np.eye(n)[:, starts], lower=True, unit_diagonal=True)
        assert np.all(np.diff(rows) > 0) and not mark.any()
        assert set(np.flatnonzero(np.abs(full).sum(axis=1))) <= set(rows.tolist())
        np.testing.assert_allclose(x, full[rows], rtol=1e-12, atol=1e-12)
        assert np.abs(np.delete(full, rows, axis=0)).max(initial=0.0) == 0.0


def test_without_the_compiled_kernel_the_columns_come_from_full_solves(monkeypatch):
    monkeypatch.setattr(truss_factor, "_KERNEL", [None])
    monkeypatch.setattr(truss_factor, "REFACTOR_WORK", np.inf)
    prev = solve(structure(PILE[:3]), guess=solve(structure(PILE[:2])))
    for m in range(4, len(PILE) + 1):
        r = solve(structure(PILE[:m]), guess=prev)
        assert r.reuse.lu is prev.reuse.lu
        assert_direct(r, structure(PILE[:m]))
        prev = r


def test_the_predicted_fill_of_a_chain_and_of_a_clique_by_hand():
    # a chain of 10 tetrahedra: minimum degree leaves no fill, L has the 9 blocks of the chain
    # and 10 diagonal blocks (12 x 12 lower triangles, 78 nonzeros each): (144 * 9 + 78 * 10) / 120
    chain = np.arange(9)
    assert truss_factor.predicted_fill(10, chain, chain + 1) == pytest.approx(17.3)
    # 6 tetrahedra all bonded to each other: L is full, 15 blocks below the diagonal
    i, j = np.triu_indices(6, 1)
    assert truss_factor.predicted_fill(6, i, j) == pytest.approx((144 * 15 + 78 * 6) / 72)
    assert truss_factor.predicted_fill(0, [], []) == 0.0


def test_the_predicted_fill_is_near_the_factors_own():
    s = structure(PILE)
    r = solve(s, guess=solve(structure(PILE[:-1])))
    lu = r.reuse.lu                                  # a fresh factor of the whole pile
    fill = lu.L.nnz / lu.shape[0]
    k_blocks = r.reuse.keys                          # the pile's blocks between tetrahedra, as keys
    rows, cols = k_blocks // truss_factor._KEY, k_blocks % truss_factor._KEY
    assert abs(truss_factor.predicted_fill(len(r.reuse.tets), rows, cols) - fill) <= 0.1 * fill


def test_a_structure_past_fill_max_stays_on_cg_and_is_checked_again(monkeypatch):
    from rb_bullet.core import truss_solver as ts
    monkeypatch.setattr(ts, "REUSE_FROM", 0)                        # CG keeps its own reuse at every size
    monkeypatch.setattr(truss_factor, "FILL_MAX", 0.0)              # every structure too dense to factor
    monkeypatch.setattr(truss_factor, "RECHECK_SOLVES", 3)
    predicted = []
    real = truss_factor.predicted_fill
    monkeypatch.setattr(truss_factor, "predicted_fill", lambda *a: predicted.append(len(a[1])) or real(*a))
    prev = solve(structure(PILE[:4]), guess=solve(structure(PILE[:3])))
    calls, solves = [len(predicted)], [prev.reuse.solves]
    for m in range(5, 11):
        s = structure(PILE[:m])
        r = solve(s, guess=prev)
        assert isinstance(r.reuse, truss_factor.OnCG) and r.iterations is not None    # conjugate gradients
        assert isinstance(r.reuse.cg, ts.Reuse) and r.reuse.fill > 0
        if r.reuse.solves > 1:
            assert r.reuse.cg.solves == prev.reuse.cg.solves + 1, "CG's preconditioner handed on"
        assert_direct(r, s)
        calls.append(len(predicted))
        solves.append(r.reuse.solves)
        prev = r
    assert solves == [1, 2, 3, 1, 2, 3, 1]                          # predicted again every RECHECK_SOLVES solves
    assert calls == [1, 1, 1, 2, 2, 2, 3]
    monkeypatch.setattr(truss_factor, "FILL_MAX", np.inf)           # sparse enough now: factored at the recheck
    for m in range(11, len(PILE) + 1):
        s = structure(PILE[:m])
        r = solve(s, guess=prev)
        assert_direct(r, s)
        prev = r
    assert isinstance(prev.reuse, truss_factor.Factored) and prev.iterations is None


def test_below_fill_max_the_factor_is_kept():
    prev = solve(structure(PILE[:-1]), guess=solve(structure(PILE[:-2])))
    assert isinstance(prev.reuse, truss_factor.Factored)


def test_on_cg_through_a_grounding_a_broken_bond_and_a_fall(monkeypatch):
    monkeypatch.setattr(truss_factor, "FILL_MAX", 0.0)              # every structure on CG
    floating = site(3, -2, 1, True)
    bridge = site(3, -2, 0, True)
    placements = PILE[:-1] + [floating, PILE[-1], bridge]
    f = len(PILE) - 1
    prev = solve(structure(placements[:f]), guess=solve(structure(placements[:f - 1])))
    for m in range(f + 1, len(placements) + 1):                     # a floating robot, then it is grounded
        s = structure(placements[:m])
        prev = solve(s, guess=prev)
        assert isinstance(prev.reuse, truss_factor.OnCG) and prev.iterations is not None
        assert_direct(prev, s)
    assert prev.floating == ()
    full = structure(placements)
    broken = next(without_bond(full, i) for i, b in enumerate(full.bonds)
                  if b.b is not None and without_bond(full, i).connected_to_env().all())
    r = solve(broken, guess=prev)
    assert isinstance(r.reuse, truss_factor.OnCG) and r.reuse.solves == prev.reuse.solves + 1
    assert_direct(r, broken)
    fallen = structure(placements[:3] + placements[4:])             # robot 3 fell: the numbering moved
    r2 = solve(fallen, guess=r)
    assert isinstance(r2.reuse, truss_factor.OnCG) and r2.iterations is not None
    assert_direct(r2, fallen)
