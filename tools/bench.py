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

from rb_bullet.startup import one_blas_thread  # noqa: E402

one_blas_thread()   # figures are for one core: BLAS threads before numpy loads

import numpy as np  # noqa: E402  (after the thread settings above)

from rb_bullet.core.kinematics import flat_pose  # noqa: E402
from rb_bullet.core.robot import ARM  # noqa: E402
from rb_bullet.core.structure import Structure, bond_touching  # noqa: E402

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


def grown_towers(n_robots: int, steps: int, slope: float = 0.5) -> list[Structure]:
    """The pile of ``tower_structure(n_robots)`` as it grows, bonded where its robots touch.

    Its first ``n_robots - steps`` .. ``n_robots`` robots.
    """
    full = tower_structure(n_robots, slope=slope)
    out = []
    for m in range(max(n_robots - steps, 1), n_robots + 1):
        s = Structure()
        for c, sp in zip(full.centers[:m], full.spheres[:m]):
            s.add_robot(c, sp)
        bond_touching(s, ground_z=0.0)
        out.append(s)
    return out


@section("fem")
def bench_fem(args: argparse.Namespace) -> dict:
    """Truss assemble+solve: median wall time and peak traced memory vs robots.

    ``unknowns`` is the size of the linear system the solver solved, as it
    reports it (``TrussResult.unknowns``); ``cg its`` is the
    conjugate-gradient iterations (``-``: solved directly).
    With ``--fem-direct`` the direct solve (``method="direct"``, sparse LU)
    is timed beside it, same structures, same run. Then the growing pile
    (``--fem-grow``): the last ``--fem-grow-steps`` robots of each size join
    one by one, with a solve after each, started from zero (cold) or from the
    previous solve's result (warm, ``guess=``: its displacements and its
    preconditioner, grown and reused, or from ``truss_factor.FACTOR_FROM``
    free tetrahedra on its factor, updated, unless the factor's predicted
    fill passes ``truss_factor.FILL_MAX``; ``cg``: warm with the factor off,
    the solver below that size; ``factor``: warm with the factor kept
    whatever its fill), the four interleaved join by join; median
    and mean per solve, wall and CPU (process time: less distorted by
    others' load), the fresh preconditioners or factors built on the way
    (``rebuilt``), and how far the last warm answer is from a direct solve. The targets: 10 ms per join at 100
    robots, 100 ms at 1000.

    tracemalloc sees numpy's arrays but not SuperLU's own allocations (the
    factors); ``maxrss_bytes`` (the process's peak resident size so far) is
    given beside it for that reason.
    """
    from rb_bullet.core import truss, truss_factor

    factor_from, fill_max = truss_factor.FACTOR_FROM, truss_factor.FILL_MAX
    rows = []
    direct_head = f" {'direct ms':>10}" if args.fem_direct else ""
    print(f"{'robots':>7} {'bonds':>6} {'unknowns':>8} {'median ms':>10} {'min ms':>8} {'cg its':>6}"
          f"{direct_head} {'traced MiB':>10} {'maxrss MiB':>10}")
    for n in args.fem_sizes:
        s = tower_structure(n, slope=args.fem_slope)
        res = truss.solve(s)  # warm up (imports, caches)
        med, times = _median_time(lambda s=s: truss.solve(s), args.repeats)
        tracemalloc.start()
        truss.solve(s)
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        row = {"robots": n, "bonds": len(s.bonds), "unknowns": res.unknowns,
               "median_s": med, "min_s": min(times), "repeats": len(times), "cg_iterations": res.iterations,
               "peak_bytes": peak, "maxrss_bytes": _maxrss(), "height": float(s.spheres[..., 2].max() + 1.0)}
        direct = ""
        if args.fem_direct:
            row["direct_median_s"], _ = _median_time(lambda s=s: truss.solve(s, method="direct"), args.repeats)
            direct = f" {1e3 * row['direct_median_s']:>10.1f}"
        rows.append(row)
        rss = f"{row['maxrss_bytes'] / 2**20:.0f}" if row["maxrss_bytes"] else "-"
        its = "-" if res.iterations is None else str(res.iterations)
        print(f"{n:>7} {row['bonds']:>6} {row['unknowns']:>8} {1e3 * med:>10.1f} "
              f"{1e3 * min(times):>8.1f} {its:>6}{direct} {peak / 2**20:>10.1f} {rss:>10}")
    grow = []
    if args.fem_grow:
        print(f"growing pile, {args.fem_grow_steps} robots joining one by one (ms per join; cpu: process time):")
        print("(cg: warm, conjugate gradients as below truss_factor.FACTOR_FROM; factor: warm, the factor kept "
              f"across joins from {factor_from} free tetrahedra whatever its fill; warm: as built, the factor unless "
              f"its predicted fill passes {fill_max:g} nonzeros of L per unknown; modes interleaved join by join)")
        print(f"{'robots':>7} {'fill':>6} {'cold ms':>8} {'cold its':>8} {'cg ms':>8} {'cg cpu':>8} {'cg its':>6} "
              f"{'fac ms':>8} {'fac cpu':>8} {'fac mean':>8} "
              f"{'warm ms':>8} {'warm cpu':>8} {'mean ms':>8} {'warm its':>8} {'rebuilt':>7} {'vs direct':>10}")
    for n in args.fem_grow:
        piles = grown_towers(n, args.fem_grow_steps, slope=args.fem_slope)
        row = {"robots": n, "steps": len(piles) - 1}
        # the modes interleaved join by join: cold, warm CG (the factor kept across joins off), warm with the
        # factor whatever its fill, warm (as built)
        modes = ("cold", "cg", "factor", "warm")
        first = truss.solve(piles[0])
        prev = dict.fromkeys(modes, first)
        times, cpu, its, fresh = ({m: [] for m in modes} for _ in range(4))
        for s in piles[1:]:
            for mode in modes:
                truss_factor.FACTOR_FROM = 10 ** 12 if mode == "cg" else factor_from
                truss_factor.FILL_MAX = float("inf") if mode == "factor" else fill_max
                t0, c0 = time.perf_counter(), time.process_time()
                prev[mode] = truss.solve(s, guess=None if mode == "cold" else prev[mode])
                times[mode].append(time.perf_counter() - t0)
                cpu[mode].append(time.process_time() - c0)
                its[mode].append(prev[mode].iterations)
                kept = prev[mode].reuse
                kept = kept.cg if isinstance(kept, truss_factor.OnCG) else kept
                fresh[mode].append(kept is not None and kept.solves == 1)
        truss_factor.FACTOR_FROM, truss_factor.FILL_MAX = factor_from, fill_max
        # the factor's fill (nonzeros of L per unknown) at its last factorization, and what the warm solve chose
        lu = getattr(prev["factor"].reuse, "lu", None)
        row["factor_fill"] = None if lu is None else lu.L.nnz / lu.shape[0]
        row["warm_on"] = "factor" if isinstance(prev["warm"].reuse, truss_factor.Factored) else "cg"
        for mode in modes:
            row[f"{mode}_median_s"], row[f"{mode}_iterations"] = statistics.median(times[mode]), its[mode]
            row[f"{mode}_mean_s"] = statistics.mean(times[mode])
            row[f"{mode}_cpu_mean_s"] = statistics.mean(cpu[mode])
            row[f"{mode}_cpu_median_s"] = statistics.median(cpu[mode])
            row[f"{mode}_fresh_preconditioners"] = sum(fresh[mode])
        prev = prev["warm"]
        # the last warm answer (a reused preconditioner) against the direct solve of the same pile
        direct = truss.solve(piles[-1], method="direct")
        row["max_sensed_diff"] = float(np.abs(prev.sensed_force - direct.sensed_force).max())
        row["max_stress_diff"] = float(np.abs(prev.bond_stress - direct.bond_stress).max())
        grow.append(row)
        med_its = {m: statistics.median(i for i in row[f"{m}_iterations"] if i is not None)
                   if any(i is not None for i in row[f"{m}_iterations"]) else "-" for m in modes}
        diff = max(row["max_sensed_diff"], row["max_stress_diff"])
        fill = "-" if row["factor_fill"] is None else f"{row['factor_fill']:.0f}"
        print(f"{n:>7} {fill:>6} {1e3 * row['cold_median_s']:>8.1f} {med_its['cold']:>8} "
              f"{1e3 * row['cg_median_s']:>8.1f} {1e3 * row['cg_cpu_median_s']:>8.1f} {med_its['cg']:>6} "
              f"{1e3 * row['factor_median_s']:>8.1f} {1e3 * row['factor_cpu_median_s']:>8.1f} "
              f"{1e3 * row['factor_mean_s']:>8.1f} "
              f"{1e3 * row['warm_median_s']:>8.1f} {1e3 * row['warm_cpu_median_s']:>8.1f} "
              f"{1e3 * row['warm_mean_s']:>8.1f} {med_its['warm']:>8} {row['warm_fresh_preconditioners']:>7} "
              f"{diff:>10.1e} {row['warm_on']}")
    for n, target in ((100, 10), (1000, 100)):
        row = next((r for r in grow if r["robots"] == n), None)
        if row is not None:
            print(f"truss per join, growing pile of {n}: {1e3 * row['warm_median_s']:.1f} ms wall, "
                  f"{1e3 * row['warm_cpu_median_s']:.1f} ms cpu (target <= {target} ms); cg "
                  f"{1e3 * row['cg_median_s']:.1f} ms wall, {1e3 * row['cg_cpu_median_s']:.1f} ms cpu; "
                  f"cpu means: warm {1e3 * row['warm_cpu_mean_s']:.1f}, factor {1e3 * row['factor_cpu_mean_s']:.1f}, "
                  f"cg {1e3 * row['cg_cpu_mean_s']:.1f} ms")
    if grow:
        load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
        print(f"('vs direct': the largest difference in sensed force or bond stress, in weights, of the last "
              f"warm solve from a direct solve; 1-minute load {load:.2f} on {os.cpu_count()} cpus)")
    return {"structure": f"tower_structure (conical honeycomb pile, slope {args.fem_slope})", "rows": rows,
            "grow": grow}


def _children_cpu() -> float | None:
    """User + system CPU seconds of this process's exited children (None where unknown)."""
    try:
        import resource
    except ImportError:
        return None
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


@section("sweep")
def bench_sweep(args: argparse.Namespace) -> dict:
    """Sweep throughput (runs per minute) of a fixed grid with 1 and with N local worker processes.

    The grid: ``--sweep-runs`` towers of ``--sweep-robots`` robots (F=10,
    B=3, J=5, seeds 0..). Each timing runs the whole grid into a fresh record
    folder on an already warm spawn pool (workers started and PyBullet
    imported beforehand; that start-up is reported apart); median of
    ``--sweep-repeats``. The ratio is throughput with N workers over 1; it
    cannot exceed the free cores of the machine: ``cores used`` (the pool's
    CPU seconds over its wall time) shows how many it got.
    """
    from rb_bullet.experiments import sweep

    load0 = os.getloadavg()[0] if hasattr(os, "getloadavg") else None
    specs = sweep.grid("tower", args.sweep_runs, robots=args.sweep_robots, F=10.0, B=3.0, J=5)
    rows = []
    print(f"{'workers':>7} {'runs':>5} {'median s':>9} {'runs/min':>9} {'startup s':>10} {'cores used':>10}")
    for workers in args.sweep_workers:
        cpu0 = _children_cpu()
        t0 = time.perf_counter()
        with sweep.local_executor(workers) as ex:
            pids = {f.result() for f in [ex.submit(sweep.warm_up, 0.5) for _ in range(workers)]}
            startup = time.perf_counter() - t0
            times = []
            for _ in range(args.sweep_repeats):
                with tempfile.TemporaryDirectory() as tmp:
                    t1 = time.perf_counter()
                    rep = sweep.execute(specs, ex, sweep.RecordStore(tmp))
                    times.append(time.perf_counter() - t1)
                    if rep.ran != len(specs) or rep.errors or rep.lost:
                        raise RuntimeError(f"sweep benchmark: {rep}")
        # CPU the pool's processes got over the pool's life (known once they have exited): the cores it used
        cores = (_children_cpu() - cpu0) / (time.perf_counter() - t0) if cpu0 is not None else None
        med = statistics.median(times)
        rows.append({"workers": workers, "runs": len(specs), "median_s": med, "times_s": times,
                     "runs_per_min": 60.0 * len(specs) / med, "startup_s": startup, "processes": len(pids),
                     "cores_used": cores})
        print(f"{workers:>7} {len(specs):>5} {med:>9.2f} {60.0 * len(specs) / med:>9.1f} {startup:>10.2f} "
              f"{'-' if cores is None else f'{cores:.2f}':>10}")
    base = next((r for r in rows if r["workers"] == 1), None)
    ratios = {}
    for r in rows:
        if base is not None and r is not base:
            ratios[str(r["workers"])] = r["runs_per_min"] / base["runs_per_min"]
            print(f"{r['workers']} workers / 1: {ratios[str(r['workers'])]:.2f}x (target >= 1.8x on 2 free cores)")
    load1 = os.getloadavg()[0] if hasattr(os, "getloadavg") else None
    if load0 is not None:
        print(f"1-minute load average before {load0:.2f}, after {load1:.2f}, on {os.cpu_count()} cpus "
              f"(others' work on the machine lowers the ratio)")
    return {"grid": f"{len(specs)} towers of {args.sweep_robots} robots, F=10 B=3 J=5", "rows": rows,
            "speedup": ratios, "loadavg_before_after": [load0, load1], "cpus": os.cpu_count()}


@section("render")
def bench_render(args: argparse.Namespace) -> dict:
    """Frame time (TinyRenderer, one core) with a random pile of frozen robots and a climber.

    ``frame`` is ``frames.render_frame`` with a caption and a following camera
    after ``recolor`` of every robot (what a time-lapse frame costs);
    ``frame+shadow`` adds TinyRenderer's shadow pass; ``encode`` is the
    VideoWriter's wall time per frame (x264 runs in its own process).
    """
    from rb_bullet.core.env import Environment, Plane
    from rb_bullet.core.kinematics import flat_pose
    from rb_bullet.experiments import piles
    from rb_bullet.media.camera import Camera, CameraSpec
    from rb_bullet.media.frames import color_climber, recolor, render_frame, scene_points
    from rb_bullet.media.video import VideoWriter
    from rb_bullet.sim.world import World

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
            med, times = _median_time(frame, repeats)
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


@section("gait")
def bench_gait(args: argparse.Namespace) -> dict:
    """Wall time and sim steps per flip (choice + execution under joint control), one robot.

    ``floor``: an empty floor, goal 15 away; ``pile``: a frozen pile of
    ``--gait-pile`` robots, goal 65 above its top. Medians over every flip of
    ``--gait-walks`` walks; the walks are run ``--gait-repeats`` times and the
    figure is the median of those runs' medians (the spread is printed: the
    walks are the same each time, so it is the host's).
    """
    from rb_bullet.core.env import Environment, Plane
    from rb_bullet.core.kinematics import flat_pose
    from rb_bullet.experiments import piles
    from rb_bullet.sim.climber import Climber
    from rb_bullet.sim.world import World

    rows = []
    # the host's speed right now: raw steps of one robot resting on the floor (the same work every
    # time, so a slow figure below that comes with a slow reference is the machine, not the code)
    with World(Environment((Plane(),))) as w:
        w.load_robot(flat_pose([0.0, 0.0], 0.3))
        ref = []
        for _ in range(5):
            t0 = time.perf_counter()
            for _ in range(400):
                w.bc.stepSimulation()
            ref.append((time.perf_counter() - t0) / 400)
    ref_us = 1e6 * statistics.median(ref)
    print(f"host reference: {ref_us:.1f} us per raw sim step (one robot resting on the floor)")
    print(f"{'world':>6} {'flips':>6} {'median ms/flip':>15} {'runs min-max':>13} {'cpu ms/flip':>12} "
          f"{'plan ms':>8} {'exec ms':>8} {'steps/flip':>11}")
    for name in ("floor", "pile"):
        runs = []
        for _ in range(args.gait_repeats):  # the same walks each time: the spread is the host's
            per, cpu, plan, exe, steps = [], [], [], [], []
            for seed in range(args.gait_walks):
                rng = np.random.default_rng(seed)
                with World(Environment((Plane(),))) as w:
                    if name == "pile":
                        pile = piles.random_pile(args.gait_pile, rng)
                        for pose in pile:
                            w.add_frozen(pose)
                        top = max(float(p.spheres()[:, 2].max()) for p in pile)
                        a = rng.uniform(0, 2 * np.pi)
                        start = flat_pose([14 * np.cos(a), 14 * np.sin(a)], rng.uniform(0, 6.3))
                        goal = [0, 0, top + 65]
                    else:
                        start, goal = flat_pose([0.0, 0.0], rng.uniform(0, 6.3)), [15.0, 0.0, 1.0]
                    c = Climber(w, start, np.array(goal, dtype=float))
                    for _ in range(60):
                        t0, c0 = time.perf_counter(), time.process_time()
                        flip, reason = c.next_flip()
                        t1 = time.perf_counter()
                        if flip is None:
                            break
                        tr = c.execute(flip)
                        t2, c2 = time.perf_counter(), time.process_time()
                        per.append(t2 - t0)
                        cpu.append(c2 - c0)
                        plan.append(t1 - t0)
                        exe.append(t2 - t1)
                        steps.append(tr.sim_steps)
            runs.append({"median_s": statistics.median(per), "cpu_median_s": statistics.median(cpu),
                         "plan_median_s": statistics.median(plan), "exec_median_s": statistics.median(exe),
                         "flips": len(per), "steps_median": statistics.median(steps)})
        # the headline: the median over runs of each run's median per flip
        row = {"world": name, "flips": runs[0]["flips"], "runs": len(runs),
               **{k: statistics.median(r[k] for r in runs) for k in
                  ("median_s", "cpu_median_s", "plan_median_s", "exec_median_s")},
               "run_medians_s": [r["median_s"] for r in runs],
               "steps_median": runs[0]["steps_median"], "pile_robots": args.gait_pile if name == "pile" else 0}
        rows.append(row)
        spread = f"{1e3 * min(row['run_medians_s']):.2f}-{1e3 * max(row['run_medians_s']):.2f}"
        print(f"{name:>6} {row['flips']:>6} {1e3 * row['median_s']:>15.2f} {spread:>13} "
              f"{1e3 * row['cpu_median_s']:>12.2f} {1e3 * row['plan_median_s']:>8.2f} "
              f"{1e3 * row['exec_median_s']:>8.2f} {row['steps_median']:>11.0f}")
    return {"rows": rows, "targets_ms": {"floor": 5, "pile": 15}, "host_reference_us_per_step": ref_us}


class _Timed:
    """Wall time spent inside named functions while active: ``with _Timed({"fem": (module, "solve")}) as t``.

    Each target is wrapped for the duration (module or class attributes, so
    callers that look the name up at call time are timed); ``t.seconds[name]``
    sums the calls' wall times and ``t.calls[name]`` counts them.
    """

    def __init__(self, targets: dict):
        self.targets, self.seconds, self.calls, self._saved = targets, {}, {}, []

    def __enter__(self) -> "_Timed":
        for name, (owner, attr) in self.targets.items():
            real = getattr(owner, attr)
            self.seconds[name], self.calls[name] = 0.0, 0

            def timed(*a, _real=real, _name=name, **k):
                t0 = time.perf_counter()
                try:
                    return _real(*a, **k)
                finally:
                    self.seconds[_name] += time.perf_counter() - t0
                    self.calls[_name] += 1
            self._saved.append((owner, attr, real))
            setattr(owner, attr, timed)
        return self

    def __exit__(self, *exc) -> None:
        for owner, attr, real in reversed(self._saved):
            setattr(owner, attr, real)


@section("mesh")
def bench_mesh(args: argparse.Namespace) -> dict:
    """A flip on mesh environments against a flip on the plane: the same walks, time per flip and triangles.

    Worlds: ``plane`` (the primitive); ``slab`` (the floor as a 12-triangle mesh); ``fine`` (the floor
    as a heightfield solid of 1 x 1 cells, 14,880 triangles, 7,200 on top); ``stairs`` (the bundled stairs, 100
    triangles: the walk climbs the first step). Each world: ``--gait-walks`` walks of up to 40 flips
    from the same starts toward a goal 15 away (on the stairs, up +x), run ``--mesh-repeats`` times;
    the figure is the median over runs of each run's median per flip, wall and CPU time (the CPU
    time is what a loaded host distorts least). Target: a mesh flip at most 2 x a plane flip.
    """
    from rb_bullet.core.env import Environment, Plane
    from rb_bullet.core.mesh import TriMesh
    from rb_bullet.experiments import terrain
    from rb_bullet.sim.climber import Climber
    from rb_bullet.sim.world import World

    xs = ys = np.arange(-30.0, 30.0 + 1e-9, 1.0)
    envs = {
        "plane": Environment((Plane(0.0),)),
        "slab": Environment((TriMesh(*terrain.box_union([((-60, -60, -2), (60, 60, 0))])),)),
        "fine": Environment((TriMesh(*terrain.heightfield(xs, ys, np.zeros((len(xs), len(ys))), -2.0)),)),
        "stairs": Environment((TriMesh(*terrain.stairs(steps=4, rise=2.0, run=6.0, width=30.0, start=6.0,
                                                       back=20.0)),)),
    }
    rows = []
    print(f"{'world':>7} {'triangles':>9} {'flips':>6} {'median ms/flip':>15} {'cpu ms/flip':>12} "
          f"{'x plane (cpu)':>14}")
    base = None
    for name, env in envs.items():
        runs = []
        for _ in range(args.mesh_repeats):
            per, cpu = [], []
            for seed in range(args.gait_walks):
                rng = np.random.default_rng(seed)
                start = flat_pose([rng.uniform(-2, 0), rng.uniform(-2, 2)], rng.uniform(0, 6.3))
                goal = [15.0, 0.0, 1.0] if name != "stairs" else [15.0, 0.0, 5.0]
                with World(env) as w:
                    c = Climber(w, start, np.array(goal, dtype=float))
                    for _ in range(40):
                        t0, c0 = time.perf_counter(), time.process_time()
                        flip, _reason = c.next_flip()
                        if flip is None:
                            break
                        c.execute(flip)
                        per.append(time.perf_counter() - t0)
                        cpu.append(time.process_time() - c0)
            runs.append((statistics.median(per), statistics.median(cpu), len(per)))
        med, cpu_med = statistics.median(r[0] for r in runs), statistics.median(r[1] for r in runs)
        base = cpu_med if name == "plane" else base
        tri = 0 if name == "plane" else env.primitives[0].n_triangles
        row = {"world": name, "triangles": tri, "flips": runs[0][2], "median_s": med, "cpu_median_s": cpu_med,
               "cpu_ratio_to_plane": cpu_med / base}
        rows.append(row)
        print(f"{name:>7} {tri:>9} {row['flips']:>6} {1e3 * med:>15.2f} {1e3 * cpu_med:>12.2f} "
              f"{row['cpu_ratio_to_plane']:>14.2f}")
    return {"rows": rows, "target_ratio": 2.0}


@section("tower")
def bench_tower(args: argparse.Namespace) -> dict:
    """End to end: a 100-robot tower (F=10, B=3, J=5) and the cost per robot as it grows.

    Wall time of the 100-robot tower (median of ``--tower-repeats`` seeds);
    where that time goes, each part timed around the function that does it:
    ``climb`` (``loop.Crowd.climb_alone``: the robot's flips, planned and executed in
    Bullet, its recruitment checks and its contacts), ``truss`` (``truss.solve``
    alone), ``recruitment`` (``recruit_value`` and ``propagate``), ``freeze``
    (``World.add_frozen``: the joined robot made a static Bullet body) and
    ``other`` (the rest: spawning, bonds into the structure, rows); and from
    one ``--tower-max``-robot run, the mean wall time per joined robot around
    n = 25, 50, 100, 200 (robots n-4 .. n+5).
    """
    from rb_bullet.core import config, recruitment, truss
    from rb_bullet.sim import build, loop
    from rb_bullet.sim.world import World

    if args.robots is not None:
        return _tower_long(args)
    parts = {"climb": (loop.Crowd, "climb_alone"), "truss": (truss, "solve"),
             "recruit_value": (recruitment, "recruit_value"), "propagate": (recruitment, "propagate"),
             "freeze": (World, "add_frozen")}
    walls, spent = [], []
    for seed in range(args.tower_repeats):
        with _Timed(parts) as t:
            res = build.run(config.get("tower").with_overrides(robots=100, seed=seed))
        if t.calls["truss"] != res.structure.n_robots or t.calls["climb"] != len(res.rows):
            raise RuntimeError(f"tower bench: timed {t.calls} for {len(res.rows)} robots; the build changed")
        sec = {"climb": t.seconds["climb"], "truss": t.seconds["truss"],
               "recruitment": t.seconds["recruit_value"] + t.seconds["propagate"], "freeze": t.seconds["freeze"]}
        sec["other"] = res.wall_s - sum(sec.values())
        walls.append(res.wall_s)
        spent.append(sec)
        print(f"tower 100 robots seed {seed}: {res.wall_s:.2f} s, height {res.metric():.1f}; "
              + ", ".join(f"{k} {v:.3f} s" for k, v in sec.items()))
    med = statistics.median(walls)
    share = {k: statistics.median(s[k] / w for s, w in zip(spent, walls)) for k in spent[0]}
    res = build.run(config.get("tower").with_overrides(robots=args.tower_max, seed=0))
    per = {}
    for n in (25, 50, 100, 200):
        win = [r["wall_s"] for r in res.rows if n - 4 <= r["n"] <= n + 5]
        if win:
            per[n] = statistics.mean(win)
    print(f"100-robot tower: median {med:.2f} s over {len(walls)} seeds (target <= 60 s)")
    print("share of the wall time (median over seeds): " + ", ".join(f"{k} {100 * v:.1f}%" for k, v in share.items()))
    print("wall per joined robot: " + ", ".join(f"n={n}: {1e3 * v:.0f} ms" for n, v in per.items()))
    if 50 in per and 200 in per:
        print(f"ratio n=200 / n=50: {per[200] / per[50]:.2f} (target <= 2)")
    return {"tower100_median_s": med, "tower100_s": walls, "seconds": spent, "share": share,
            "per_robot_s": {str(k): v for k, v in per.items()}, "tower_max": args.tower_max}


@section("crowd")
def bench_crowd(args: argparse.Namespace) -> dict:
    """K robots climbing at once: the wall and CPU time per joined robot of a 40-robot tower, K = 1, 4, 8.

    Each K runs the same ``--crowd-seeds`` seeds (``--active K``); the figure
    is the median over seeds of (the run's time / robots joined). CPU time
    (``time.process_time``) is printed beside the wall time: on a shared host it
    is the steadier of the two. Target: K = 8 at most 1.5 x K = 1.
    """
    import dataclasses

    from rb_bullet.core import config
    from rb_bullet.sim import build

    per = {}
    for k in (1, 4, 8):
        wall, cpu, sim = [], [], []
        for seed in range(args.crowd_seeds):
            sc = dataclasses.replace(config.get("tower").with_overrides(robots=40, seed=seed), active=k)
            t0, c0 = time.perf_counter(), time.process_time()
            res = build.run(sc)
            wall.append((time.perf_counter() - t0) / res.structure.n_robots)
            cpu.append((time.process_time() - c0) / res.structure.n_robots)
            sim.append(res.sim_time)
        per[k] = {"wall_per_robot_s": statistics.median(wall), "cpu_per_robot_s": statistics.median(cpu),
                  "sim_time": statistics.median(sim), "wall": wall, "cpu": cpu}
        print(f"K={k}: per joined robot {1e3 * per[k]['wall_per_robot_s']:.0f} ms wall, "
              f"{1e3 * per[k]['cpu_per_robot_s']:.0f} ms CPU; sim time {per[k]['sim_time']:.0f} tau "
              f"(medians over {args.crowd_seeds} seeds of a 40-robot tower)")
    for k in (4, 8):
        print(f"K={k} / K=1 per joined robot: wall {per[k]['wall_per_robot_s'] / per[1]['wall_per_robot_s']:.2f}, "
              f"CPU {per[k]['cpu_per_robot_s'] / per[1]['cpu_per_robot_s']:.2f}"
              + (" (target <= 1.5)" if k == 8 else "")
              + f"; sim time {per[k]['sim_time'] / per[1]['sim_time']:.2f} of K=1")
    return {str(k): v for k, v in per.items()}


def _tower_long(args: argparse.Namespace) -> dict:
    """``tower --robots N``: one N-robot tower (seed ``--tower-seed``), its wall time and the cost per join.

    Per join: the mean wall time (and truss time) of robots 96..105 and of
    the last ten; their ratio; where the whole run's time went (as the
    100-robot figures). Targets at 1000 robots: at most 150 s, the ratio at
    most 2.5.
    """
    from rb_bullet.core import config, recruitment, truss
    from rb_bullet.sim import build
    from rb_bullet.sim.world import World

    parts = {"climb": (build, "_climb"), "truss": (truss, "solve"), "recruit_value": (recruitment, "recruit_value"),
             "propagate": (recruitment, "propagate"), "freeze": (World, "add_frozen")}
    truss_s = []
    load0 = os.getloadavg()[0]
    c0 = time.process_time()
    with _Timed(parts) as t:
        real = truss.solve              # _Timed's wrapper: each solve's time is kept too

        def timed_solve(*a, **k):
            t0 = time.perf_counter()
            try:
                return real(*a, **k)
            finally:
                truss_s.append(time.perf_counter() - t0)
        truss.solve = timed_solve
        try:
            res = build.run(config.get("tower").with_overrides(robots=args.robots, seed=args.tower_seed))
        finally:
            truss.solve = real
    cpu = time.process_time() - c0
    sec = {"climb": t.seconds["climb"], "truss": t.seconds["truss"],
           "recruitment": t.seconds["recruit_value"] + t.seconds["propagate"], "freeze": t.seconds["freeze"]}
    sec["other"] = res.wall_s - sum(sec.values())
    walls = [r["wall_s"] for r in res.rows]
    n = len(walls)
    early = slice(95, 105) if n >= 105 else slice(0, min(10, n))
    late = slice(max(n - 10, 0), n)
    per = {"early": statistics.mean(walls[early]), "late": statistics.mean(walls[late]),
           "early_truss": statistics.mean(truss_s[early]), "late_truss": statistics.mean(truss_s[late])}
    ratio = per["late"] / per["early"]
    rss = _maxrss()
    print(f"tower {n} robots seed {args.tower_seed}: {res.wall_s:.1f} s wall (target <= 150 s at 1000), "
          f"{cpu:.1f} s cpu, height {res.metric():.1f}, peak memory {rss / 2**20:.0f} MiB")
    print("where the time went: " + ", ".join(f"{k} {v:.1f} s ({100 * v / res.wall_s:.0f}%)" for k, v in sec.items()))
    print(f"per join around n={early.start + 5}: {1e3 * per['early']:.0f} ms (truss {1e3 * per['early_truss']:.0f}); "
          f"last ten (n={late.start + 1}..{n}): {1e3 * per['late']:.0f} ms (truss {1e3 * per['late_truss']:.0f}); "
          f"ratio {ratio:.2f} (target <= 2.5)")
    print(f"1-minute load before {load0:.2f}, after {os.getloadavg()[0]:.2f}, on {os.cpu_count()} cpus")
    return {"robots": n, "seed": args.tower_seed, "wall_s": res.wall_s, "cpu_s": cpu, "seconds": sec,
            "per_join_s": per, "ratio": ratio, "maxrss_bytes": rss, "height": res.metric(),
            "loadavg_before": load0}


@section("video")
def bench_video(args: argparse.Namespace) -> dict:
    """The wall time ``--video`` adds to a 30-robot tower (same seed, with and without)."""
    from rb_bullet.core import config
    from rb_bullet.media.recording import BuildRecorder
    from rb_bullet.sim import build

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


@section("runs")
def bench_runs(args: argparse.Namespace) -> dict:
    """Whole runs as a user starts them (``python -m rb_bullet.scenario ...``, start-up included).

    Each command runs ``--run-repeats`` times; with ``--baseline DIR`` (a
    checkout of other code) the same command runs on that code in turn, A B A
    B ..., so that a drift in the machine's speed falls on both, and the
    ratios new / baseline are taken pair by pair. Wall and CPU seconds of the
    child process; medians. Each pair's ``structure.json`` is compared byte
    for byte.
    """
    import resource
    import subprocess

    cmds = [["tower", "--robots", "1"]] + [["tower", "--robots", str(args.run_robots), "--seed", str(s)]
                                           for s in range(args.tower_repeats)]
    codes = {"new": None} if args.baseline is None else {"new": None, "baseline": str(args.baseline)}
    out: dict = {}
    with tempfile.TemporaryDirectory() as tmp:
        for cmd in cmds:
            key = " ".join(cmd)
            times: dict = {c: {"wall": [], "cpu": []} for c in codes}
            same = []
            for r in range(args.run_repeats):
                files = {}
                for code, path in codes.items():
                    env = dict(os.environ)
                    if path is not None:
                        env["PYTHONPATH"] = path + os.pathsep + env.get("PYTHONPATH", "")
                    dest = Path(tmp) / f"{code}-{r}"
                    before = resource.getrusage(resource.RUSAGE_CHILDREN)
                    t0 = time.perf_counter()
                    subprocess.run([sys.executable, "-m", "rb_bullet.scenario", *cmd, "--out", str(dest)], env=env,
                                   cwd=tmp, check=True, capture_output=True)
                    times[code]["wall"].append(time.perf_counter() - t0)
                    after = resource.getrusage(resource.RUSAGE_CHILDREN)
                    times[code]["cpu"].append(after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime)
                    files[code] = (dest / "structure.json").read_bytes()
                same.append(len(set(files.values())) == 1)
            row = {c: {k: statistics.median(v) for k, v in t.items()} for c, t in times.items()}
            line = f"{key}: wall {row['new']['wall']:.2f} s, cpu {row['new']['cpu']:.2f} s"
            if "baseline" in codes:
                for k in ("wall", "cpu"):
                    row[f"{k}_ratio"] = statistics.median(a / b for a, b in zip(times["new"][k], times["baseline"][k]))
                row["identical"] = all(same)
                line += (f"; baseline wall {row['baseline']['wall']:.2f} s, cpu {row['baseline']['cpu']:.2f} s; "
                         f"new / baseline: wall {row['wall_ratio']:.3f}, cpu {row['cpu_ratio']:.3f}; "
                         f"structure.json {'identical' if row['identical'] else 'DIFFERS'}")
            print(line, flush=True)
            out[key] = {"times": times, **row}
    return out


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
    parser.add_argument("--fem-direct", action="store_true",
                        help="fem: also time the direct solve (method='direct') on each size")
    parser.add_argument("--fem-grow", type=int, nargs="*", default=[100, 1000],
                        help="fem: growing-pile sizes, cold vs warm-started solves (none: skip)")
    parser.add_argument("--fem-grow-steps", type=int, default=20,
                        help="fem: robots that join one by one in the growing pile")
    parser.add_argument("--gait-walks", type=int, default=5, help="walks per world for the gait section")
    parser.add_argument("--gait-repeats", type=int, default=5,
                        help="gait: times the walks are run; the figure is the median of the runs' medians")
    parser.add_argument("--gait-pile", type=int, default=100, help="frozen robots in the gait section's pile")
    parser.add_argument("--mesh-repeats", type=int, default=3, help="timed runs per world in the mesh section")
    parser.add_argument("--tower-repeats", type=int, default=3, help="100-robot towers timed (seeds 0..)")
    parser.add_argument("--tower-max", type=int, default=200, help="robots in the growth-cost tower run")
    parser.add_argument("--crowd-seeds", type=int, default=3, help="seeds per K in the crowd section")
    parser.add_argument("--robots", type=int, default=None,
                        help="tower: one tower of this many robots instead (its wall time and cost per join)")
    parser.add_argument("--tower-seed", type=int, default=7, help="tower --robots: the seed")
    parser.add_argument("--video-repeats", type=int, default=3, help="runs per case in the video section")
    parser.add_argument("--render-robots", type=int, default=100, help="frozen robots for the render section")
    parser.add_argument("--render-size", type=int, nargs=2, default=[640, 480], metavar=("W", "H"),
                        help="frame size for the render section (even, for the video)")
    parser.add_argument("--sweep-runs", type=int, default=8, help="towers in the sweep section's grid")
    parser.add_argument("--sweep-robots", type=int, default=15, help="robots per tower in the sweep section")
    parser.add_argument("--sweep-workers", type=int, nargs="+", default=[1, 2], help="worker counts to time")
    parser.add_argument("--sweep-repeats", type=int, default=3, help="timed grids per worker count (median)")
    parser.add_argument("--run-repeats", type=int, default=3, help="runs: times each command is run (median)")
    parser.add_argument("--run-robots", type=int, default=100, help="runs: robots in the timed towers (seeds 0..)")
    parser.add_argument("--baseline", type=Path, default=None,
                        help="runs: a checkout of other code, timed beside this code, command by command")
    args = parser.parse_args(argv)
    unknown = [s for s in args.sections if s not in SECTIONS]
    if unknown:
        print(f"bench.py: unknown section(s) {unknown}; choose from {sorted(SECTIONS)}", file=sys.stderr)
        return 2
    if args.repeats < 1 or any(n < 1 for n in args.fem_sizes + args.fem_grow) or not args.fem_slope > 0 \
            or args.fem_grow_steps < 1:
        print("bench.py: --repeats, --fem-sizes, --fem-grow, --fem-grow-steps and --fem-slope "
              "must be positive", file=sys.stderr)
        return 2
    if args.robots is not None and args.robots < 1 or args.tower_seed < 0:
        print("bench.py: --robots must be positive and --tower-seed >= 0", file=sys.stderr)
        return 2
    if min(args.gait_walks, args.gait_repeats, args.gait_pile) < 1:
        print("bench.py: --gait-walks, --gait-repeats and --gait-pile must be positive", file=sys.stderr)
        return 2
    if min(args.sweep_runs, args.sweep_robots, args.sweep_repeats, *args.sweep_workers) < 1:
        print("bench.py: --sweep-runs, --sweep-robots, --sweep-workers and --sweep-repeats must be positive",
              file=sys.stderr)
        return 2
    if min(args.run_repeats, args.run_robots) < 1:
        print("bench.py: --run-repeats and --run-robots must be positive", file=sys.stderr)
        return 2
    if args.baseline is not None and not (args.baseline / "rb_bullet" / "__init__.py").is_file():
        print(f"bench.py: --baseline {args.baseline}: not a checkout (no rb_bullet/__init__.py)", file=sys.stderr)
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
