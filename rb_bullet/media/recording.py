"""Recording runs: time-lapse MP4s and stills of builds and of single-robot walks.

A build's video follows ``video.TimeLapse``: while a robot climbs, its pose
after every flip is recorded (cheap); when it joins, the kept flips are
rendered by posing a stand-in multibody there (the physics is not stepped
meanwhile, so the stand-in touches nothing), then the structure is recolored
by recruit value and the join frame is held. So a long build makes a short
video whose length is known from the flip counts.

Media never cost a run its data: a recorder that fails (a full disk, a
folder gone read-only) keeps the first error and records nothing more, and
the still is only rendered while the run is on (its file is written by
``finish``, after the run's own files).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..core.kinematics import matrix_to_quat
from ..core.registry import STRUCTURE_KINDS
from .camera import Camera, CameraSpec
from .frames import color_climber, recolor, render_frame, scene_points, write_image
from .video import TimeLapse, VideoWriter


def view_yaw(sc) -> float:
    """The camera's azimuth for a scenario.

    A ledge is seen from its open side (+x), so what hangs or reaches beyond
    the edge is not hidden behind the slab.
    """
    default = CameraSpec().yaw
    if sc is not None and STRUCTURE_KINDS.get(sc.structure).environment == "ledge":
        return float(np.pi - default)
    return default


def _caption(sc, n: int, peak: float) -> str:
    p = sc.params
    return f"{sc.name}  n={n}  F={p.F:g}  B={p.B:g}  J={p.J}  peak stress {peak:.1f}"


class BuildRecorder:
    """Hooks for ``sim.build.run`` that write a time-lapse MP4 and/or a final still (PNG or JPEG).

    The hooks never raise on a media failure: the first one is kept in
    ``error`` and recording stops. ``finish`` (after the run's files are
    written) closes the video and writes the still.

    Args:
        video: path of the MP4 (None: no video).
        snapshot: path of the final still, ``.png`` or ``.jpg`` (None: none).
        scenario: the scenario (for captions and the color scale J).
        size: frame size (width, height), even.
        timelapse: which flips become frames.
    """

    def __init__(self, video=None, snapshot=None, scenario=None, size=(320, 240),
                 timelapse: TimeLapse | None = None):
        self.sc = scenario
        self.tl = timelapse or TimeLapse(max_frames_per_robot=1, hold_frames_on_join=1)
        self.spec = CameraSpec(width=size[0], height=size[1], yaw=view_yaw(scenario))
        self.camera = Camera(self.spec)
        self.video_path = Path(video) if video else None
        self.writer = VideoWriter(video, fps=self.tl.fps, size=size) if video else None
        self.snapshot_path = Path(snapshot) if snapshot else None
        self.error: str | None = None
        self._still: np.ndarray | None = None
        self._poses: list = []
        # several robots climbing at once: each join's frame shows them all where they are (no replay)
        self.live = scenario is not None and (getattr(scenario, "active", None) or 1) > 1
        self._points = np.zeros((0, 3))

    def _fail(self, what: str, e: Exception) -> None:
        if self.error is None:
            self.error = f"{what}: {_why(e)}"
        if self.writer is not None:
            try:
                self.writer.abort()
            except Exception:  # noqa: BLE001 - already failing; the first error is the one reported
                pass
            self.writer = None
        self.snapshot_path = None

    def on_flip(self, climber, res, world) -> None:
        """Record the climber's pose after a flip (rendered when it joins); live, paint it as a climber."""
        if self.writer is None:
            return
        if self.live:
            try:
                color_climber(world, climber.body)
            except Exception as e:  # noqa: BLE001 - a media failure must not stop the run
                self._fail(f"--video {self.video_path}", e)
        else:
            self._poses.append(climber.pose.copy())

    def on_robot(self, res, world) -> None:
        """Recolor by recruit value and write the joined robot's frames."""
        if self.writer is None and self.snapshot_path is None:
            return
        try:
            self._on_robot(res, world)
        except Exception as e:  # noqa: BLE001 - a media failure must not stop the run
            self._fail(f"--video {self.video_path}" if self.writer is not None else "--snapshot", e)

    def _on_robot(self, res, world) -> None:
        values = np.max(res.zones, axis=1) if res.zones is not None else np.zeros(res.structure.n_robots)
        recolor(world, values, max(1, self.sc.params.J))
        if self.writer is None:
            return
        n = res.structure.n_robots
        peak = float(res.fem.peak_stress) if res.fem is not None else 0.0
        self._flips(world, n, peak)
        frame = render_frame(world, None, self.camera, _caption(self.sc, n, peak))
        self.writer.write(frame, repeat=self.tl.hold_frames_on_join)

    def _flips(self, world, n: int, peak: float) -> None:
        """Render the kept flips of the robot that joined last (the newest frozen robot), then forget them."""
        poses, self._poses = self._poses, []
        kept = self.tl.flips_kept(len(poses))
        if not len(kept):
            return
        newest = world.frozen_bodies[-1]
        bc = world.bc
        home = bc.getBasePositionAndOrientation(newest)
        bc.resetBasePositionAndOrientation(newest, [0, 0, -1e4], [0, 0, 0, 1])  # out of view
        ghost = world.load_robot(poses[kept[0]])
        color_climber(world, ghost)
        try:
            for i in kept:
                p = poses[i]
                bc.resetBasePositionAndOrientation(ghost, p.p.tolist(), matrix_to_quat(p.R))
                for j in range(6):
                    bc.resetJointState(ghost, j, float(p.q[j]))
                pts = np.vstack([world.frozen_spheres()[0][:-3], p.spheres()])
                self.writer.write(render_frame(world, pts, self.camera, _caption(self.sc, n - 1, peak)))
        finally:
            bc.removeBody(ghost)
            bc.resetBasePositionAndOrientation(newest, *home)

    def on_fall(self, res, world, bodies) -> None:
        """Frames of a collapse: before it (``bodies`` None: the climb that led to it), then during the fall."""
        if self.writer is None:
            return
        try:
            n = res.structure.n_robots
            caption = f"{self.sc.name}  n={n}  bonds broken {res.bonds_broken}  falling"
            if bodies is None:
                self._flips(world, n, float(res.fem.peak_stress) if res.fem is not None else 0.0)
                self._points = res.structure.spheres.reshape(-1, 3)  # frame the fall as the structure stood
                return
            self.writer.write(render_frame(world, self._points, self.camera, caption))
        except Exception as e:  # noqa: BLE001 - a media failure must not stop the run
            self._fail(f"--video {self.video_path}", e)

    def on_end(self, res, world) -> None:
        """Render the still of the final structure (while the world is open); ``finish`` writes it."""
        if self.snapshot_path is None:
            return
        try:
            peak = float(res.fem.peak_stress) if res.fem is not None else 0.0
            spec = CameraSpec(width=1024, height=768, yaw=view_yaw(self.sc))
            self._still = render_frame(world, None, Camera(spec),
                                              _caption(self.sc, res.structure.n_robots, peak))
        except Exception as e:  # noqa: BLE001 - a media failure must not stop the run
            self._fail(f"--snapshot {self.snapshot_path}", e)

    def finish(self) -> tuple[list[Path], list[str]]:
        """Close the video (the frames so far, if the run was cut short) and write the still.

        Returns (files written, errors as one-line messages); never raises on a media failure.
        """
        written, errors = [], [self.error] if self.error else []
        if self.writer is not None:
            try:
                if _finish(self.writer):
                    written.append(self.video_path)
            except Exception as e:  # noqa: BLE001 - reported, the run's files are already written
                errors.append(f"--video {self.video_path}: {_why(e)}")
        if self.snapshot_path is not None and self._still is not None:
            try:
                written.append(write_image(self.snapshot_path, self._still))
            except Exception as e:  # noqa: BLE001
                errors.append(f"--snapshot {self.snapshot_path}: {_why(e)}")
        return written, errors

    def close(self, res=None) -> None:
        """Finish the video and the still; a media failure raises (``finish`` reports it instead)."""
        _, errors = self.finish()
        if errors:
            raise OSError(errors[0])

    def abort(self) -> None:
        """Drop the video (no file is left) and the still."""
        if self.writer is not None:
            self.writer.abort()
            self.writer = None
        self._still = None


def _why(e: Exception) -> str:
    """An exception as a short phrase: an OSError's strerror and file, else its message."""
    if isinstance(e, OSError) and e.strerror:
        return e.strerror + (f" ({e.filename})" if e.filename else "")
    return " ".join(str(e).split()) or type(e).__name__


def _finish(writer) -> bool:
    """Close a video that has frames (True); drop one that has none (an empty MP4 is no video)."""
    if writer is None:
        return False
    if writer.frames:
        writer.close()
        return True
    writer.abort()
    return False


class FrameRecorder:
    """What a recorder of a video and stills shares: finishing and dropping its video.

    Its ``writer`` is a ``VideoWriter`` or None, ``video_path`` the MP4's path, and ``error`` its
    first media failure (one line) or None.
    """

    writer = None
    video_path = None
    error: str | None = None

    def finish(self) -> list[str]:
        """Close the video; the errors (one-line messages) of the whole recording."""
        errors = [self.error] if self.error else []
        try:
            _finish(self.writer)
        except Exception as e:  # noqa: BLE001
            errors.append(f"--video {self.video_path}: {_why(e)}")
        self.writer = None
        return errors

    def abort(self) -> None:
        """Drop the partial video (an interrupted recording); the stills written stay."""
        if self.writer is not None:
            self.writer.abort()
            self.writer = None


class GaitRecorder(FrameRecorder):
    """A PNG per flip and/or an MP4 (one frame per flip) of a single-robot walk.

    Like ``BuildRecorder``, ``frame`` never raises on a media failure: the
    first is kept in ``error`` and recording stops.
    """

    def __init__(self, snap_dir=None, video=None, size=(640, 480), fps: int = 4):
        self.snap_dir = Path(snap_dir) if snap_dir else None
        self.spec = CameraSpec(width=size[0], height=size[1])
        self.camera = Camera(self.spec)
        self.video_path = Path(video) if video else None
        self.writer = VideoWriter(video, fps=fps, size=size) if video else None
        self.count = 0
        self.error: str | None = None

    def frame(self, climber) -> None:
        """Render the walk after a flip: a PNG and/or a video frame."""
        if self.error is not None:
            return
        try:
            self._frame(climber)
        except Exception as e:  # noqa: BLE001 - a media failure must not stop the walk
            self.error = f"{'--snapshots' if self.snap_dir is not None else '--video'}: {_why(e)}"
            if self.writer is not None:
                self.writer.abort()
                self.writer = None
        self.count += 1

    def _frame(self, climber) -> None:
        w = climber.world
        color_climber(w, climber.body)
        pts = scene_points(w, climber.body)
        tr = climber.trace[-1]
        cap = f"flip {self.count + 1}: pivot {tr.pivot}, lands on {tr.partner}, {tr.sim_steps} steps"
        img = render_frame(w, pts, self.camera, cap)
        if self.snap_dir is not None:
            write_image(self.snap_dir / f"flip_{self.count + 1:03d}.png", img)
        if self.writer is not None:
            self.writer.write(img)

    def close(self, climber=None) -> None:
        """Finish the video; a media failure raises (``finish`` reports it instead)."""
        errors = self.finish()
        if errors:
            raise OSError(errors[0])
