"""Headless cameras, explanatory colors, frames with captions, and browser-playable MP4.

Holds: ``CameraSpec`` (what to look at, validated) and ``Camera`` (a spec
plus the smoothed state of a following view); ``render_frame`` and
``snapshot`` (TinyRenderer in DIRECT mode, EGL on request); ``color_for`` /
``recolor`` (recruit value or sensed force to color); ``VideoWriter`` (H.264,
yuv420p, ``+faststart``, written atomically); ``TimeLapse`` and
``expected_frames`` (which flips get a frame, so a video's length is known in
advance). It does not run the simulation: callers pass a ``world.World``
and the points to frame.

Units: positions in sphere radii; angles in radians (the camera's too).
"""
from __future__ import annotations

import importlib.util
import logging
import math
import os
import subprocess
import tempfile
import weakref
from dataclasses import dataclass
from pathlib import Path

import cv2
import imageio_ffmpeg
import numpy as np

from ..core import robot
from ..sim.world import pb  # world imports pybullet with its C banner silenced

log = logging.getLogger(__name__)

#: Color of a robot with value 0 (not recruited, no force): a neutral grey.
NEUTRAL = (0.60, 0.62, 0.68, 1.0)
#: Color of the climbing robot: a blue outside every value colormap.
CLIMBER_COLOR = (0.12, 0.47, 0.95, 1.0)
#: Value colormaps for ``color_for``: anchors (RGB, 0..1) spread over (0, vmax].
#: "heat" runs pale yellow -> orange -> red -> dark red; the OpenCV maps are also accepted.
COLORMAPS = {"heat": ((1.00, 0.90, 0.30), (0.99, 0.60, 0.10), (0.90, 0.25, 0.08), (0.55, 0.02, 0.18))}
_CV_MAPS = {"inferno": "COLORMAP_INFERNO", "magma": "COLORMAP_MAGMA", "plasma": "COLORMAP_PLASMA",
            "viridis": "COLORMAP_VIRIDIS", "turbo": "COLORMAP_TURBO", "hot": "COLORMAP_HOT"}


# -- cameras ---------------------------------------------------------------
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
        for name in ("width", "height"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not 1 <= v <= 8192:
                raise ValueError(f"camera {name} must be an integer in 1..8192 pixels, got {v!r}")
            object.__setattr__(self, name, int(v))
        if not (0 < self.fov < math.pi):
            raise ValueError(f"camera fov must be in (0, pi) radians, got {self.fov!r}")
        if not (-math.pi / 2 < self.pitch < math.pi / 2) or not math.isfinite(self.yaw):
            raise ValueError(f"camera pitch must be in (-pi/2, pi/2) and yaw finite, got {self.pitch!r}, {self.yaw!r}")
        if self.distance is not None and not (isinstance(self.distance, (int, float, np.floating))
                                              and self.distance > 0 and math.isfinite(self.distance)):
            raise ValueError(f"camera distance must be positive or None, got {self.distance!r}")
        if self.target is not None:
            try:
                t = np.asarray(self.target, dtype=float).reshape(-1)
            except (TypeError, ValueError):
                t = np.zeros(0)
            if t.shape != (3,) or not np.all(np.isfinite(t)):
                raise ValueError(f"camera target must be three finite numbers or None, got {self.target!r}")
            object.__setattr__(self, "target", tuple(float(x) for x in t))
        if not (self.margin >= 1 and math.isfinite(self.margin)):
            raise ValueError(f"camera margin must be >= 1, got {self.margin!r}")
        if not (0 <= self.reserve_bottom < 0.5):
            raise ValueError(f"camera reserve_bottom must be in [0, 0.5), got {self.reserve_bottom!r}")
        if not (0 <= self.smoothing < 1):
            raise ValueError(f"camera smoothing must be in [0, 1), got {self.smoothing!r}")

    @property
    def aspect(self) -> float:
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


# -- colors ----------------------------------------------------------------
def _lut(cmap: str) -> np.ndarray:
    """(256, 3) RGB table in 0..1 for the value colormap ``cmap``."""
    if cmap in COLORMAPS:
        a = np.asarray(COLORMAPS[cmap], dtype=float)
        x = np.linspace(0, 1, len(a))
        s = np.linspace(0, 1, 256)
        return np.stack([np.interp(s, x, a[:, c]) for c in range(3)], axis=1)
    if cmap in _CV_MAPS:
        bgr = cv2.applyColorMap(np.arange(256, dtype=np.uint8)[None, :], getattr(cv2, _CV_MAPS[cmap]))[0]
        return bgr[:, ::-1] / 255.0
    raise ValueError(f"unknown colormap {cmap!r}; choose from {sorted(COLORMAPS) + sorted(_CV_MAPS)}")


def color_for(value: float, vmax: float, cmap: str = "heat") -> tuple[float, float, float, float]:
    """RGBA (0..1) for a robot's recruit value (0..J) or sensed force (sphere weights).

    0 (or less) is ``NEUTRAL`` grey; values in (0, vmax] run along ``cmap``
    from its first color (the smallest positive value is already clearly not
    grey) to its last (warmest); above vmax clips. vmax = 0 maps every
    positive value to the last color.
    """
    if not (vmax >= 0 and math.isfinite(vmax)):
        raise ValueError(f"vmax must be finite and >= 0, got {vmax!r}")
    lut = _lut(cmap)
    if not value > 0:
        return NEUTRAL
    t = 1.0 if vmax == 0 else min(float(value) / vmax, 1.0)
    r, g, b = lut[int(round(t * 255))]
    return (float(r), float(g), float(b), 1.0)


def recolor(world, values, vmax: float, cmap: str = "heat") -> None:
    """Recolor every frozen robot: robot i gets ``color_for(values[i], vmax, cmap)``."""
    values = np.asarray(values, dtype=float).reshape(-1)
    if len(values) != len(world.frozen_bodies):
        raise ValueError(f"recolor needs one value per frozen robot ({len(world.frozen_bodies)}), got {len(values)}")
    for i, v in enumerate(values):
        world.set_robot_color(i, color_for(v, vmax, cmap))


def color_climber(world, body: int, rgba=CLIMBER_COLOR) -> None:
    """Paint the climbing multibody's spheres ``rgba`` (its center keeps the URDF's dark grey)."""
    for k in range(robot.N_SPHERES):
        world.bc.changeVisualShape(body, robot.sphere_link(k), rgbaColor=list(rgba))


def scene_points(world, climber: int | None = None) -> np.ndarray:
    """Points to frame (m, 3): every frozen sphere center, plus the climber's spheres when given."""
    pts = world.frozen_spheres()[0]
    if climber is not None:
        pts = np.vstack([pts, world.sphere_centers(climber)])
    return pts


# -- frames ----------------------------------------------------------------
_EGL: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()  # BulletClient -> EGL plugin loaded
_EGL_WARNED: "weakref.WeakSet" = weakref.WeakSet()


def load_egl(bc) -> bool:
    """Load PyBullet's EGL renderer plugin into client ``bc``; True when it loaded.

    Call it before any body is created: the plugin draws only the bodies
    added after it was loaded (``World`` builds its environment at
    construction, so this needs a hook there). Frames asked with
    ``egl=True`` from a client without it fall back to TinyRenderer.
    """
    if bc not in _EGL:
        ok = False
        if bc.getNumBodies() > 0:
            log.warning("EGL plugin not loaded: client already has %d bodies it would not draw", bc.getNumBodies())
        else:
            try:
                spec = importlib.util.find_spec("eglRenderer")
                if spec is not None and spec.origin:
                    ok = bc.loadPlugin(spec.origin, "_eglRendererPlugin") >= 0
            except pb.error as exc:  # pragma: no cover - depends on the machine's drivers
                log.warning("EGL plugin failed to load (%s)", exc)
        _EGL[bc] = ok
    return _EGL[bc]


def _renderer(world, spec: CameraSpec) -> int:
    if not spec.egl:
        return pb.ER_TINY_RENDERER
    if _EGL.get(world.bc, False):
        return pb.ER_BULLET_HARDWARE_OPENGL
    if world.bc not in _EGL_WARNED:
        log.warning("egl=True but the EGL plugin was not loaded before the bodies (render.load_egl); "
                    "using TinyRenderer")
        _EGL_WARNED.add(world.bc)
    return pb.ER_TINY_RENDERER


def render_frame(world, points, camera, caption: str | None = None, legend: "Legend | None" = None) -> np.ndarray:
    """Render the world to an RGB image (H, W, 3) uint8.

    Args:
        world: a ``world.World``.
        points: (m, 3) sphere centers to frame (``scene_points``), in sphere radii;
            None frames the frozen robots.
        camera: a ``Camera`` (keeps its follow state between frames) or a
            ``CameraSpec`` (fitted afresh, no smoothing).
        caption: text drawn on a translucent band at the bottom (lines split on newlines).
        legend: a color key drawn in the top-right corner.
    """
    cam = camera if isinstance(camera, Camera) else Camera(camera)
    spec = cam.spec
    pts = scene_points(world) if points is None else np.asarray(points, dtype=float).reshape(-1, 3)
    view, proj = cam.matrices(world.bc, pts)
    f, r, u = spec.basis()
    light = -f + 1.2 * u - 0.5 * r  # from behind the camera's shoulder, above: the visible side is lit
    renderer = _renderer(world, spec)
    _, _, rgba, depth, _ = world.bc.getCameraImage(
        spec.width, spec.height, view, proj, renderer=renderer, shadow=int(spec.shadow),
        lightDirection=light.tolist(), lightColor=[1, 1, 1], lightAmbientCoeff=0.45,
        lightDiffuseCoeff=0.6, lightSpecularCoeff=0.15, flags=pb.ER_NO_SEGMENTATION_MASK)
    img = np.ascontiguousarray(np.asarray(rgba, dtype=np.uint8).reshape(spec.height, spec.width, 4)[..., :3])
    sky = np.asarray(depth, dtype=np.float32).reshape(spec.height, spec.width) >= 1.0
    img[sky] = _sky(spec.height)[np.nonzero(sky)[0]]
    if legend is not None:
        legend.draw(img)
    if caption:
        draw_caption(img, caption)
    return img


def _sky(height: int) -> np.ndarray:
    """Background colors (height, 3) uint8: a pale blue-grey, lighter toward the horizon."""
    s = np.linspace(0.0, 1.0, height)[:, None]
    return ((1 - s) * np.array([196, 210, 228]) + s * np.array([236, 240, 245])).astype(np.uint8)


def draw_caption(img: np.ndarray, text: str, alpha: float = 0.55) -> np.ndarray:
    """Draw ``text`` (lines split on newlines) in white on a dark band of opacity ``alpha`` at the bottom, in place."""
    h, w = img.shape[:2]
    lines = str(text).split("\n")
    scale = max(0.35, 0.55 * h / 480)
    thick = 1 if h < 720 else 2
    (_, th), base = cv2.getTextSize("Ag", cv2.FONT_HERSHEY_SIMPLEX, scale, thick)
    step = th + base + 4
    top = max(0, h - step * len(lines) - 6)
    band = img[top:]
    band[:] = (band * (1 - alpha)).astype(np.uint8)
    for i, line in enumerate(lines):
        cv2.putText(img, line, (8, top + 4 + th + i * step), cv2.FONT_HERSHEY_SIMPLEX, scale,
                    (255, 255, 255), thick, cv2.LINE_AA)
    return img


@dataclass(frozen=True)
class Legend:
    """A color key: ``label`` over swatches 0..vmax (``steps`` + 1 of them; integer values when ``steps`` = vmax)."""

    label: str
    vmax: float
    cmap: str = "heat"
    steps: int = 5

    def __post_init__(self):
        _lut(self.cmap)
        if not (self.steps >= 1 and self.vmax >= 0):
            raise ValueError(f"legend needs steps >= 1 and vmax >= 0, got {self.steps!r}, {self.vmax!r}")

    def draw(self, img: np.ndarray) -> np.ndarray:
        h, w = img.shape[:2]
        s = max(10, h // 32)
        n = self.steps + 1
        x0, y0 = w - 8 - s * 3, 8
        cv2.rectangle(img, (x0 - 6, y0), (w - 4, y0 + s * (n + 1) + 6), (255, 255, 255), -1)
        cv2.putText(img, self.label, (x0 - 4, y0 + s - 2), cv2.FONT_HERSHEY_SIMPLEX, s / 30, (0, 0, 0), 1, cv2.LINE_AA)
        for i in range(n):
            v = self.vmax * i / self.steps
            rgb = np.array(color_for(v, self.vmax, self.cmap)[:3]) * 255
            y = y0 + s * (i + 1) + 4
            cv2.rectangle(img, (x0, y), (x0 + s, y + s - 2), tuple(int(c) for c in rgb), -1)
            txt = f"{v:.0f}" if float(v).is_integer() else f"{v:.1f}"
            cv2.putText(img, txt, (x0 + s + 4, y + s - 4), cv2.FONT_HERSHEY_SIMPLEX, s / 34, (0, 0, 0), 1, cv2.LINE_AA)
        return img


def _atomic_target(path: Path, suffix: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=suffix)
    os.close(fd)
    return Path(tmp)


def snapshot(world, path, camera, caption: str | None = None, points=None, legend: Legend | None = None) -> Path:
    """Render one frame and write it as a PNG at ``path``, atomically; returns the path."""
    path = Path(path)
    img = render_frame(world, points, camera, caption, legend)
    tmp = _atomic_target(path, ".png")
    try:
        if not cv2.imwrite(str(tmp), img[..., ::-1]):
            raise OSError(f"could not write PNG {path}")
        from ..core.output import _umask
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


# -- video -----------------------------------------------------------------
class VideoWriter:
    """An H.264 / yuv420p / ``+faststart`` MP4 that browsers play, written atomically.

    Frames go to a hidden temp file beside ``path``; ``close()`` renames it
    into place, so an interrupted run leaves no half video (``abort()``, or
    leaving the ``with`` block on an exception, deletes it instead).

    Args:
        path: the .mp4 to write.
        fps: frames per second.
        size: (width, height) in pixels; both even (yuv420p halves the chroma).
        crf: x264 constant rate factor (0..51, lower is better).
        preset: x264 preset (speed against size).
    """

    def __init__(self, path, fps: float = 30, size=(640, 480), crf: int = 23, preset: str = "veryfast"):
        size = tuple(size)
        if (len(size) != 2 or not all(isinstance(v, (int, np.integer)) and not isinstance(v, bool) for v in size)
                or min(size) < 2 or size[0] % 2 or size[1] % 2):
            raise ValueError(f"video size must be (width, height), even integers >= 2 (H.264 yuv420p), got {size!r}")
        if not (fps > 0 and math.isfinite(fps)):
            raise ValueError(f"fps must be positive, got {fps!r}")
        if not 0 <= crf <= 51:
            raise ValueError(f"crf must be in 0..51, got {crf!r}")
        self.path, self.fps, self.size = Path(path), fps, (int(size[0]), int(size[1]))
        self.frames = 0
        self._tmp = _atomic_target(self.path, ".part.mp4")
        self._gen = imageio_ffmpeg.write_frames(
            str(self._tmp), self.size, fps=fps, codec="libx264", pix_fmt_out="yuv420p", quality=None,
            macro_block_size=2, ffmpeg_log_level="error",
            output_params=["-movflags", "+faststart", "-crf", str(int(crf)), "-preset", preset, "-f", "mp4"])
        self._gen.send(None)

    def write(self, frame: np.ndarray, repeat: int = 1) -> None:
        """Append ``frame`` (H, W, 3) uint8 RGB, ``repeat`` times (holds)."""
        if self._gen is None:
            raise ValueError(f"video {self.path} is closed")
        w, h = self.size
        if frame.shape != (h, w, 3) or frame.dtype != np.uint8:
            raise ValueError(f"frame must be ({h}, {w}, 3) uint8, got {frame.shape} {frame.dtype}")
        data = np.ascontiguousarray(frame)
        for _ in range(int(repeat)):
            self._gen.send(data)
        self.frames += int(repeat)

    def close(self) -> Path:
        """Finish the file and move it into place; a video without frames is an error (no file is left)."""
        if self._gen is None:
            return self.path
        if self.frames == 0:
            self.abort()
            raise ValueError(f"no frames were written to {self.path}")
        self._gen.close()
        self._gen = None
        from ..core.output import _umask
        os.chmod(self._tmp, 0o666 & ~_umask())
        os.replace(self._tmp, self.path)
        return self.path

    def abort(self) -> None:
        """Stop and delete the partial file."""
        if self._gen is not None:
            self._gen.close()
            self._gen = None
        self._tmp.unlink(missing_ok=True)

    def __enter__(self):
        return self

    def __exit__(self, exc_type, *exc):
        if exc_type is None:
            self.close()
        else:
            self.abort()


def probe_video(path) -> dict:
    """What ffmpeg reads from a video: ``codec``, ``pix_fmt``, ``size`` (w, h), ``fps``, ``frames``, ``faststart``."""
    gen = imageio_ffmpeg.read_frames(str(path))
    meta = next(gen)
    gen.close()
    frames, _ = imageio_ffmpeg.count_frames_and_secs(str(path))
    head = Path(path).read_bytes()
    return {"codec": meta["codec"].split()[0], "pix_fmt": meta["pix_fmt"].split("(")[0].strip(),
            "size": tuple(meta["size"]), "fps": meta["fps"], "frames": frames,
            "faststart": 0 <= head.find(b"moov") < head.find(b"mdat")}


def ffmpeg_info(path) -> str:
    """The stream description ffmpeg prints for ``ffmpeg -i path`` (its stderr)."""
    cmd = [imageio_ffmpeg.get_ffmpeg_exe(), "-hide_banner", "-i", str(path)]
    return subprocess.run(cmd, capture_output=True, text=True).stderr


# -- time-lapse ------------------------------------------------------------
@dataclass(frozen=True)
class TimeLapse:
    """Which moments of a build become frames.

    A robot that made ``n`` flips gets ``frames_per_flip`` frames for each
    kept flip (``flips_kept``: all of them, or the first, the last and evenly
    spaced ones between, down to ``max_frames_per_robot // frames_per_flip``),
    then ``hold_frames_on_join`` copies of the frame after it joins (and the
    structure is recolored). So ``frames_for_robot`` is known from ``n``
    alone and a video's length from the flip counts (``expected_frames``).
    The caller records a pose per flip while the robot climbs and renders the
    kept ones once it stops (the count is not known before).
    """

    frames_per_flip: int = 1
    max_frames_per_robot: int = 12
    hold_frames_on_join: int = 2
    fps: int = 30

    def __post_init__(self):
        for name, lo in (("frames_per_flip", 1), ("max_frames_per_robot", 1), ("hold_frames_on_join", 0), ("fps", 1)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < lo:
                raise ValueError(f"TimeLapse.{name} must be an integer >= {lo}, got {v!r}")
        if self.max_frames_per_robot < self.frames_per_flip:
            raise ValueError(f"max_frames_per_robot ({self.max_frames_per_robot}) must be at least "
                             f"frames_per_flip ({self.frames_per_flip})")

    @property
    def max_flips(self) -> int:
        """Most flips of one robot that get frames."""
        return self.max_frames_per_robot // self.frames_per_flip

    def flips_kept(self, n_flips: int) -> np.ndarray:
        """Indices (k,) into a robot's ``n_flips`` flips that get frames, increasing.

        The first and the last are kept (just the last when only one is allowed).
        """
        if isinstance(n_flips, bool) or not isinstance(n_flips, (int, np.integer)) or n_flips < 0:
            raise ValueError(f"n_flips must be an integer >= 0, got {n_flips!r}")
        cap = self.max_flips
        if n_flips <= cap:
            return np.arange(n_flips)
        if cap == 1:
            return np.array([n_flips - 1])
        # spacing (n - 1) / (cap - 1) > 1, so the rounded indices are distinct
        return np.round(np.linspace(0, n_flips - 1, cap)).astype(int)

    def phases(self) -> np.ndarray:
        """Where in a kept flip its frames fall: fractions (frames_per_flip,) in (0, 1], ending at 1."""
        return np.arange(1, self.frames_per_flip + 1) / self.frames_per_flip

    def frames_for_robot(self, n_flips: int) -> int:
        """Frames a robot that made ``n_flips`` flips adds to the video."""
        return self.frames_per_flip * len(self.flips_kept(n_flips)) + self.hold_frames_on_join


def expected_frames(flips_per_robot: list[int], policy: TimeLapse) -> int:
    """Frames in a time-lapse of robots that made ``flips_per_robot`` flips each."""
    return sum(policy.frames_for_robot(n) for n in flips_per_robot)
