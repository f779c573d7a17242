"""Frames of a lattice replay: an MP4 and/or PNG stills of the modules pivoting.

``CubeRecorder.frame`` is ``sim.cube_replay.replay``'s ``on_frame``: it renders the
world (``media.frames.render_frame``, a following ``Camera``) and writes the
frame to a ``VideoWriter`` and/or a numbered PNG. ``record_replay`` runs a
replay with one. It does not run the simulation itself.

As the other recorders do, a media failure never costs the replay: the
first one is kept in ``error`` and recording stops.

Units: positions in sphere radii.
"""
from __future__ import annotations

from pathlib import Path

from ..sim import cube_replay
from .camera import Camera, CameraSpec
from .frames import render_frame, write_image
from .recording import FrameRecorder, _why
from .video import VideoWriter


class CubeRecorder(FrameRecorder):
    """An MP4 and/or a PNG per frame of a lattice replay.

    Args:
        video: path of the MP4 (None: no video).
        snap_dir: folder for the stills ``frame_0001.png``, ... (None: none).
        size: frame size (width, height), even.
        fps: the video's frames per second.
        camera: the camera (default: ``CameraSpec`` of ``size``).
        extent: points (m, 3) the view frames once and holds (``sim.cube_replay.run_points``: the
            whole run, so nothing leaves the picture and the view does not jump); None follows
            the modules in sight (smoothed).
    """

    def __init__(self, video=None, snap_dir=None, size=(640, 480), fps: float = 24,
                 camera: CameraSpec | None = None, extent=None):
        self.spec = camera or CameraSpec(width=size[0], height=size[1], follow=extent is None)
        self.camera = Camera(self.spec)
        if extent is not None and len(extent):
            self.camera.fix(extent)
        self.snap_dir = Path(snap_dir) if snap_dir else None
        self.video_path = Path(video) if video else None
        self.writer = VideoWriter(video, fps=fps, size=(self.spec.width, self.spec.height)) if video else None
        self.count = 0
        self.error: str | None = None

    def frame(self, world, points, caption: str | None = None) -> None:
        """Render ``world`` framing ``points`` (m, 3) with ``caption``; write the frame (never raises)."""
        if self.error is not None:
            return
        try:
            img = render_frame(world, points, self.camera, caption)
            self.count += 1
            if self.snap_dir is not None:
                self.snap_dir.mkdir(parents=True, exist_ok=True)
                write_image(self.snap_dir / f"frame_{self.count:04d}.png", img)
            if self.writer is not None:
                self.writer.write(img)
        except Exception as e:  # noqa: BLE001 - a media failure must not stop the replay
            self.error = f"{'--snapshots' if self.snap_dir is not None else '--video'}: {_why(e)}"
            self.abort()



def record_replay(env, modules, video=None, snap_dir=None, size=(640, 480), fps: float = 24,
                  frame_every: int = 4, max_frames: int | None = None, **replay_args):
    """``sim.cube_replay.replay`` with its frames written: the video shows the modules pivoting.

    The camera frames the whole run once (``sim.cube_replay.run_points``) and holds.

    Args:
        env, modules: as ``sim.cube_replay.replay``.
        video: path of the MP4 (None: none).
        snap_dir: folder of the PNG stills (None: none).
        size: frame size (width, height), even.
        fps: the video's frames per second.
        frame_every: sim steps between two frames.
        max_frames: with it, ``frame_every`` is raised until the replay has at most this many frames
            (``sim.cube_replay.frame_every_for``; a frame at each pivot's start and end and at each
            freeze are always drawn).
        **replay_args: ``origin``, ``frozen``, ``exe``, ``world``, passed on.

    Returns:
        ``(ReplayResult, errors)``: the replay's result and the media errors (one line each; empty when none).
    """
    modules = cube_replay._paths(modules)
    if max_frames is not None:
        frame_every = cube_replay.frame_every_for(modules, max_frames, replay_args.get("exe"), frame_every)
    extent = cube_replay.run_points(modules, replay_args.get("origin", cube_replay.ORIGIN),
                                    replay_args.get("frozen", ()))
    rec = CubeRecorder(video, snap_dir, size, fps, extent=extent)
    try:
        result = cube_replay.replay(env, modules, on_frame=rec.frame, frame_every=frame_every, **replay_args)
    except BaseException:
        rec.abort()
        raise
    return result, rec.finish()
