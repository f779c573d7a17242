"""Climb and build benchmarks: the gait (``gait``), mesh worlds (``mesh``), towers (``tower``), K robots (``crowd``)."""
from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np

from ...core.kinematics import flat_pose
from .common import maxrss, section


@section("gait")
def bench_gait(args: argparse.Namespace) -> dict:
    """Wall time and sim steps per flip (choice + execution under joint control), one robot.

    ``floor``: an empty floor, goal 15 away; ``pile``: a frozen pile of
    ``--gait-pile`` robots, goal 65 above its top. Medians over every flip of
    ``--gait-walks`` walks; the walks are run ``--gait-repeats`` times and the
    figure is the median of those runs' medians (the spread is printed: the
    walks are the same each time, so it is the host's).
    """
    from ...core import piles
    from ...core.env import Environment, Plane
    from ...core.kinematics import flat_pose
    from ...sim.climber import Climber
    from ...sim.world import World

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
    from ...core import terrain
    from ...core.env import Environment, Plane
    from ...core.mesh import TriMesh
    from ...sim.climber import Climber
    from ...sim.world import World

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
    from ...core import config, recruitment, truss
    from ...sim import build, loop
    from ...sim.world import World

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

    from ...core import config
    from ...sim import build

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
    from ...core import config, recruitment, truss
    from ...sim import build
    from ...sim.world import World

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
    rss = maxrss()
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
