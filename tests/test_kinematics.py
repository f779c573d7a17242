"""Engine-free kinematics, flip prediction and the climbing policy, against exact geometry."""

import numpy as np
import pytest

from rb_bullet.core import config, policy, robot
from rb_bullet.core import flips as fp
from rb_bullet.core import kinematics as kin
from rb_bullet.core.env import Box, Cylinder, Environment, Plane, ledge
from rb_bullet.core.kinematics import Pose, flat_pose, pose_after

FLOOR = Environment((Plane(0.0),))


def _pile(n: int, seed: int):
    """Sphere centers (3n, 3) and owners (3n, 2) of a random settled pile of ``n`` robots."""
    from rb_bullet.core.piles import random_pile
    pile = random_pile(n, np.random.default_rng(seed))
    sp = np.vstack([p.spheres() for p in pile])
    own = np.array([(i, k) for i in range(len(pile)) for k in range(3)])
    return sp, own


def test_quaternion_round_trip():
    rng = np.random.default_rng(1)
    for _ in range(20):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        R = kin.quat_to_matrix(q)
        assert np.allclose(R @ R.T, np.eye(3), atol=1e-12)
        q2 = np.array(kin.matrix_to_quat(R))
        assert min(np.abs(q2 - q).max(), np.abs(q2 + q).max()) < 1e-9


def test_hinge_half_turn_on_flat_ground_moves_center_one_step():
    pose = flat_pose([0.0, 0.0], 0.3)
    k = 0
    new = pose_after(pose, k, np.array([0.0, -1.0]), np.pi)
    arm = pose.spheres()[k] - pose.p
    assert np.allclose(new.spheres()[k], pose.spheres()[k], atol=1e-12)      # the pivot stays
    assert np.allclose(new.spheres()[:, 2], 1.0, atol=1e-9)                  # lands flat
    assert np.allclose(new.p - pose.p, 2.0 * arm, atol=1e-9)                  # 2 ARM along the arm


def test_flip_keeps_the_body_rigid_and_the_pivot_fixed():
    rng = np.random.default_rng(2)
    pose = Pose(np.array([0.3, -0.2, 2.0]), kin.rot_axis(rng.normal(size=3), 0.7), rng.normal(size=6))
    dirs = config.GaitParams().joint_dirs()
    R, cen = kin.flip_centers(pose, 1, dirs, np.linspace(0.1, 3.0, 7))
    d01 = np.linalg.norm(cen[..., 0, :] - cen[..., 1, :], axis=-1)
    assert np.allclose(d01, robot.ARM * np.sqrt(3), atol=1e-12)
    assert np.allclose(cen[..., 1, :], pose.spheres()[1], atol=1e-12)
    assert np.allclose(np.einsum("...ij,...kj->...ik", R, R), np.eye(3), atol=1e-12)


def test_sphere_rotation_matches_pose_after():
    pose = flat_pose([1.0, 2.0], 0.4)
    new = pose_after(pose, 2, np.array([0.6, 0.8]), 1.1)
    assert np.allclose(new.sphere_rotation(2), pose.sphere_rotation(2), atol=1e-12)


@pytest.mark.parametrize("prim,point,expect", [
    (Plane(0.0), [0, 0, 3.0], 3.0),
    (Box((0, 0, 0), (1, 2, 3)), [3.0, 0, 0], 2.0),
    (Box((0, 0, 0), (1, 2, 3)), [0.5, 0, 0], -0.5),
    (Cylinder((0, 0, 0), 1.0, 5.0, "y"), [0, 0, 4.0], 3.0),
    (Cylinder((0, 0, 0), 1.0, 5.0, "y"), [0, 7.0, 0], 2.0),
])
def test_signed_distances(prim, point, expect):
    assert float(prim.sdf(np.array(point, dtype=float))) == pytest.approx(expect, abs=1e-12)
    q = prim.closest(np.array(point, dtype=float))
    assert float(prim.sdf(q)) == pytest.approx(0.0, abs=1e-9)


def test_ledge_top_is_flush_with_its_cylinder():
    env = Environment(ledge(0.0, +1, 1.0))
    assert float(env.sdf(np.array([-5.0, 0, 1.0]))) == pytest.approx(1.0)
    assert float(env.sdf(np.array([0.0, 0, 1.0]))) == pytest.approx(1.0)      # over the edge's top
    assert float(env.sdf(np.array([2.0, 0, -1.0]))) == pytest.approx(1.0)     # beside the nose


def test_floor_flips_land_touching_and_clear_everywhere_before():
    pose = flat_pose([0.0, 0.0], 0.0)
    obs = fp.Obstacles(FLOOR)
    params = config.GaitParams()
    for k in range(3):
        flips = fp.find_flips(pose, k, obs, params)
        assert flips, "a robot flat on the floor can flip over any sphere"
        for f in flips:
            if f.lands < 0:
                continue
            g = obs.clearance(f.pose.spheres()[f.lands], np.zeros(0, dtype=int))
            assert -1e-6 <= float(g) <= params.contact_tol
            assert f.pose.spheres()[:, 2].min() >= 1.0 - 1e-6


def test_flips_onto_peers_never_penetrate():
    sp, own = _pile(20, 3)
    obs = fp.Obstacles(FLOOR, sp, own)
    pose = flat_pose([12.0, 0.0], 2.0)
    assert np.linalg.norm(pose.spheres()[:, None, :] - sp[None], axis=-1).min() > 2.0
    goal = np.array([0.0, 0.0, 60.0])
    best = float(fp.distance(pose.spheres(), goal, "sphere"))
    flips = on_peers = 0
    reason = None
    for _ in range(25):
        f, reason = policy.choose(pose, fp.bonded_spheres(pose, obs, 2e-3), obs, goal,
                                   config.GaitParams(reversal="progress"), best)
        if f is None:
            break
        c = f.pose.spheres()
        d = np.linalg.norm(c[:, None, :] - sp[None], axis=-1)
        assert d.min() >= 2.0 - 1e-6 and c[:, 2].min() >= 1.0 - 1e-6
        flips += 1
        on_peers += d.min() < 2.0 + 2e-3   # this flip ends touching a peer
        pose, best = f.pose, min(best, f.value)
    # the walk is real: it climbs onto the pile, touching peers, and ends at its top
    assert flips >= 15 and on_peers >= 10 and reason == "reversal", (flips, on_peers, reason)
    assert pose.p[2] > sp[:, 2].max()


def test_progress_rule_scales_with_distance():
    # near the goal a step must gain about margin * STEP / d ...
    assert not policy.progresses(0.95, 1.0, 0.05)
    assert policy.progresses(0.8, 1.0, 0.05)
    # ... far away, a small but real gain along a surface still counts
    assert policy.progresses(600.0, 600.05, 0.05)
    assert not policy.progresses(600.0, 600.0001, 0.05)


@pytest.mark.parametrize("kw,match", [
    ({"policy": "magic"}, "policy must be one of .*, got .magic."),
    ({"joints": "3dof"}, "joints must be one of 2dof, hinge, got .3dof."),
    ({"measure": "vibes"}, "measure must be one of"),
    ({"directions": 1}, "directions"),
    ({"margin": -1.0}, "margin"),
    ({"max_flips": 0}, "max_flips"),
])
def test_gait_params_reject_bad_values(kw, match):
    with pytest.raises(ValueError, match=match):
        config.GaitParams(**kw)


def test_hinge_baseline_has_two_directions():
    d = config.GaitParams(joints="hinge").joint_dirs()
    assert d.shape == (2, 2) and np.allclose(np.abs(d[:, 1]), 1.0) and np.allclose(d[:, 0], 0.0)


@pytest.mark.parametrize("depth", [1, 2, 3, 5])
def test_batched_bisection_equals_one_halving_at_a_time(depth):
    rng = np.random.default_rng(depth)
    lo = rng.uniform(0, 1, 50)
    hi = lo + rng.uniform(0.01, 0.2, 50)
    # a threshold per interval, and a non-monotone predicate too (where the two could part)
    cut = lo + rng.uniform(-0.05, 1.05, 50) * (hi - lo)
    preds = [lambda a: a >= cut[:, None], lambda a: np.sin(a * 977.0) > 0.3]
    for pred in preds:
        a, b = lo.copy(), hi.copy()
        for _ in range(depth):
            mid = 0.5 * (a + b)
            hit = pred(mid[:, None])[:, 0]
            b, a = np.where(hit, mid, b), np.where(hit, a, mid)
        ga, gb = fp._bisect(lo, hi, depth, pred)
        assert np.array_equal(ga, a) and np.array_equal(gb, b)


def test_flips_of_several_pivots_at_once_equal_one_pivot_at_a_time():
    sp, own = _pile(25, 5)
    obs = fp.Obstacles(FLOOR, sp, own)
    params = config.GaitParams()
    pose = flat_pose([11.0, 3.0], 0.7)
    together = fp.find_flips_many([(pose, k) for k in range(3)], obs, params)
    alone = [f for k in range(3) for f in fp.find_flips(pose, k, obs, params)]
    assert len(together) == len(alone) > 10
    for f, g in zip(together, alone):
        assert (f.pivot, f.lands, f.also) == (g.pivot, g.lands, g.also)
        assert f.angle == pytest.approx(g.angle, abs=1e-12)
        assert np.allclose(f.pose.spheres(), g.pose.spheres(), atol=1e-12)


def test_no_landing_near_a_peer_leaves_only_hanging_flips():
    # in empty space, a peer sphere touching sphere 1: no path lands anywhere (a resting sphere must lift
    # off, and nothing else is there), but the peer is within reach of the pivot: only hanging flips remain
    pose = Pose(np.zeros(3), kin.rot_z(np.arctan2(-0.9230165262799218, 0.3847603048836332)), np.zeros(6))
    peer = np.array([[1.1662153221309322, 2.5326390491013506, 1.1467918972159115]])
    obs = fp.Obstacles(Environment(()), peer, np.array([[0, 0]]))
    flips = fp.find_flips_many([(pose, 0)], obs, config.GaitParams())
    assert flips and all(f.lands == -1 for f in flips)


def test_flips_near_random_peers_never_raise_and_land_touching():
    sp, own = _pile(12, 11)
    rng = np.random.default_rng(11)
    params = config.GaitParams()
    checked = hanging_only = 0
    for env, peers, owners in ((FLOOR, sp, own), (Environment(()), sp[:3], own[:3])):   # a pile; one peer in space
        obs = fp.Obstacles(env, peers, owners)
        for _ in range(60):
            # a random pose with sphere j resting on a random peer sphere
            R = kin.rot_z(rng.uniform(0, 2 * np.pi)) @ kin.rot_y(rng.uniform(-1, 1))
            u = rng.normal(size=3)
            j = int(rng.integers(3))
            anchor = peers[rng.integers(len(peers))] + 2.0 * u / np.linalg.norm(u)
            pose = Pose(anchor - R @ kin.OFFSETS[j], R, np.zeros(6))
            if obs.clearance(pose.spheres(), np.arange(len(peers))).min() < -1e-9 or pose.spheres()[:, 2].min() < 1.0:
                continue
            for k in range(3):
                flips = fp.find_flips_many([(pose, k)], obs, params)
                hanging_only += bool(flips) and all(f.lands < 0 for f in flips)
                for f in flips:
                    checked += 1
                    if f.lands >= 0:
                        g = obs.clearance(f.pose.spheres()[f.lands], np.arange(len(peers)))
                        assert -1e-6 <= float(g) <= params.contact_tol
    assert checked > 100 and hanging_only > 0


def _lookahead_case():
    sp, own = _pile(25, 5)
    obs = fp.Obstacles(FLOOR, sp, own)
    params = config.GaitParams()
    pose = flat_pose([11.0, 3.0], 0.7)
    first = fp.find_flips_many([(pose, k) for k in range(3)], obs, params)
    pairs = [(f.pose, k) for f in first for k in policy._bonded_after(f)]
    return obs, params, pose, np.array([0.0, 0.0, 60.0]), pairs


def test_batched_lookahead_equals_one_candidate_at_a_time():
    """``best_distances`` over many (pose, pivot) pairs at once equals it one pair at a time.

    And a literal second flip (``find_flips``, contact angle bisected) within the interpolation's error.
    """
    obs, params, _, goal, pairs = _lookahead_case()
    assert len(pairs) > 30
    together = policy.best_distances(pairs, obs, goal, params)
    alone = np.array([policy.best_distances([pr], obs, goal, params)[0] for pr in pairs])
    assert np.allclose(together, alone, rtol=0, atol=1e-9)
    literal = np.array([min((float(fp.distance(f.pose.spheres(), goal, params.measure))
                             for f in fp.find_flips(p, k, obs, params)), default=np.inf) for p, k in pairs])
    assert np.array_equal(np.isfinite(together), np.isfinite(literal))
    ok = np.isfinite(literal)
    assert ok.sum() > 30 and np.abs(together[ok] - literal[ok]).max() < 0.01


def test_lookahead_values_are_the_best_two_flip_distances():
    """``candidates``: each of the ``beam`` best first flips is valued by the best of it and one flip more."""
    obs, _, pose, goal, _ = _lookahead_case()
    params = config.GaitParams(lazy=False)
    flips = policy.candidates(pose, [0, 1, 2], obs, goal, params)
    order = sorted(range(len(flips)), key=lambda i: flips[i].score)
    for rank, i in enumerate(order):
        f = flips[i]
        assert f.score == pytest.approx(float(fp.distance(f.pose.spheres(), goal, params.measure)))
        if rank < params.beam:
            second = [policy.best_distances([(f.pose, k)], obs, goal, params)[0] for k in policy._bonded_after(f)]
            assert f.value == pytest.approx(min([f.score] + second), abs=1e-9)
        else:
            assert f.value == f.score
    assert any(flips[i].value < flips[i].score for i in order[:params.beam])


def test_search_policy_takes_the_searched_sequences_first_flip():
    obs, _, pose, goal, _ = _lookahead_case()
    params = config.GaitParams(policy="search")
    path, d = policy.search(pose, [0, 1, 2], obs, goal, params)
    f, reason = policy.choose(pose, [0, 1, 2], obs, goal, params, np.inf)
    assert reason is None and len(path) >= 2
    assert (f.pivot, f.lands) == (path[0].pivot, path[0].lands) and np.array_equal(f.dq, path[0].dq)
    assert f.value == d < float(fp.distance(path[0].pose.spheres(), goal, params.measure))
    # greedy values a flip by where it lands; the search by the best pose of the sequence it begins
    greedy, _ = policy.choose(pose, [0, 1, 2], obs, goal, config.GaitParams(policy="greedy"), np.inf)
    assert greedy.value == greedy.score > f.value
