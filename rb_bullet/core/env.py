"""Environment geometry as engine-free primitives.

The same primitives describe the world to flip prediction (signed distances,
closest points) and to Bullet (``sim.world`` turns each into a static
collision shape), so what is predicted is what Bullet collides with.

Units: sphere radii. The solid is on the negative side of each signed
distance; a robot sphere (radius 1) touches a primitive when the signed
distance of its center is 1.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Union

import numpy as np

from .checks import choice, number, vector


def _as3(v, name: str) -> tuple[float, float, float]:
    a = vector(v, (3,), name)
    return (float(a[0]), float(a[1]), float(a[2]))


@dataclass(frozen=True)
class Plane:
    """The half-space below ``z = height`` (a floor): solid where z < height."""

    height: float = 0.0

    def sdf(self, p: np.ndarray) -> np.ndarray:
        """Signed distance of points ``p`` (..., 3) to the surface, (...)."""
        return p[..., 2] - self.height

    def closest(self, p: np.ndarray) -> np.ndarray:
        """Closest surface points (..., 3) to points ``p`` (..., 3)."""
        q = np.array(p, dtype=float)
        q[..., 2] = self.height
        return q


@dataclass(frozen=True)
class Box:
    """An axis-aligned box: ``center`` (3,) and ``half`` extents (3,)."""

    center: tuple[float, float, float]
    half: tuple[float, float, float]

    def __post_init__(self):
        object.__setattr__(self, "center", _as3(self.center, "box center"))
        object.__setattr__(self, "half", _as3(self.half, "box half extents"))
        if min(self.half) <= 0:
            raise ValueError(f"box half extents must be positive, got {self.half}")

    def sdf(self, p: np.ndarray) -> np.ndarray:
        """Signed distance of points ``p`` (..., 3) to the surface, (...)."""
        d = np.abs(p - np.asarray(self.center)) - np.asarray(self.half)
        outside = np.linalg.norm(np.maximum(d, 0.0), axis=-1)
        inside = np.minimum(np.max(d, axis=-1), 0.0)
        return outside + inside

    def closest(self, p: np.ndarray) -> np.ndarray:
        """Closest surface points (..., 3) to points ``p`` (..., 3); interior points go to the nearest face."""
        c, h = np.asarray(self.center), np.asarray(self.half)
        p = np.asarray(p, dtype=float)
        flat = p.reshape(-1, 3)
        q = np.clip(flat, c - h, c + h)
        inside = np.all(np.abs(flat - c) < h, axis=-1)
        for i in np.nonzero(inside)[0]:  # project interior points onto the nearest face
            ax = int(np.argmin(h - np.abs(flat[i] - c)))
            sgn = 1.0 if flat[i, ax] >= c[ax] else -1.0
            q[i, ax] = c[ax] + sgn * h[ax]
        return q.reshape(p.shape)


@dataclass(frozen=True)
class Cylinder:
    """A finite cylinder: axis through ``center`` along ``axis`` ('x' or 'y')."""

    center: tuple[float, float, float]
    radius: float
    half_length: float
    axis: str = "y"

    def __post_init__(self):
        object.__setattr__(self, "center", _as3(self.center, "cylinder center"))
        choice(self.axis, ("x", "y"), "cylinder axis")
        number(self.radius, "cylinder radius", lo=0.0, lo_open=True)
        number(self.half_length, "cylinder half_length", lo=0.0, lo_open=True)

    @property
    def _ax(self) -> int:
        return 0 if self.axis == "x" else 1

    def sdf(self, p: np.ndarray) -> np.ndarray:
        """Signed distance of points ``p`` (..., 3) to the surface, (...)."""
        r = p - np.asarray(self.center)
        a = self._ax
        along = np.abs(r[..., a]) - self.half_length
        radial = np.linalg.norm(np.delete(r, a, axis=-1), axis=-1) - self.radius
        d = np.stack([radial, along], axis=-1)
        return np.linalg.norm(np.maximum(d, 0.0), axis=-1) + np.minimum(np.max(d, axis=-1), 0.0)

    def closest(self, p: np.ndarray) -> np.ndarray:
        """Closest surface points (..., 3) to points ``p`` (..., 3)."""
        c = np.asarray(self.center)
        r = p - c
        a = self._ax
        q = np.array(r, dtype=float)
        q[..., a] = np.clip(r[..., a], -self.half_length, self.half_length)
        others = [i for i in range(3) if i != a]
        rad = r[..., others]
        n = np.linalg.norm(rad, axis=-1, keepdims=True)
        n = np.where(n < 1e-12, 1.0, n)
        q[..., others] = rad / n * self.radius
        return q + c


@dataclass(frozen=True)
class Motion:
    """A rigid motion of the horizontal plane: ``p -> R(yaw) p + (tx, ty)``, z unchanged.

    Attributes:
        yaw: the turn about the vertical, in radians (counterclockwise seen from above).
        tx, ty: the shift after the turn, in sphere radii.
    """

    yaw: float = 0.0
    tx: float = 0.0
    ty: float = 0.0

    @classmethod
    def about(cls, yaw: float, pivot, shift: float = 0.0) -> "Motion":
        """Shift by ``shift`` along y, then turn by ``yaw`` (radians) about the vertical through ``pivot`` (x, y)."""
        c, s = math.cos(yaw), math.sin(yaw)
        px, py = float(pivot[0]), float(pivot[1])
        # p -> P + R (p - P + (0, shift)) = R p + P - R P + R (0, shift)
        return cls(yaw, px - (c * px - s * py) - s * shift, py - (s * px + c * py) + c * shift)

    @property
    def identity(self) -> bool:
        """Whether the motion moves nothing."""
        return self.yaw == 0.0 and self.tx == 0.0 and self.ty == 0.0

    def inverse(self) -> "Motion":
        """The motion that undoes this one."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return Motion(-self.yaw, -(c * self.tx + s * self.ty), -(-s * self.tx + c * self.ty))

    def points(self, p) -> np.ndarray:
        """Points ``p`` (..., 3) moved, (..., 3)."""
        p = np.asarray(p, dtype=float)
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        q = np.array(p, dtype=float)
        q[..., 0] = c * p[..., 0] - s * p[..., 1] + self.tx
        q[..., 1] = s * p[..., 0] + c * p[..., 1] + self.ty
        return q

    def vectors(self, v) -> np.ndarray:
        """Directions ``v`` (..., 3) turned (not shifted), (..., 3)."""
        return Motion(self.yaw).points(v)


def _segment_box_distance(a: np.ndarray, u: np.ndarray, half: float, lo: np.ndarray, hi: np.ndarray) -> float:
    """The distance from the segment ``a + s u``, ``|s| <= half``, to the box ``[lo, hi]`` (convex in s)."""
    a, u, lo, hi = (tuple(float(x) for x in v) for v in (a, u, lo, hi))

    def d(s: float) -> float:
        total = 0.0
        for i in range(3):
            q = a[i] + s * u[i]
            gap = lo[i] - q if q < lo[i] else (q - hi[i] if q > hi[i] else 0.0)
            total += gap * gap
        return math.sqrt(total)

    g = (math.sqrt(5.0) - 1.0) / 2.0
    x0, x1 = -half, half
    m1, m2 = x1 - g * (x1 - x0), x0 + g * (x1 - x0)
    f1, f2 = d(m1), d(m2)
    for _ in range(80):  # golden section: the bracket shrinks to 0.618^80 of the length
        if f1 <= f2:
            x1, m2, f2 = m2, m1, f1
            m1 = x1 - g * (x1 - x0)
            f1 = d(m1)
        else:
            x0, m1, f1 = m1, m2, f2
            m2 = x0 + g * (x1 - x0)
            f2 = d(m2)
    return min(f1, f2, d(-half), d(half))


@dataclass(frozen=True)
class Turned:
    """A box or cylinder turned about the vertical through its own center by ``yaw`` (radians).

    What the flip planner asks of any primitive (signed distances, closest
    points) is the inner primitive's, asked in its own frame; Bullet builds it
    as the inner shape with its orientation turned (``sim.world``); the lattice
    asks ``overlaps_box``. ``lo`` and ``hi`` are its bounding box, as a mesh's.
    """

    inner: Union[Box, Cylinder]
    yaw: float

    def __post_init__(self):
        if not isinstance(self.inner, (Box, Cylinder)):
            raise ValueError(f"only a box or a cylinder is turned, not {type(self.inner).__name__}")
        number(self.yaw, "turned yaw")
        corners = self._corners()
        object.__setattr__(self, "_box", (corners.min(axis=0), corners.max(axis=0)))  # kept: asked per cell

    def _local(self, p) -> np.ndarray:
        c = np.asarray(self.inner.center)
        return Motion(-self.yaw).points(np.asarray(p, dtype=float) - c) + c

    def sdf(self, p: np.ndarray) -> np.ndarray:
        """Signed distance of points ``p`` (..., 3) to the surface, (...)."""
        return self.inner.sdf(self._local(p))

    def closest(self, p: np.ndarray) -> np.ndarray:
        """Closest surface points (..., 3) to points ``p`` (..., 3)."""
        c = np.asarray(self.inner.center)
        return Motion(self.yaw).points(self.inner.closest(self._local(p)) - c) + c

    def _corners(self) -> np.ndarray:
        """The inner's bounding box corners in its own frame, turned: (8, 3)."""
        inn = self.inner
        if isinstance(inn, Box):
            h = np.asarray(inn.half)
        else:
            h = np.full(3, inn.radius)
            h[inn._ax] = inn.half_length
        signs = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)], dtype=float)
        return Motion(self.yaw).points(signs * h) + np.asarray(inn.center)

    @property
    def lo(self) -> np.ndarray:
        """(3,) the bounding box's lower corner, in sphere radii."""
        return self._box[0].copy()

    @property
    def hi(self) -> np.ndarray:
        """(3,) the bounding box's upper corner, in sphere radii."""
        return self._box[1].copy()

    def overlaps_box(self, lo, hi, tol: float = 1e-9) -> bool:
        """Whether the solid overlaps the open axis-aligned box ``(lo, hi)`` (3,) each deeper than ``tol``.

        A box: the separating axis test on the two rectangles seen from above (the four edge
        directions) and on z. A cylinder: whether its axis segment comes nearer the box than its
        radius, within its bounding box (exact along the cylinder; near its flat ends a cell the rounded
        end of a capsule would reach is counted, which errs on the side of a solid cell).
        """
        lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
        if np.any(lo >= self._box[1] - tol) or np.any(hi <= self._box[0] + tol):
            return False
        inn = self.inner
        c = np.asarray(inn.center)
        if isinstance(inn, Cylinder):
            u = Motion(self.yaw).vectors(np.eye(3)[inn._ax])
            return _segment_box_distance(c, u, inn.half_length, lo, hi) < inn.radius - tol
        if not (lo[2] < c[2] + inn.half[2] - tol and hi[2] > c[2] - inn.half[2] + tol):
            return False
        return rectangles_overlap((lo[:2] + hi[:2]) / 2, (hi[:2] - lo[:2]) / 2, 0.0,
                                  c[:2], np.asarray(inn.half[:2]), self.yaw, tol)


def rectangles_overlap(c1, h1, yaw1: float, c2, h2, yaw2: float, tol: float = 1e-9) -> bool:
    """Whether two rectangles of the plane overlap by more than ``tol`` (the separating axis test).

    Args:
        c1, c2: (2,) their centers; h1, h2: (2,) their half extents along their own axes;
        yaw1, yaw2: their turns, in radians. Lengths in sphere radii; touching is not overlapping.
    """
    c1, c2 = np.asarray(c1, dtype=float), np.asarray(c2, dtype=float)
    rects = []
    for h, yaw in ((h1, yaw1), (h2, yaw2)):
        ca, sa = math.cos(yaw), math.sin(yaw)
        rects.append((np.array([[ca, sa], [-sa, ca]]), np.asarray(h, dtype=float)))
    d = c2 - c1
    for axes, _ in rects:
        for axis in axes:
            reach = sum(float(np.sum(h * np.abs(ax @ axis))) for ax, h in rects)
            if abs(float(d @ axis)) >= reach - tol:
                return False
    return True


def moved(prim, motion: Motion):
    """A primitive carried by a rigid ``motion`` (a plane stays as it is); a turn that sums to 0 is undone."""
    if motion.identity or isinstance(prim, Plane):
        return prim
    inner, yaw = (prim.inner, prim.yaw) if isinstance(prim, Turned) else (prim, 0.0)
    center = tuple(float(x) for x in motion.points(np.asarray(inner.center)))
    inner = dataclasses.replace(inner, center=center)
    yaw += motion.yaw
    return inner if yaw == 0.0 else Turned(inner, yaw)


Primitive = Union[Plane, Box, Cylinder, Turned]


@dataclass(frozen=True)
class Environment:
    """A static environment: a tuple of primitives."""

    primitives: tuple = ()

    def sdf(self, p: np.ndarray) -> np.ndarray:
        """Smallest signed distance of points ``p`` (..., 3) to any primitive."""
        p = np.asarray(p, dtype=float)
        if not self.primitives:
            return np.full(p.shape[:-1], np.inf)
        d = self.primitives[0].sdf(p)
        for prim in self.primitives[1:]:
            d = np.minimum(d, prim.sdf(p))
        return d

    def closest(self, p: np.ndarray) -> np.ndarray:
        """Closest surface point (3,) of the nearest primitive to one point ``p`` (3,)."""
        p = np.asarray(p, dtype=float)
        d = [float(prim.sdf(p)) for prim in self.primitives]
        return self.primitives[int(np.argmin(d))].closest(p)


#: How far the ground goes on behind a ledge's first slab, in sphere radii.
BEHIND = 1000.0


def ledge(edge_x: float = 0.0, facing: int = +1, radius: float = 1.0, width: float = 60.0,
          length: float = 80.0) -> tuple:
    """A plane that ends in a cylinder at its edge: the chain, cantilever and bridge support.

    A slab of thickness ``2 * radius`` whose top is ``z = 0`` and which ends at
    ``x = edge_x`` in a cylinder of that radius (axis along y, at
    ``(edge_x, ., -radius)``), so the top face rounds smoothly over the edge.

    Args:
        edge_x: x of the cylinder's axis (the edge), in sphere radii.
        facing: +1 when the ledge extends toward -x and its edge faces +x; -1 mirrored.
        radius: radius of the rounding cylinder, in sphere radii.
        width: extent along y, in sphere radii.
        length: extent of the slab behind the edge, in sphere radii.
    """
    if facing not in (1, -1):
        raise ValueError(f"facing must be +1 or -1, got {facing!r}")
    cx = edge_x - facing * length / 2.0
    slab = Box(center=(cx, 0.0, -radius), half=(length / 2.0, width / 2.0, radius))
    cyl = Cylinder(center=(edge_x, 0.0, -radius), radius=radius, half_length=width / 2.0, axis="y")
    # the plane goes on behind: a second slab, so robots added behind a long structure still
    # find ground (kept apart from the first so the geometry near the edge stays as it is)
    far = Box(center=(edge_x - facing * (length + BEHIND / 2.0), 0.0, -radius),
              half=(BEHIND / 2.0, width / 2.0, radius))
    return (slab, cyl, far)
