"""FireAnt3D kinematics, engine-free: the pose of a robot and how a flip moves it.

A pose is the center body's position ``p`` (3,) and rotation ``R`` (3, 3),
plus the six joint angles ``q`` in URDF order (roll_0, hinge_0, roll_1, ...).
The chain to sphere k is ``center -> Trans(c_k) Rz(theta_k) -> Rz(roll_k)
-> Ry(hinge_k) -> sphere_k`` (``robot.py``), so

    R_S(k) = R Rz(theta_k + roll_k) Ry(hinge_k),    p_S(k) = p + R c_k.

During a flip about sphere k that sphere is held, so its frame ``R_S`` is fixed
and the center follows from the pivot's joint angles:

    R = R_S Ry(-hinge_k) Rz(-theta_k - roll_k),      p = p_S - R c_k.

Both joint axes pass through the sphere's center, so a sphere's center is
fixed in the center frame: only the pivot's two joints move the body.
Positions in sphere radii, angles in radians.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import robot

OFFSETS = robot.sphere_offsets()  # (3, 3) sphere centers, center frame
THETA = np.asarray(robot.SPHERE_ANGLES)


def rot_z(a: np.ndarray) -> np.ndarray:
    """Rotations about z by angles ``a`` (...,): (..., 3, 3)."""
    a = np.asarray(a, dtype=float)
    c, s = np.cos(a), np.sin(a)
    m = np.zeros(a.shape + (3, 3))
    m[..., 0, 0] = c
    m[..., 0, 1] = -s
    m[..., 1, 0] = s
    m[..., 1, 1] = c
    m[..., 2, 2] = 1.0
    return m


def rot_y(a: np.ndarray) -> np.ndarray:
    """Rotations about y by angles ``a`` (...,): (..., 3, 3)."""
    a = np.asarray(a, dtype=float)
    c, s = np.cos(a), np.sin(a)
    m = np.zeros(a.shape + (3, 3))
    m[..., 0, 0] = c
    m[..., 0, 2] = s
    m[..., 2, 0] = -s
    m[..., 2, 2] = c
    m[..., 1, 1] = 1.0
    return m


def rot_axis(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rotation matrix about unit ``axis`` (3,) by ``angle`` (Rodrigues)."""
    u = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    k = np.array([[0, -u[2], u[1]], [u[2], 0, -u[0]], [-u[1], u[0], 0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * (k @ k)


def quat_to_matrix(q) -> np.ndarray:
    """Bullet quaternion (x, y, z, w) to a rotation matrix (3, 3)."""
    x, y, z, w = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def matrix_to_quat(m: np.ndarray) -> tuple[float, float, float, float]:
    """Rotation matrix (3, 3) to a Bullet quaternion (x, y, z, w)."""
    t = np.trace(m)
    if t > 0:
        s = 2.0 * np.sqrt(t + 1.0)
        w, x, y, z = 0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s
    else:
        i = int(np.argmax(np.diag(m)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(1.0 + m[i, i] - m[j, j] - m[k, k])
        v = np.zeros(3)
        v[i] = 0.25 * s
        v[j] = (m[j, i] + m[i, j]) / s
        v[k] = (m[k, i] + m[i, k]) / s
        w = (m[k, j] - m[j, k]) / s
        x, y, z = v
    q = np.array([x, y, z, w])
    q /= np.linalg.norm(q)
    return tuple(float(v) for v in q)


@dataclass
class Pose:
    """A FireAnt3D pose: center position ``p`` (3,), rotation ``R`` (3, 3), joints ``q`` (6,)."""

    p: np.ndarray
    R: np.ndarray
    q: np.ndarray = field(default_factory=lambda: np.zeros(6))

    def copy(self) -> "Pose":
        """An independent copy."""
        return Pose(self.p.copy(), self.R.copy(), self.q.copy())

    def spheres(self) -> np.ndarray:
        """Sphere centers (3, 3), world frame."""
        return self.p + OFFSETS @ self.R.T

    def sphere_rotation(self, k: int) -> np.ndarray:
        """Sphere k's frame (3, 3), world."""
        return self.R @ rot_z(THETA[k] + self.q[2 * k]) @ rot_y(self.q[2 * k + 1])

    def normal(self) -> np.ndarray:
        """The robot plane's normal (the center frame's z), world (3,)."""
        return self.R[:, 2].copy()


def flat_pose(xy, yaw: float, z: float = robot.SPHERE_RADIUS) -> Pose:
    """A robot lying flat (plane horizontal) with its spheres' centers at height ``z``."""
    return Pose(np.array([xy[0], xy[1], z], dtype=float), rot_z(yaw), np.zeros(6))


def flip_centers(pose: Pose, k: int, dq: np.ndarray, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Center rotation and sphere centers along flips about sphere ``k``.

    Args:
        pose: the pose at the flip's start.
        k: the pivot sphere.
        dq: (m, 2) joint-space directions (d roll_k, d hinge_k), unit norm.
        s: (ns,) path parameters (radians of joint-space travel).

    Returns:
        ``R`` (m, ns, 3, 3) center rotations and ``spheres`` (m, ns, 3, 3) sphere centers.
    """
    rs = pose.sphere_rotation(k)
    ps = pose.p + pose.R @ OFFSETS[k]
    roll = pose.q[2 * k] + dq[:, None, 0] * s[None, :]
    hinge = pose.q[2 * k + 1] + dq[:, None, 1] * s[None, :]
    R = rs @ (rot_y(-hinge) @ rot_z(-THETA[k] - roll))
    rel = OFFSETS - OFFSETS[k]  # (3, 3) sphere centers relative to the pivot, center frame
    spheres = ps + np.einsum("mnij,sj->mnsi", R, rel)
    return R, spheres


def path_points(RS: np.ndarray, P: np.ndarray, roll: np.ndarray, hinge: np.ndarray, theta: np.ndarray,
                rel: np.ndarray) -> np.ndarray:
    """World positions of body points during flips, in closed form (no matrix stacks).

    With the pivot's frame ``RS`` and center ``P`` fixed, a point at ``rel``
    (center frame, relative to the pivot sphere's center, in the robot's
    plane: z = 0) sits at ``P + RS Ry(-hinge) Rz(-theta - roll) rel``.

    Args:
        RS: (B, 3, 3) pivot frames; P: (B, 3) pivot centers.
        roll, hinge: (B, ...) the pivot's joint angles along the paths.
        theta: (B,) the pivot's arm angle.
        rel: (B, p, 3) points relative to the pivot's center, center frame (z = 0).

    Returns:
        (B, ..., p, 3) world positions.
    """
    extra = roll.ndim - 1
    phi = -(theta.reshape((-1,) + (1,) * extra) + roll)[..., None]       # (B, ..., 1)
    cb, sb = np.cos(hinge)[..., None], np.sin(hinge)[..., None]
    r = rel.reshape((rel.shape[0],) + (1,) * extra + rel.shape[1:])      # (B, 1.., p, 3)
    c, s = np.cos(phi), np.sin(phi)
    vx = c * r[..., 0] - s * r[..., 1]
    vy = s * r[..., 0] + c * r[..., 1]
    # Ry(-hinge) applied: (vx cos(hinge), vy, vx sin(hinge)) in the pivot's frame, then to the world
    shape = (RS.shape[0],) + (1,) * (extra + 1) + (3,)
    out = P.reshape(shape) + (vx * cb)[..., None] * RS[:, :, 0].reshape(shape)
    out += vy[..., None] * RS[:, :, 1].reshape(shape)
    out += (vx * sb)[..., None] * RS[:, :, 2].reshape(shape)
    return out


def pose_after(pose: Pose, k: int, dq: np.ndarray, s: float) -> Pose:
    """The pose after flipping about sphere ``k`` along ``dq`` (2,) by ``s``."""
    R, _ = flip_centers(pose, k, np.asarray(dq, dtype=float)[None, :], np.array([s]))
    R = R[0, 0]
    ps = pose.p + pose.R @ OFFSETS[k]
    q = pose.q.copy()
    q[2 * k] += dq[0] * s
    q[2 * k + 1] += dq[1] * s
    return Pose(ps - R @ OFFSETS[k], R, q)
