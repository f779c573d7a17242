"""The truss benchmark (``fem``): solves of tower and growing-pile structures, CG beside the factor kept."""
from __future__ import annotations

import argparse
import os
import statistics
import time
import tracemalloc

import numpy as np

from ...core.kinematics import flat_pose
from ...core.robot import ARM
from ...core.structure import Structure, bond_touching
from .common import maxrss, median_time, section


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
    from ...core import truss, truss_factor

    factor_from, fill_max = truss_factor.FACTOR_FROM, truss_factor.FILL_MAX
    rows = []
    direct_head = f" {'direct ms':>10}" if args.fem_direct else ""
    print(f"{'robots':>7} {'bonds':>6} {'unknowns':>8} {'median ms':>10} {'min ms':>8} {'cg its':>6}"
          f"{direct_head} {'traced MiB':>10} {'maxrss MiB':>10}")
    for n in args.fem_sizes:
        s = tower_structure(n, slope=args.fem_slope)
        res = truss.solve(s)  # warm up (imports, caches)
        med, times = median_time(lambda s=s: truss.solve(s), args.repeats)
        tracemalloc.start()
        truss.solve(s)
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        row = {"robots": n, "bonds": len(s.bonds), "unknowns": res.unknowns,
               "median_s": med, "min_s": min(times), "repeats": len(times), "cg_iterations": res.iterations,
               "peak_bytes": peak, "maxrss_bytes": maxrss(), "height": float(s.spheres[..., 2].max() + 1.0)}
        direct = ""
        if args.fem_direct:
            row["direct_median_s"], _ = median_time(lambda s=s: truss.solve(s, method="direct"), args.repeats)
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
