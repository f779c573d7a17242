"""``World.frozen_spheres``: the joined robots' sphere centers and owners, kept as robots join."""

import numpy as np

from rb_bullet.core.env import Environment, Plane
from rb_bullet.core.kinematics import OFFSETS, flat_pose
from rb_bullet.sim.world import World


def test_frozen_spheres_follow_the_joins_and_a_reset():
    w = World(Environment((Plane(0.0),)), visual=False)
    try:
        c, own = w.frozen_spheres()
        assert c.shape == (0, 3) and own.shape == (0, 2)
        poses = [flat_pose([2.0 * i, -1.0 * i], 0.3 * i, 1.0 + 2.0 * i) for i in range(4)]
        for p in poses:
            w.add_frozen(p)
        p1 = poses[1]
        p1.p[:] += 5.0                                        # the caller's pose moved later: the world keeps its copy
        c, own = w.frozen_spheres()
        assert own.tolist() == [[i, k] for i in range(4) for k in range(3)]
        expected = flat_pose([2.0, -1.0], 0.3, 3.0)           # robot 1 as it joined
        np.testing.assert_allclose(c[3:6], expected.p + OFFSETS @ expected.R.T, rtol=0, atol=1e-12)
        assert np.abs(c[3:6, 2] - 3.0).max() < 1e-12          # a flat robot's spheres at its center's height
        w.set_frozen([poses[2], poses[0]])
        c, own = w.frozen_spheres()
        assert own.tolist() == [[0, 0], [0, 1], [0, 2], [1, 0], [1, 1], [1, 2]]
        np.testing.assert_allclose(c[:, 2], [5.0] * 3 + [1.0] * 3, rtol=0, atol=1e-12)
    finally:
        w.close()
