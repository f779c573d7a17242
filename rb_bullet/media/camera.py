"""Cameras, engine-free: what to look at (``CameraSpec``) and a view that follows (``Camera``).

``fit_view`` and ``fit_distance`` frame a set of spheres; ``Camera`` keeps
a fixed or smoothly following view and gives a Bullet client's view and
projection matrices (it is handed the client; it imports no engine).

Units: positions in sphere radii; angles in radians.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..core import robot
from ..core.checks import integer, number, vector


@dataclass(frozen=True)
class CameraSpec:
    """A camera, validated on construction.

    Args:
        width, height: image size in pixels (1..8192; even for video).
        fov: vertical field of view, radians, in (0, pi).
        yaw: azimuth of the viewing direction from +x toward +y, radians
            (pi/2 looks along +y, so +x runs to the right).
        pitch: elevation of the viewing direction, radians, in (-pi/2, pi/2);
            negative looks down.
        distance: eye-to-target distance in sphere radii; None (or "auto") fits the points.
        target: point looked at (3,), sphere radii; None (or "auto") fits the points.
        follow: refit (smoothed) at every frame; False fits once, then stays.
        margin: the points fill 1/margin of the half-frame (>= 1).
        reserve_bottom: fraction of the height kept clear at the bottom for
            the caption band when fitting, in [0, 0.5).
        smoothing: fraction of the previous target/distance kept per frame
            when following, in [0, 1) (0: no smoothing).
        shadow: TinyRenderer's shadow pass (its shadow map looks at the world
            origin through the camera's projection, so what it shows varies
            with the scene; off by default).
        egl: render with PyBullet's EGL plugin when ``load_egl`` loaded it into
            the world's client; TinyRenderer otherwise (logged once).
    """

    width: int = 640
    height: int = 480
    fov: float = math.radians(40.0)
    yaw: float = math.pi / 2 - 0.45
    pitch: float = -0.40
    distance: float | str | None = None
    target: tuple | str | None = None
    follow: bool = True
    margin: float = 1.12
    reserve_bottom: float = 0.07
    smoothing: float = 0.8
    shadow: bool = False
    egl: bool = False

    def __post_init__(self):
        for name in ("distance", "target"):  # "auto" is None
            if isinstance(getattr(self, name), str) and getattr(self, name) == "auto":
                object.__setattr__(self, name, None)
        for name in ("width", "height"):  # pixels
            object.__setattr__(self, name, integer(getattr(self, name), f"camera {name}", lo=1, hi=8192))
        number(self.fov, "camera fov", lo=0.0, hi=math.pi, lo_open=True, hi_open=True)
        number(self.pitch, "camera pitch", lo=-math.pi / 2, hi=math.pi / 2, lo_open=True, hi_open=True)
        number(self.yaw, "camera yaw")
        if self.distance is not None:
            number(self.distance, "camera distance", lo=0.0, lo_open=True)
        if self.target is not None:
            t = vector(self.target, (3,), "camera target")
            object.__setattr__(self, "target", tuple(float(x) for x in t))
        number(self.margin, "camera margin", lo=1.0)
        number(self.reserve_bottom, "camera reserve_bottom", lo=0.0, hi=0.5, hi_open=True)
        number(self.smoothing, "camera smoothing", lo=0.0, hi=1.0, hi_open=True)

    @property
    def aspect(self) -> float:
        """Width over height."""
        return self.width / self.height

    def basis(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Forward, right and up unit vectors (3,) of the view."""
        cp = math.cos(self.pitch)
        f = np.array([cp * math.cos(self.yaw), cp * math.sin(self.yaw), math.sin(self.pitch)])
        r = np.cross(f, [0.0, 0.0, 1.0])
        r /= np.linalg.norm(r)
        return f, r, np.cross(r, f)


def _windows(spec: CameraSpec, margin: float) -> list[tuple[np.ndarray, float, float]]:
    """(screen axis (3,), center, half-width) of the usable frame, in tangent units, for right and up.

    The up window leaves out the bottom ``reserve_bottom`` of the height (the caption band).
    """
    _, r, u = spec.basis()
    tv = math.tan(spec.fov / 2)
    b = spec.reserve_bottom
    return [(r, 0.0, tv * spec.aspect / margin), (u, b * tv, (1.0 - b) * tv / margin)]


def fit_distance(spec: CameraSpec, points: np.ndarray, target, margin: float | None = None) -> float:
    """Smallest eye distance from ``target`` at which every sphere (radius 1) at ``points`` (m, 3) is in view."""
    f = spec.basis()[0]
    rel = np.asarray(points, dtype=float).reshape(-1, 3) - np.asarray(target, dtype=float)
    depth = rel @ f
    R = robot.SPHERE_RADIUS
    need = 2.0 * R
    for axis, c, hh in _windows(spec, spec.margin if margin is None else margin):
        x = rel @ axis
        # a sphere clears a side plane of slope k when (d + z) * k >= x + R * sqrt(1 + k^2)
        hi, lo = hh + c, hh - c
        need = max(need, float(np.max((x + R * math.hypot(1, hi)) / hi - depth)),
                   float(np.max((R * math.hypot(1, lo) - x) / lo - depth)))
    return need


def fit_view(spec: CameraSpec, points: np.ndarray) -> tuple[np.ndarray, float]:
    """Target (3,) and distance framing the spheres at ``points`` (m, 3), honoring the spec's fixed fields."""
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    if len(pts) == 0:
        t = np.array(spec.target if spec.target is not None else (0.0, 0.0, robot.SPHERE_RADIUS))
        return t, spec.distance or 12.0
    if spec.target is not None:
        t = np.array(spec.target)
        return t, spec.distance or fit_distance(spec, pts, t)
    f = spec.basis()[0]
    t = 0.5 * (pts.min(0) + pts.max(0))
    for _ in range(3):  # center the projected extents in the usable window (perspective moves them)
        d = spec.distance or fit_distance(spec, pts, t)
        rel = pts - (t - d * f)
        depth = np.maximum(rel @ f, 1e-6)
        shift = np.zeros(3)
        for axis, c, _ in _windows(spec, spec.margin):
            s = rel @ axis / depth
            lo, hi = np.min(s - robot.SPHERE_RADIUS / depth), np.max(s + robot.SPHERE_RADIUS / depth)
            shift += (0.5 * (lo + hi) - c) * d * axis
        t = t + shift
    return t, spec.distance or fit_distance(spec, pts, t)


class Camera:
    """A ``CameraSpec`` with the state of its view: fitted once (fixed) or followed with smoothing.

    A following camera moves its target and distance a fraction
    ``1 - smoothing`` toward the fit at each frame (pulling back at least
    twice as fast as it closes in), and never closer than the distance that
    keeps every point in view with half the margin, so the video neither
    jitters nor crops.
    """

    def __init__(self, spec: CameraSpec | None = None):
        self.spec = spec or CameraSpec()
        self.target: np.ndarray | None = None
        self.distance: float | None = None

    def reset(self) -> None:
        """Forget the view: the next ``update`` fits afresh."""
        self.target, self.distance = None, None

    def fix(self, points: np.ndarray) -> None:
        """Frame ``points`` (m, 3) now (e.g. the final structure) and hold that view."""
        self.target, self.distance = fit_view(self.spec, points)

    def update(self, points: np.ndarray) -> tuple[np.ndarray, float]:
        """Advance the view to frame ``points`` (m, 3); returns target (3,) and distance."""
        if self.target is None:
            self.fix(points)
        elif self.spec.follow:
            goal_t, goal_d = fit_view(self.spec, points)
            a = 1.0 - self.spec.smoothing
            self.target = self.target + a * (goal_t - self.target)
            ad = a if goal_d < self.distance else min(1.0, 2.0 * a)
            self.distance += ad * (goal_d - self.distance)
            if self.spec.distance is None and len(points):
                # never closer than a fit with half the margin: a lagging target cannot crop
                room = 0.5 * (1.0 + self.spec.margin)
                self.distance = max(self.distance, fit_distance(self.spec, points, self.target, margin=room))
        return self.target, self.distance

    def matrices(self, bc, points: np.ndarray) -> tuple[list, list]:
        """Bullet view and projection matrices after ``update(points)``."""
        t, d = self.update(points)
        f, _, u = self.spec.basis()
        eye = t - d * f
        view = bc.computeViewMatrix(eye.tolist(), t.tolist(), u.tolist())
        pts = np.asarray(points, dtype=float).reshape(-1, 3)
        reach = float(np.max(np.linalg.norm(pts - eye, axis=1))) if len(pts) else d
        proj = bc.computeProjectionMatrixFOV(math.degrees(self.spec.fov), self.spec.aspect,
                                             max(0.05, 0.05 * d), reach + d + 200.0)
        return view, proj
