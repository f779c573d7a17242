"""Random piles of joined robots, engine-free: test worlds for the climb.

A pile is made by dropping robots one at a time, each at a random position in
a disc and a random orientation, straight down until one of its spheres
touches the floor or a sphere already in the pile. The robots are then
frozen where they stopped (they are bonded, so no settling is needed).
"""
from __future__ import annotations

import numpy as np

from . import robot
from .kinematics import Pose, quat_to_matrix, rot_axis


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    """A uniformly random rotation matrix (3, 3): a normalized Gaussian quaternion."""
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    return quat_to_matrix(q)


def drop_height(rel: np.ndarray, xy: np.ndarray, spheres: np.ndarray, floor: float = 0.0) -> float:
    """Lowest center height at which a robot with sphere offsets ``rel`` (3, 3) at ``xy`` rests.

    Args:
        rel: sphere centers relative to the robot center, world-aligned (3, 3).
        xy: the center's horizontal position (2,).
        spheres: (m, 3) sphere centers already placed.
        floor: height of the floor plane.
    """
    z = float(np.max(floor + robot.SPHERE_RADIUS - rel[:, 2]))
    if len(spheres):
        c = rel[:, None, :2] + xy - spheres[None, :, :2]   # (3, m, 2)
        h2 = np.sum(c * c, axis=-1)
        ok = h2 < 4.0
        if np.any(ok):
            zz = spheres[None, :, 2] + np.sqrt(np.where(ok, 4.0 - h2, 0.0)) - rel[:, None, 2]
            z = max(z, float(np.max(np.where(ok, zz, -np.inf))))
    return z


def tilted_rotation(rng: np.random.Generator, max_tilt: float) -> np.ndarray:
    """A random yaw, then a tilt of the robot's plane by up to ``max_tilt`` (radians) about a random horizontal axis."""
    yaw = rng.uniform(0, 2 * np.pi)
    tilt = max_tilt * np.sqrt(rng.uniform())
    a = rng.uniform(0, 2 * np.pi)
    return rot_axis(np.array([np.cos(a), np.sin(a), 0.0]), tilt) @ rot_axis(np.array([0.0, 0.0, 1.0]), yaw)


def random_pile(n: int, rng: np.random.Generator, radius: float = 5.0,
                max_tilt: float | None = None, settle: bool = True) -> list[Pose]:
    """``n`` robots dropped into a disc of ``radius`` around the origin, in sphere radii.

    Args:
        n: number of robots.
        rng: the random generator.
        radius: disc radius of the drop positions, in sphere radii.
        max_tilt: largest tilt of a robot's plane from horizontal, radians;
            None for uniformly random orientations.
        settle: after the drop, tip each robot under gravity about its first
            contact until a second touches, then about the line through the two
            until a third does (when its center lies outside them), so robots
            rest on two or three contacts instead of balancing on one.
    """
    poses: list[Pose] = []
    spheres = np.zeros((0, 3))
    for _ in range(n):
        R = random_rotation(rng) if max_tilt is None else tilted_rotation(rng, max_tilt)
        r = radius * np.sqrt(rng.uniform())
        a = rng.uniform(0, 2 * np.pi)
        xy = np.array([r * np.cos(a), r * np.sin(a)])
        rel = robot.sphere_offsets() @ R.T
        z = drop_height(rel, xy, spheres)
        pose = Pose(np.array([xy[0], xy[1], z]), R, np.zeros(6))
        if settle:
            pose = _settle(pose, spheres)
        poses.append(pose)
        spheres = np.vstack([spheres, pose.spheres()])
    return poses


def _gap(c: np.ndarray, spheres: np.ndarray) -> np.ndarray:
    """Clearance (..., ) of robot spheres at ``c`` (..., 3) to the floor and ``spheres``."""
    g = c[..., 2] - robot.SPHERE_RADIUS
    if len(spheres):
        d = np.linalg.norm(c[..., None, :] - spheres, axis=-1) - 2.0 * robot.SPHERE_RADIUS
        g = np.minimum(g, d.min(axis=-1))
    return g


def _tip(pose: Pose, point: np.ndarray, axis: np.ndarray, spheres: np.ndarray, fixed) -> Pose | None:
    """Rotate ``pose`` about ``axis`` through ``point``, center going down, to the next contact."""
    axis = axis / np.linalg.norm(axis)
    lever = pose.p - point
    if np.cross(axis, lever)[2] > 0:  # make the center's first motion downward
        axis = -axis
    free = [j for j in range(3) if j not in fixed]
    c0 = pose.spheres()
    for t in np.radians(np.arange(2.0, 182.0, 2.0)):
        Rt = rot_axis(axis, t)
        c = point + (c0 - point) @ Rt.T
        if np.any(_gap(c[free], spheres) <= 0.0):
            lo, hi = t - np.radians(2.0), t
            for _ in range(20):
                mid = 0.5 * (lo + hi)
                cm = point + (c0 - point) @ rot_axis(axis, mid).T
                lo, hi = (lo, mid) if np.any(_gap(cm[free], spheres) <= 0.0) else (mid, hi)
            Rt = rot_axis(axis, lo)
            return Pose(point + (pose.p - point) @ Rt.T, Rt @ pose.R, pose.q.copy())
    return None


def _settle(pose: Pose, spheres: np.ndarray) -> Pose:
    c = pose.spheres()
    g = _gap(c, spheres)
    k = int(np.argmin(g))
    lever = pose.p - c[k]
    horiz = np.array([lever[0], lever[1], 0.0])
    if np.linalg.norm(horiz) < 1e-9:
        return pose
    nxt = _tip(pose, c[k], np.cross(np.array([0.0, 0.0, 1.0]), horiz), spheres, [k])
    if nxt is None:
        return pose
    pose = nxt
    c = pose.spheres()
    g = _gap(c, spheres)
    j = [i for i in np.argsort(g) if i != k][0]
    # is the center over the segment between the two contacts? then it rests
    axis = c[j] - c[k]
    side = np.cross(axis, pose.p - c[k])
    if abs(side[2]) < 1e-6 * np.linalg.norm(axis):
        return pose
    nxt = _tip(pose, c[k], axis, spheres, [k, int(j)])
    return pose if nxt is None else nxt

