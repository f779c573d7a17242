"""Recruitment (Algorithm 2): exact values on hand-made structures.

And the fast propagation against a literal implementation of Algorithm 2.
"""
import dataclasses
import math
import warnings

import numpy as np
import pytest

from rb_bullet.core.config import Params
from rb_bullet.core.recruitment import (
    is_recruited,
    propagate,
    recruit_value,
    recruiting_region,
)

N_SPHERES = 3


# ---------------------------------------------------------------- reference

def literal_algorithm2(recruit, bonds, start=None, gauss_seidel_rng=None, max_rounds=10_000):
    """Algorithm 2 as written, one zone at a time, until nothing changes.

    Rounds are synchronous (every zone reads the previous round's values)
    unless ``gauss_seidel_rng`` is given; then zones update in place in a
    random order each round. Returns (values (n, 3), rounds, region per round).
    """
    n = len(recruit)
    partners = {(i, s): [] for i in range(n) for s in range(N_SPHERES)}
    for a, b in bonds:
        partners[tuple(a)].append(tuple(b))
        partners[tuple(b)].append(tuple(a))
    if start is None:
        out = {z: 0 for z in partners}
    else:
        out = {(i, s): int(start[i][s]) for i in range(n) for s in range(N_SPHERES)}
    zones = list(partners)
    regions = [{z for z, v in out.items() if v >= 1}]
    for rounds in range(1, max_rounds + 1):
        read = out if gauss_seidel_rng is not None else dict(out)
        new = out if gauss_seidel_rng is not None else {}
        order = zones if gauss_seidel_rng is None else [zones[k] for k in gauss_seidel_rng.permutation(len(zones))]
        changed = False
        for robot, sphere in order:
            in_neighbor = max((read[p] for p in partners[(robot, sphere)]), default=-math.inf) - 1
            in_others = max(
                (read[p] for s2 in range(N_SPHERES) if s2 != sphere for p in partners[(robot, s2)]),
                default=-math.inf,
            ) - 2
            v = max(int(recruit[robot]), in_neighbor, in_others)
            if v != out[(robot, sphere)]:
                changed = True
            new[(robot, sphere)] = v
        out = new
        regions.append({z for z, v in out.items() if v >= 1})
        if not changed:
            values = np.array([[out[(i, s)] for s in range(N_SPHERES)] for i in range(n)], dtype=np.int64)
            return values.reshape(n, N_SPHERES), rounds, regions
    raise AssertionError("literal Algorithm 2 did not converge")


def random_structure(rng, n_max=12):
    n = int(rng.integers(1, n_max + 1))
    recruit = rng.integers(0, 6, size=n)
    recruit[rng.random(n) < 0.5] = 0
    bonds = []
    if n > 1:
        for _ in range(int(rng.integers(0, 2 * n + 1))):
            a, b = rng.choice(n, size=2, replace=False)
            bonds.append(((int(a), int(rng.integers(3))), (int(b), int(rng.integers(3)))))
    return recruit, bonds


# ---------------------------------------------------------------- recruit_value

def test_recruit_value_below_at_above_threshold():
    assert recruit_value(0.0) == 0
    assert recruit_value(9.99) == 0  # 3**(-0.001) < 1
    assert recruit_value(10.0) == 1  # exactly 1 at F: B**0
    assert recruit_value(15.0) == 1  # 3**0.5 = 1.73
    assert recruit_value(20.0) == 3  # 3**1, exact: no rounding down to 2
    assert recruit_value(24.0) == 4  # 3**1.4 = 4.66
    assert recruit_value(30.0, J=1000) == 9  # 3**2
    assert recruit_value(20.0, F=5.0, B=2.0, J=100) == 8  # 2**3


def test_recruit_value_is_vectorized_int_array():
    forces = np.array([[0.0, 10.0, 20.0], [24.0, 25.0, 100.0]])
    out = recruit_value(forces, F=10.0, B=3.0, J=5)
    assert out.dtype == np.int64
    assert out.shape == (2, 3)
    assert out.tolist() == [[0, 1, 3], [4, 5, 5]]
    assert isinstance(recruit_value(20.0), int)


def test_recruit_value_caps_at_J():
    assert recruit_value(25.0, J=5) == 5  # 3**1.5 = 5.196
    assert recruit_value(40.0, J=5) == 5  # 27 capped
    assert recruit_value(40.0, J=1000) == 27
    assert recruit_value(1000.0, J=1) == 1


def test_recruit_value_overflow_guard_no_warnings():
    with warnings.catch_warnings(), np.errstate(all="raise"):
        warnings.simplefilter("error")
        assert recruit_value(1e6) == 5
        assert recruit_value(1e6, J=1000) == 1000
        out = recruit_value(np.array([1e6, 1e308, np.inf, -1e308, -np.inf]), J=1000)
        assert out.tolist() == [1000, 1000, 1000, 0, 0]
        assert recruit_value(1e6, F=1e-300, B=1e300, J=2**53) == 2**53


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(F=0.0), "F .*> 0"),
        (dict(F=-1.0), "F .*> 0"),
        (dict(F=math.nan), "F .*finite"),
        (dict(F=math.inf), "F .*finite"),
        (dict(B=1.0), "B .*> 1.*never grows past 1"),
        (dict(B=0.5), "B .*> 1"),
        (dict(B=math.inf), "B .*finite"),
        (dict(J=0), "J .*integer"),
        (dict(J=2.5), "J .*integer"),
        (dict(J=True), "J .*integer"),
        (dict(J=math.inf), "J .*integer"),
    ],
)
def test_bad_params_raise(kwargs, match):
    with pytest.raises(ValueError, match=match):
        recruit_value(20.0, **kwargs)
    with pytest.raises(ValueError, match=match):
        Params(**kwargs)


def test_nan_force_raises():
    with pytest.raises(ValueError, match="NaN"):
        recruit_value(np.array([1.0, np.nan]))


def test_recruit_params_defaults_large_J_and_frozen():
    p = Params()
    assert (p.F, p.B, p.J) == (10.0, 3.0, 5)
    assert recruit_value(20.0, p.F, p.B, p.J) == 3
    big = Params(J=1000)
    assert recruit_value(1e6, big.F, big.B, big.J) == 1000
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.J = 7


# ---------------------------------------------------------------- propagate

def test_chain_exact_zone_values():
    # Robots 0..6 in a chain, sphere 0 of robot i bonded to sphere 1 of i+1.
    bonds = [((i, 0), (i + 1, 1)) for i in range(6)]
    recruit = np.zeros(7, dtype=int)
    recruit[3] = 3
    values = propagate(recruit, bonds)
    assert values.shape == (7, 3)
    assert values.tolist() == [
        [0, 0, 0],
        [0, 0, 0],  # (1, 0) <- (2, 1) = 1, one hop: 0
        [2, 1, 1],  # (2, 0) bonded to (3, 1): one hop; its other zones: two
        [3, 3, 3],  # the stressed robot sends 3 from every zone
        [1, 2, 1],  # (4, 1) bonded to (3, 0)
        [0, 0, 0],
        [0, 0, 0],
    ]


def test_long_chain_large_J_matches_hop_formula():
    n, k, r = 3000, 1500, 1000
    bonds = [((i, 0), (i + 1, 1)) for i in range(n - 1)]
    recruit = np.zeros(n, dtype=int)
    recruit[k] = r
    values = propagate(recruit, bonds)
    m = np.abs(np.arange(n) - k)  # robots away from the source
    # Toward higher ids a robot is entered at sphere 1, toward lower at sphere 0.
    entry = np.where(np.arange(n) > k, 1, 0)
    expected = np.maximum(r - 2 * m, 0)[:, None] * np.ones((1, 3), dtype=int)
    expected[np.arange(n), entry] = np.maximum(r - (2 * m - 1), 0)
    expected[k] = r
    np.testing.assert_array_equal(values, expected)
    assert values.max() == r and (values > 0).sum() == 3 * (2 * 499 + 1) + 2


def test_zero_recruit_gives_all_zeros():
    bonds = [((0, 0), (1, 1)), ((1, 2), (2, 0)), ((2, 1), (0, 2))]
    values = propagate(np.zeros(3, dtype=int), bonds)
    assert values.shape == (3, 3)
    assert not values.any()
    assert propagate(np.zeros(0, dtype=int), []).shape == (0, 3)


def test_no_bonds_each_robot_keeps_its_own_value():
    values = propagate(np.array([0, 2, 5]), [])
    assert values.tolist() == [[0, 0, 0], [2, 2, 2], [5, 5, 5]]


def test_several_bonds_on_one_zone_take_the_max():
    # Zone (0, 0) bonded to robots 1 (recruit 2) and 2 (recruit 4).
    bonds = [((0, 0), (1, 0)), ((0, 0), (2, 0))]
    values = propagate(np.array([0, 2, 4]), bonds)
    assert values.tolist() == [[3, 2, 2], [2, 2, 2], [4, 4, 4]]


def test_propagate_rejects_bad_input():
    with pytest.raises(ValueError, match="itself"):
        propagate(np.array([1, 0]), [((0, 0), (0, 1))])
    with pytest.raises(ValueError, match="outside"):
        propagate(np.array([1, 0]), [((0, 3), (1, 0))])
    with pytest.raises(ValueError, match="outside"):
        propagate(np.array([1, 0]), [((0, 0), (2, 0))])
    with pytest.raises(ValueError, match=">= 0"):
        propagate(np.array([-1, 0]), [])
    with pytest.raises(ValueError, match="integers"):
        propagate(np.array([0.5, 0.0]), [])
    with pytest.raises(ValueError, match="1-d"):
        propagate(np.zeros((2, 3), dtype=int), [])


@pytest.mark.parametrize("seed", range(5))
def test_matches_literal_algorithm2_on_random_graphs(seed):
    rng = np.random.default_rng(seed)
    for _ in range(60):
        recruit, bonds = random_structure(rng)
        fast = propagate(recruit, bonds)
        ref, rounds, _ = literal_algorithm2(recruit, bonds)
        np.testing.assert_array_equal(fast, ref)
        assert rounds <= recruit.max() + 2
        # Zones updated in place in any order reach the same fixed point.
        async_ref, _, _ = literal_algorithm2(recruit, bonds, gauss_seidel_rng=rng)
        np.testing.assert_array_equal(async_ref, ref)


@pytest.mark.parametrize("seed", range(3))
def test_fixed_point_is_unique_from_stale_values(seed):
    # Started from the values of higher, stale recruit values, literal
    # Algorithm 2 still ends at propagate() of the new ones (no self-sustaining loop).
    rng = np.random.default_rng(100 + seed)
    for _ in range(40):
        recruit, bonds = random_structure(rng)
        stale = propagate(recruit + rng.integers(0, 4, size=recruit.size), bonds)
        ref, _, _ = literal_algorithm2(recruit, bonds, start=stale)
        np.testing.assert_array_equal(propagate(recruit, bonds), ref)


# ---------------------------------------------------------------- Fig. 2 (d)-(h)

def test_fig2_recruit_join_and_shrink():
    params = Params()  # F=10, B=3, J=5
    # A small structure: robot 0 sits on robots 1 and 2, which sit on 3, 4, 5.
    bonds = [
        ((0, 0), (1, 1)),
        ((0, 1), (2, 0)),
        ((1, 0), (3, 1)),
        ((2, 2), (4, 0)),
        ((3, 0), (5, 1)),
    ]
    # (d) robot 0 senses a rise in stress; (e) its recruit value is 3.
    forces_before = np.array([20.0, 5.0, 8.0, 3.0, 2.0, 1.0])
    recruit = recruit_value(forces_before, params.F, params.B, params.J)
    assert recruit.tolist() == [3, 0, 0, 0, 0, 0]
    values = propagate(recruit, bonds)
    assert values.tolist() == [
        [3, 3, 3],
        [1, 2, 1],
        [2, 1, 1],
        [0, 0, 0],  # (3, 1) <- (1, 0) = 1: one hop, 0
        [0, 0, 0],
        [0, 0, 0],
    ]
    region_e = recruiting_region(values)
    assert region_e == {(r, s) for r in (0, 1, 2) for s in range(3)}

    # (f) a climber passing zones of value 0 is not recruited; its sphere
    # touching (1, 2) (value 1) is, and it joins there.
    assert not is_recruited(values, [(3, 0), (4, 1)])
    assert not is_recruited(values, [])
    assert is_recruited(values, [(3, 0), (1, 2)])
    bonds.append(((6, 0), (1, 2)))
    joined = propagate(np.append(recruit, 0), bonds)
    assert joined[6].tolist() == [0, 0, 0]
    assert recruiting_region(joined) == region_e

    # (g) the new robot relieves robot 0: 3**(17/10 - 1) = 2.16, value 2.
    forces_after = np.array([17.0, 6.0, 8.0, 3.0, 2.0, 1.0, 4.0])
    recruit_after = recruit_value(forces_after, params.F, params.B, params.J)
    assert recruit_after.tolist() == [2, 0, 0, 0, 0, 0, 0]

    # (h) the decrease cascades: the recruiting region strictly shrinks.
    after = propagate(recruit_after, bonds)
    assert after.tolist() == [
        [2, 2, 2],
        [0, 1, 0],
        [1, 0, 0],
        [0, 0, 0],
        [0, 0, 0],
        [0, 0, 0],
        [0, 0, 0],
    ]
    region_h = recruiting_region(after)
    assert region_h == {(0, 0), (0, 1), (0, 2), (1, 1), (2, 0)}
    assert region_h < region_e
    # Run literally from the (g) state, Algorithm 2 shrinks the region round
    # by round and lands on the same values.
    ref, _, regions = literal_algorithm2(recruit_after, bonds, start=joined)
    np.testing.assert_array_equal(ref, after)
    assert all(later <= earlier for earlier, later in zip(regions, regions[1:]))
    assert regions[0] == region_e and regions[-1] == region_h


# ---------------------------------------------------------------- is_recruited

def test_is_recruited_checks_zones():
    values = np.array([[0, 1, 0], [0, 0, 0]])
    assert is_recruited(values, [(0, 1)])
    assert not is_recruited(values, [(0, 0), (1, 2)])
    with pytest.raises(ValueError, match="outside"):
        is_recruited(values, [(2, 0)])
    with pytest.raises(ValueError, match="shape"):
        is_recruited(np.zeros(3), [(0, 0)])
