"""Environment geometry as engine-free primitives.

The same primitives describe the world to flip prediction (signed distances,
closest points) and to Bullet (``sim.world`` turns each into a static
collision shape), so what is predicted is what Bullet collides with.

Units: sphere radii. The solid is on the negative side of each signed
distance; a robot sphere (radius 1) touches a primitive when the signed
distance of its center is 1.
"""
from __future__ import annotations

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


Primitive = Union[Plane, Box, Cylinder]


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
