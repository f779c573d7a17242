"""Media benchmarks: rendering frames (``render``) and writing videos (``video``)."""
from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from ...core.kinematics import flat_pose
from .common import median_time, section


@section("render")
def bench_render(args: argparse.Namespace) -> dict:
    """Frame time (TinyRenderer, one core) with a random pile of frozen robots and a climber.

    ``frame`` is ``frames.render_frame`` with a caption and a following camera
    after ``recolor`` of every robot (what a time-lapse frame costs);
    ``frame+shadow`` adds TinyRenderer's shadow pass; ``encode`` is the
    VideoWriter's wall time per frame (x264 runs in its own process).
    """
    from ...core import piles
    from ...core.env import Environment, Plane
    from ...media.camera import Camera, CameraSpec
    from ...media.frames import color_climber, recolor, render_frame, scene_points
    from ...media.video import VideoWriter
    from ...sim.world import World

    n, (w, h) = args.render_robots, args.render_size
    repeats = max(args.repeats, 5)
    rows = []
    with World(Environment((Plane(),))) as world:
        for pose in piles.random_pile(n, np.random.default_rng(0)):
            world.add_frozen(pose)
        climber = world.load_robot(flat_pose([8.0, 0.0], 0.0))
        color_climber(world, climber)
        pts = scene_points(world, climber)
        values = np.arange(n) % 6
        print(f"{'case':>13} {'robots':>7} {'size':>9} {'median ms':>10} {'min ms':>8}")
        for case, shadow in (("frame", False), ("frame+shadow", True)):
            cam = Camera(CameraSpec(width=w, height=h, shadow=shadow))

            def frame(cam=cam):
                recolor(world, values, 5)
                return render_frame(world, pts, cam, caption=f"n={n}  F=10 B=3 J=5  peak stress 12.3")

            img = frame()  # warm up
            med, times = median_time(frame, repeats)
            rows.append({"case": case, "robots": n, "size": [w, h], "median_s": med, "min_s": min(times),
                         "repeats": len(times)})
            print(f"{case:>13} {n:>7} {f'{w}x{h}':>9} {1e3 * med:>10.1f} {1e3 * min(times):>8.1f}")
    with tempfile.TemporaryDirectory() as tmp:
        frames = 60
        t0 = time.perf_counter()
        with VideoWriter(Path(tmp) / "bench.mp4", size=(w, h)) as video:
            for k in range(frames):
                video.write(np.roll(img, 4 * k, axis=1))
        enc = (time.perf_counter() - t0) / frames
    rows.append({"case": "encode", "robots": n, "size": [w, h], "median_s": enc, "min_s": enc, "repeats": frames})
    print(f"{'encode':>13} {n:>7} {f'{w}x{h}':>9} {1e3 * enc:>10.1f} {'':>8}  (mean of {frames} frames)")
    return {"scene": f"piles.random_pile({n}, seed 0) on a plane, climber on the floor", "rows": rows}


@section("video")
def bench_video(args: argparse.Namespace) -> dict:
    """The wall time ``--video`` adds to a 30-robot tower (same seed, with and without)."""
    from ...core import config
    from ...media.recording import BuildRecorder
    from ...sim import build

    sc = config.get("tower").with_overrides(robots=30, seed=0)
    plain, video = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(args.video_repeats):
            t0 = time.perf_counter()
            build.run(sc)
            plain.append(time.perf_counter() - t0)
            rec = BuildRecorder(video=Path(tmp) / f"t{r}.mp4", scenario=sc)
            t0 = time.perf_counter()
            res = build.run(sc, on_flip=rec.on_flip, on_robot=rec.on_robot, visual=True)
            rec.close(res)
            video.append(time.perf_counter() - t0)
            frames = rec.writer.frames
    p, v = statistics.median(plain), statistics.median(video)
    print(f"30-robot tower: {p:.2f} s without video, {v:.2f} s with ({frames} frames); "
          f"video adds {v - p:.2f} s = {(v - p) / p:.2f}x the run (target <= 1x)")
    print(f"frame size {rec.spec.width}x{rec.spec.height}, {rec.tl.max_frames_per_robot} climbing frame(s) "
          f"and {rec.tl.hold_frames_on_join} join frame(s) per robot")
    return {"plain_s": plain, "video_s": video, "frames": frames, "added_ratio": (v - p) / p}
