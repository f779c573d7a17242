"""Rendering: cameras, colors, frames, browser-playable MP4, the time-lapse, snapshots.

Cameras that frame the scene, colors that explain, MP4 (H.264, yuv420p,
faststart) written atomically, the time-lapse frame count, and PNG
snapshots. Small images keep the file fast; sizes in pixels, positions
in sphere radii.
"""
from __future__ import annotations

import dataclasses

import cv2
import imageio_ffmpeg
import numpy as np
import pytest

from rb_bullet.core import piles
from rb_bullet.core.env import Environment, Plane
from rb_bullet.core.kinematics import flat_pose
from rb_bullet.media.camera import Camera, CameraSpec, fit_distance, fit_view
from rb_bullet.media.colors import CLIMBER_COLOR, COLORMAPS, NEUTRAL, color_for
from rb_bullet.media.frames import Legend, color_climber, load_egl, recolor, render_frame, scene_points, snapshot
from rb_bullet.media.video import TimeLapse, VideoWriter, expected_frames, ffmpeg_info, probe_video
from rb_bullet.sim.world import World

W, H = 160, 120


@pytest.fixture(scope="module")
def scene():
    """A pile of 20 robots (all recruit value J = 5) and a climber on the floor beside it."""
    world = World(Environment((Plane(),)))
    for pose in piles.random_pile(20, np.random.default_rng(0)):
        world.add_frozen(pose)
    climber = world.load_robot(flat_pose([8.0, 0.0], 0.0))
    color_climber(world, climber)
    recolor(world, [5] * 20, 5)
    yield world, climber
    world.close()


@pytest.fixture(scope="module")
def empty():
    world = World(Environment((Plane(),)))
    yield world
    world.close()


def _ndc(view, proj, pts):
    """Normalized device coordinates (m, 3) of world points under Bullet's column-major matrices."""
    v, p = np.array(view).reshape(4, 4).T, np.array(proj).reshape(4, 4).T
    h = np.c_[pts, np.ones(len(pts))] @ (p @ v).T
    return h[:, :3] / h[:, 3:]


def _near(img, rgba, tol=60):
    """Fraction of pixels within ``tol`` (summed over channels) of the lit or shaded ``rgba``."""
    target = np.array(rgba[:3]) * 255
    d = [np.abs(img.astype(float) - k * target).sum(-1) for k in (0.6, 0.8, 1.0)]
    return float(np.mean(np.min(d, axis=0) < tol))


def test_camera_spec_rejects_bad_values():
    with pytest.raises(ValueError, match="width.*0"):
        CameraSpec(width=0)
    with pytest.raises(ValueError, match="height.*120.5"):
        CameraSpec(height=120.5)
    with pytest.raises(ValueError, match="fov"):
        CameraSpec(fov=4.0)
    with pytest.raises(ValueError, match="distance"):
        CameraSpec(distance=-1.0)
    with pytest.raises(ValueError, match="target"):
        CameraSpec(target=(1.0, 2.0))
    with pytest.raises(ValueError, match="target.*'top'"):
        CameraSpec(target="top")
    with pytest.raises(ValueError, match="distance.*'far'"):
        CameraSpec(distance="far")
    assert CameraSpec(target=[1, 2, 3]).target == (1.0, 2.0, 3.0)
    assert CameraSpec(distance="auto", target="auto") == CameraSpec()


def test_frame_shows_the_robots(scene, empty):
    world, climber = scene
    pts = scene_points(world, climber)
    assert pts.shape == (63, 3)
    cam = Camera(CameraSpec(width=W, height=H))
    img = render_frame(world, pts, cam)
    assert img.shape == (H, W, 3) and img.dtype == np.uint8
    assert img.std() > 20
    # robots in the recruit color and the climber in its own color are both on screen
    assert _near(img, color_for(5, 5)) > 0.05
    assert _near(img, CLIMBER_COLOR) > 0.002
    # the same fixed view of an empty world differs clearly
    fixed = CameraSpec(width=W, height=H, target=tuple(cam.target), distance=cam.distance)
    bare = render_frame(empty, pts, fixed)
    again = render_frame(world, pts, fixed)
    assert np.abs(again.astype(int) - bare).mean() > 15
    assert np.abs(again.astype(int) - img).mean() < 1  # a fixed spec at the fitted view is that view


def test_auto_camera_frames_every_sphere(scene):
    world, climber = scene
    pts = scene_points(world, climber)
    cam = Camera(CameraSpec(width=W, height=H, yaw=0.3, pitch=-0.6))
    view, proj = cam.matrices(world.bc, pts)
    f, r, u = cam.spec.basis()
    # the extreme points of every sphere (center +- radius along the screen axes) are inside the frame
    rims = np.vstack([pts + s * a for a in (r, u) for s in (-1.0, 1.0)])
    ndc = _ndc(view, proj, rims)
    assert np.all(np.abs(ndc[:, :2]) <= 1.0)
    assert ndc[:, 1].min() >= -1.0 + 2 * cam.spec.reserve_bottom - 1e-9  # clear of the caption band
    assert np.abs(ndc[:, :2]).max() > 0.75  # and fill most of it (margin 1.12)


def test_follow_camera_smooths_and_never_crops(scene):
    world, climber = scene
    pts = scene_points(world, climber)
    spec = CameraSpec(width=W, height=H, smoothing=0.8)
    cam = Camera(spec)
    t0 = cam.update(pts)[0].copy()
    moved = pts + [12.0, 0.0, 0.0]
    view, proj = cam.matrices(world.bc, moved)
    goal, _ = fit_view(spec, moved)
    np.testing.assert_allclose(cam.target, t0 + 0.2 * (goal - t0), atol=1e-9)  # a fifth of the way
    assert cam.distance >= fit_distance(spec, moved, cam.target, margin=0.5 * (1 + spec.margin)) - 1e-9
    f, r, u = spec.basis()
    rims = np.vstack([moved + s * a for a in (r, u) for s in (-1.0, 1.0)])
    assert np.all(np.abs(_ndc(view, proj, rims)[:, :2]) <= 1.0)  # lagging, yet nothing leaves the frame
    # a fixed camera keeps its first view
    still = Camera(CameraSpec(width=W, height=H, follow=False))
    a = still.update(pts)[0].copy()
    np.testing.assert_array_equal(still.update(moved)[0], a)


def test_caption_and_legend_are_drawn(scene):
    world, climber = scene
    spec = CameraSpec(width=320, height=240)
    pts = scene_points(world, climber)
    plain = render_frame(world, pts, spec)
    text = render_frame(world, pts, spec, caption="n=21  F=10 B=3 J=5  peak stress 12.3",
                               legend=Legend("recruit", 5))
    band = slice(220, 240)
    assert text[band].mean() < plain[band].mean() - 20   # the dark band
    assert (text[band] > 200).all(-1).sum() > 30          # with white text on it
    assert np.abs(text[:60, 240:].astype(int) - plain[:60, 240:]).mean() > 10  # the key, top right


def test_colors_run_from_grey_to_warm():
    assert color_for(0, 5) == NEUTRAL
    assert color_for(-1.0, 5) == NEUTRAL
    rgb = np.array([color_for(v, 5)[:3] for v in range(1, 6)])
    assert np.all(np.diff(rgb[:, 1]) < 0)        # green falls: yellow -> orange -> red
    assert np.all(rgb[:, 0] - rgb[:, 2] > 0.35)  # every positive value is warm, not grey
    np.testing.assert_allclose(color_for(5, 5)[:3], COLORMAPS["heat"][-1])
    assert color_for(50, 5) == color_for(5, 5)  # clipped
    assert color_for(2.0, 0.0) == color_for(1, 1)
    # the climber's blue is far from every value color
    lut = np.array([color_for(v, 1.0)[:3] for v in np.linspace(0, 1, 64)])
    assert np.abs(lut - CLIMBER_COLOR[:3]).sum(1).min() > 0.5
    assert color_for(1, 2, "turbo") != color_for(1, 2)
    with pytest.raises(ValueError, match="vmax"):
        color_for(1, float("nan"))
    with pytest.raises(ValueError, match="colormap 'nope'"):
        color_for(1, 2, "nope")


def test_recolor_sets_each_robot(scene):
    world, _ = scene
    values = np.arange(20) % 6
    recolor(world, values, 5)
    for i in (0, 7, 19):
        shapes = world.bc.getVisualShapeData(world.frozen_bodies[i])
        assert len(shapes) == 4
        for s in shapes:
            np.testing.assert_allclose(s[7], color_for(values[i], 5), atol=1e-6)
    recolor(world, [5] * 20, 5)
    with pytest.raises(ValueError, match=r"one value per frozen robot \(20\), got 3"):
        recolor(world, [1, 2, 3], 5)


def test_timelapse_keeps_first_last_and_caps():
    tl = TimeLapse()
    np.testing.assert_array_equal(tl.flips_kept(5), np.arange(5))
    kept = tl.flips_kept(100)
    assert len(kept) == 12 and kept[0] == 0 and kept[-1] == 99 and np.all(np.diff(kept) > 0)
    assert np.ptp(np.diff(kept)) <= 1  # evenly spaced
    assert tl.frames_for_robot(0) == 2 and tl.frames_for_robot(5) == 7 and tl.frames_for_robot(100) == 14
    three = TimeLapse(frames_per_flip=3, max_frames_per_robot=12, hold_frames_on_join=0)
    assert three.max_flips == 4 and three.frames_for_robot(50) == 12
    np.testing.assert_allclose(three.phases(), [1 / 3, 2 / 3, 1.0])
    assert TimeLapse(max_frames_per_robot=1).flips_kept(7).tolist() == [6]
    assert expected_frames([3, 20, 0, 12, 13], tl) == 5 + 14 + 2 + 14 + 14
    with pytest.raises(ValueError, match="max_frames_per_robot"):
        TimeLapse(frames_per_flip=4, max_frames_per_robot=3)
    with pytest.raises(ValueError, match="hold_frames_on_join"):
        TimeLapse(hold_frames_on_join=-1)
    with pytest.raises(ValueError, match="n_flips"):
        tl.flips_kept(-1)


def test_video_is_browser_playable_with_the_expected_frames(scene, tmp_path):
    world, climber = scene
    policy = TimeLapse(max_frames_per_robot=6, hold_frames_on_join=2)
    flips = [3, 20, 0]
    cam = Camera(CameraSpec(width=W, height=H))
    path = tmp_path / "video.mp4"
    with VideoWriter(path, fps=policy.fps, size=(W, H)) as video:
        for r, n in enumerate(flips):
            for k in policy.flips_kept(n):
                pts = scene_points(world, climber)
                video.write(render_frame(world, pts, cam, caption=f"robot {r} flip {k}"))
            video.write(render_frame(world, None, cam), repeat=policy.hold_frames_on_join)
        assert not path.exists()  # only the temp file while writing
    assert video.frames == expected_frames(flips, policy) == 3 + 2 + 6 + 2 + 0 + 2
    info = probe_video(path)
    assert info["codec"] == "h264" and info["pix_fmt"] == "yuv420p"
    assert info["size"] == (W, H) and info["fps"] == 30
    assert info["frames"] == video.frames
    assert info["faststart"]  # moov before mdat: plays while downloading
    text = ffmpeg_info(path)
    assert "h264" in text and "yuv420p" in text
    # decoded frames are the rendered scene, not blank
    gen = imageio_ffmpeg.read_frames(str(path))
    next(gen)
    decoded = [np.frombuffer(f, np.uint8).reshape(H, W, 3) for f in gen]
    assert len(decoded) == video.frames
    assert decoded[-1].std() > 20
    assert [p.name for p in tmp_path.iterdir()] == ["video.mp4"]


def test_video_rejects_odd_sizes_and_bad_frames(tmp_path):
    with pytest.raises(ValueError, match=r"even.*\(161, 120\)"):
        VideoWriter(tmp_path / "odd.mp4", size=(161, 120))
    with pytest.raises(ValueError, match="even"):
        VideoWriter(tmp_path / "odd.mp4", size=(160, 99))
    with pytest.raises(ValueError, match="fps"):
        VideoWriter(tmp_path / "v.mp4", fps=0, size=(W, H))
    with VideoWriter(tmp_path / "v.mp4", size=(W, H)) as video:
        with pytest.raises(ValueError, match=r"\(120, 160, 3\) uint8"):
            video.write(np.zeros((H, W + 2, 3), np.uint8))
        video.write(np.zeros((H, W, 3), np.uint8))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["v.mp4"]


def test_interrupted_video_leaves_no_file(tmp_path):
    path = tmp_path / "cut.mp4"
    with pytest.raises(RuntimeError, match="interrupted"):
        with VideoWriter(path, size=(W, H)) as video:
            video.write(np.full((H, W, 3), 128, np.uint8), repeat=3)
            raise RuntimeError("interrupted")
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(ValueError, match="no frames"):
        VideoWriter(path, size=(W, H)).close()
    assert list(tmp_path.iterdir()) == []


def test_snapshot_writes_a_png_of_the_asked_size(scene, tmp_path):
    world, climber = scene
    path = snapshot(world, tmp_path / "out" / "snap.png", CameraSpec(width=200, height=150),
                           "n=20", points=scene_points(world, climber))
    img = cv2.imread(str(path))
    assert img is not None and img.shape == (150, 200, 3) and img.std() > 20
    assert [p.name for p in path.parent.iterdir()] == ["snap.png"]


def test_egl_request_falls_back_or_renders(scene):
    """Without the plugin loaded first, egl=True is TinyRenderer's frame; with it, the robots are drawn."""
    world, climber = scene
    pts = scene_points(world, climber)
    spec = CameraSpec(width=W, height=H, target=(0.0, 0.0, 5.0), distance=30.0)
    tiny = render_frame(world, pts, spec)
    assert not load_egl(world.bc)  # bodies exist already: refused
    np.testing.assert_array_equal(render_frame(world, pts, dataclasses.replace(spec, egl=True)),
                                  tiny)
    with World(Environment()) as bare:
        if not load_egl(bare.bc):
            pytest.skip("no EGL on this machine")
        bare.add_frozen(flat_pose([0.0, 0.0], 0.0), color=color_for(5, 5))
        img = render_frame(bare, None, CameraSpec(width=W, height=H, egl=True))
    assert img.shape == (H, W, 3) and _near(img, color_for(5, 5)) > 0.05
