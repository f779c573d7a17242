"""Benchmarks: named sections that print their figures and write a JSON report.

    python tools/bench.py              # every registered section
    python tools/bench.py fem          # one section (several may be named)
    python tools/bench.py fem --report out.json

A section is a function ``(args) -> dict`` registered in ``SECTIONS`` with
``@section("name")``; it prints its figures and returns them for the report
(``bench_report.json`` in the current folder unless ``--report`` says
otherwise). Wall times are medians of repeated runs on this machine; compare
figures only between runs on the same machine.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path
from typing import Callable

# figures are for one core: keep BLAS from spreading over several
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # run from a checkout

from rb_bullet.robot import ARM  # noqa: E402
from rb_bullet.kinematics import flat_pose  # noqa: E402
from rb_bullet.structure import Structure, bond_touching  # noqa: E402

SECTIONS: dict[str, Callable[[argparse.Namespace], dict]] = {}


def section(name: str):
    """Register a benchmark section under ``name``."""
    def register(fn):
        SECTIONS[name] = fn
        return fn
    return register


def tower_structure(n_robots: int, slope: float = 0.5) -> Structure:
    """A deterministic conical pile of ``n_robots`` flat robots, bonded where spheres touch.

    Each layer is a honeycomb of robots whose touching spheres are 2 apart
    (alternate robots turned by 60 degrees); layers are 2 apart in z, sphere
    above sphere, the ground layer's spheres resting on z = 0. A site is
    filled in the order of ``radius + slope * height``, so the pile is a cone
    (radius shrinking by ``slope`` per unit of height) and every robot stands
    on the one below it.
    """
    d = 2.0 + 2.0 * ARM                     # center spacing of touching robots
    a1, a2 = d * np.array([1.5, np.sqrt(3) / 2]), d * np.array([0.0, np.sqrt(3)])
    k = int(np.sqrt(n_robots)) + 3
    ij = np.stack(np.meshgrid(np.arange(-k, k + 1), np.arange(-k, k + 1)), -1).reshape(-1, 2)
    up = ij[:, :1] * a1 + ij[:, 1:] * a2
    xy = np.concatenate([up, up + [d, 0.0]])
    yaw = np.repeat([0.0, np.pi / 3], len(up))
    layers = int(np.ceil(n_robots / 3)) + 1
    z = 1.0 + 2.0 * np.arange(layers)
    key = np.linalg.norm(xy - [d / 2, 0.0], axis=1)[None, :] + slope * z[:, None]
    order = np.lexsort((np.arange(key.size), key.ravel()))[:n_robots]
    s = Structure()
    for layer, site in zip(*np.divmod(order, len(xy))):
        pose = flat_pose(xy[site], yaw[site], z[layer])
        s.add_robot(pose.p, pose.spheres())
    bond_touching(s, ground_z=0.0)
    return s


def _median_time(fn, repeats: int) -> tuple[float, list[float]]:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), times


def _maxrss() -> int | None:
    """Peak resident size of this process so far, in bytes (None where unknown)."""
    try:
        import resource
    except ImportError:
        return None
    scale = 1 if sys.platform == "darwin" else 1024  # macOS reports bytes, Linux KiB
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * scale


@section("fem")
def bench_fem(args: argparse.Namespace) -> dict:
    """Truss assemble+solve: median wall time and peak traced memory vs robots.

    tracemalloc sees numpy's arrays but not SuperLU's own allocations (the
    factors); ``maxrss_bytes`` (the process's peak resident size so far) is
    given beside it for that reason.
    """
    from rb_bullet import truss

    rows = []
    print(f"{'robots':>7} {'bonds':>6} {'dofs':>7} {'median ms':>10} {'min ms':>8} {'traced MiB':>10} "
          f"{'maxrss MiB':>10}")
    for n in args.fem_sizes:
        s = tower_structure(n, slope=args.fem_slope)
        truss.solve(s)  # warm up (imports, caches)
        med, times = _median_time(lambda: truss.solve(s), args.repeats)
        tracemalloc.start()
        truss.solve(s)
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        row = {"robots": n, "bonds": len(s.bonds), "dofs": 48 * int(s.connected_to_env().sum()),
               "median_s": med, "min_s": min(times), "repeats": len(times), "peak_bytes": peak,
               "maxrss_bytes": _maxrss(), "height": float(s.spheres[..., 2].max() + 1.0)}
        rows.append(row)
        rss = f"{row['maxrss_bytes'] / 2**20:.0f}" if row["maxrss_bytes"] else "-"
        print(f"{n:>7} {row['bonds']:>6} {row['dofs']:>7} {1e3 * med:>10.1f} "
              f"{1e3 * min(times):>8.1f} {peak / 2**20:>10.1f} {rss:>10}")
    return {"structure": f"tower_structure (conical honeycomb pile, slope {args.fem_slope})", "rows": rows}


@section("render")
def bench_render(args: argparse.Namespace) -> dict:
    """Frame time (TinyRenderer, one core) with a random pile of frozen robots and a climber.

    ``frame`` is ``render.render_frame`` with a caption and a following camera
    after ``recolor`` of every robot (what a time-lapse frame costs);
    ``frame+shadow`` adds TinyRenderer's shadow pass; ``encode`` is the
    VideoWriter's wall time per frame (x264 runs in its own process).
    """
    from rb_bullet import piles, render
    from rb_bullet.env import Environment, Plane
    from rb_bullet.kinematics import flat_pose
    from rb_bullet.world import World

    n, (w, h) = args.render_robots, args.render_size
    repeats = max(args.repeats, 5)
    rows = []
    with World(Environment((Plane(),))) as world:
        for pose in piles.random_pile(n, np.random.default_rng(0)):
            world.add_frozen(pose)
        climber = world.load_robot(flat_pose([8.0, 0.0], 0.0))
        render.color_climber(world, climber)
        pts = render.scene_points(world, climber)
        values = np.arange(n) % 6
        print(f"{'case':>13} {'robots':>7} {'size':>9} {'median ms':>10} {'min ms':>8}")
        for case, shadow in (("frame", False), ("frame+shadow", True)):
            cam = render.Camera(render.CameraSpec(width=w, height=h, shadow=shadow))

            def frame():
                render.recolor(world, values, 5)
                return render.render_frame(world, pts, cam, caption=f"n={n}  F=10 B=3 J=5  peak stress 12.3")

            img = frame()  # warm up
            med, times = _median_time(frame, repeats)
            rows.append({"case": case, "robots": n, "size": [w, h], "median_s": med, "min_s": min(times),
                         "repeats": len(times)})
            print(f"{case:>13} {n:>7} {f'{w}x{h}':>9} {1e3 * med:>10.1f} {1e3 * min(times):>8.1f}")
    with tempfile.TemporaryDirectory() as tmp:
        frames = 60
        t0 = time.perf_counter()
        with render.VideoWriter(Path(tmp) / "bench.mp4", size=(w, h)) as video:
            for k in range(frames):
                video.write(np.roll(img, 4 * k, axis=1))
        enc = (time.perf_counter() - t0) / frames
    rows.append({"case": "encode", "robots": n, "size": [w, h], "median_s": enc, "min_s": enc, "repeats": frames})
    print(f"{'encode':>13} {n:>7} {f'{w}x{h}':>9} {1e3 * enc:>10.1f} {'':>8}  (mean of {frames} frames)")
    return {"scene": f"piles.random_pile({n}, seed 0) on a plane, climber on the floor", "rows": rows}


def _write_json(path: Path, data: dict) -> None:
    """Write atomically: a temp file beside ``path``, then rename."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name, suffix=".tmp")
    with os.fdopen(fd, "w") as fh:
        json.dump(data, fh, indent=2)
    os.replace(tmp, path)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("sections", nargs="*", help=f"sections to run (default all: {', '.join(SECTIONS)})")
    parser.add_argument("--report", type=Path, default=Path("bench_report.json"), help="JSON report path")
    parser.add_argument("--repeats", type=int, default=7, help="timed runs per figure (median)")
    parser.add_argument("--fem-sizes", type=int, nargs="+", default=[100, 200, 500, 1000],
                        help="robot counts for the fem section")
    parser.add_argument("--fem-slope", type=float, default=0.5,
                        help="fem tower: radius lost per unit of height (smaller = taller, thinner)")
    parser.add_argument("--render-robots", type=int, default=100, help="frozen robots for the render section")
    parser.add_argument("--render-size", type=int, nargs=2, default=[640, 480], metavar=("W", "H"),
                        help="frame size for the render section (even, for the video)")
    args = parser.parse_args(argv)
    unknown = [s for s in args.sections if s not in SECTIONS]
    if unknown:
        print(f"bench.py: unknown section(s) {unknown}; choose from {sorted(SECTIONS)}", file=sys.stderr)
        return 2
    if args.repeats < 1 or any(n < 1 for n in args.fem_sizes) or not args.fem_slope > 0:
        print("bench.py: --repeats, --fem-sizes and --fem-slope must be positive", file=sys.stderr)
        return 2
    if args.render_robots < 1 or min(args.render_size) < 2 or any(v % 2 for v in args.render_size):
        print("bench.py: --render-robots must be positive and --render-size even", file=sys.stderr)
        return 2
    report = {"machine": {"python": platform.python_version(), "platform": platform.platform(),
                          "cpus": os.cpu_count(), "numpy": np.__version__},
              "sections": {}}
    for name in args.sections or list(SECTIONS):
        print(f"== {name}")
        report["sections"][name] = SECTIONS[name](args)
    _write_json(args.report, report)
    print(f"report: {args.report}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
