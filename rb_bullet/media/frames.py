"""Frames of a Bullet world: recoloring, rendering with a camera, captions, legends, stills.

``render_frame`` and ``snapshot`` render with TinyRenderer in DIRECT mode
(EGL on request, ``load_egl``); ``recolor`` and ``color_climber`` paint the
world's robots (``media.colors``); ``draw_caption`` and ``Legend`` annotate
an image. It does not run the simulation: callers pass a ``sim.world.World``
and the points to frame (``media.camera``).

Units: positions in sphere radii.
"""
from __future__ import annotations

import importlib.util
import logging
import weakref
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from ..core import robot
from ..core.atomic import atomic_write
from ..core.checks import integer, number
from ..core.output import IMAGE_SUFFIXES
from ..sim.world import pb  # world imports pybullet with its C banner silenced
from .camera import Camera, CameraSpec
from .colors import CLIMBER_COLOR, _lut, color_for

log = logging.getLogger(__name__)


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
        world: a ``sim.world.World``.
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
        integer(self.steps, "Legend.steps", lo=1)
        number(self.vmax, "Legend.vmax", lo=0.0)

    def draw(self, img: np.ndarray) -> np.ndarray:
        """Draw the key into ``img`` (H, W, 3) uint8, in place; returns it."""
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


def write_image(path, img: np.ndarray) -> Path:
    """Write ``img`` (H, W, 3) uint8 RGB at ``path`` atomically, in the format its extension names.

    ``.png`` or ``.jpg``/``.jpeg`` (``core.output.IMAGE_SUFFIXES``); another
    extension is a ValueError (nothing is written).
    """
    path = Path(path)
    ext = path.suffix.lower()
    if ext not in IMAGE_SUFFIXES:
        raise ValueError(f"an image must be {', '.join(IMAGE_SUFFIXES)}, got {path.name}")
    params = [cv2.IMWRITE_JPEG_QUALITY, 92] if ext != ".png" else []
    ok, buf = cv2.imencode(ext, np.ascontiguousarray(img[..., ::-1]), params)
    if not ok:
        raise ValueError(f"could not encode {path.name}")
    atomic_write(path, buf.tobytes())
    return path


def snapshot(world, path, camera, caption: str | None = None, points=None, legend: Legend | None = None) -> Path:
    """Render one frame and write it at ``path`` (PNG or JPEG, by its extension), atomically; returns the path."""
    path = Path(path)
    img = render_frame(world, points, camera, caption, legend)
    path.parent.mkdir(parents=True, exist_ok=True)
    return write_image(path, img)
