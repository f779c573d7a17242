"""A lattice run replayed in Bullet: every module's pivots, in order, under joint control.

``replay`` takes a run's modules (each its spawn cell and its ``cube.Pivot``
steps, as the engine-free build loop ``core.lattice_build`` records them;
``modules_of`` reads them off its result) and the environment, and executes
every pivot with ``sim.cube.execute_pivot`` among the modules frozen so far;
each module, after its last pivot, is frozen at its cell as a static box.
``on_frame`` lets ``media.cube_video`` draw the modules pivoting.

Units: lengths in sphere radii, angles in radians; time as ``sim.world``'s.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..core import cube
from ..core.checks import integer
from ..core.kinematics import quat_to_matrix, rot_axis
from .cube import (
    ORIGIN,
    CubeExec,
    PivotResult,
    add_frozen_cube,
    cell_center,
    corners_of,
    execute_pivot,
    pivot_frame,
    ramp,
)
from .world import World


@dataclass(frozen=True)
class ModulePath:
    """One module of a run: the cell it spawned in and its pivots, in the order it took them.

    Attributes:
        spawn: the spawn cell (i, j, k).
        pivots: its ``cube.Pivot`` steps; each starts where the one before ended (the first at ``spawn``).
    """

    spawn: tuple[int, int, int]
    pivots: tuple = ()


@dataclass
class ReplayResult:
    """What a replay did.

    Attributes:
        results: every executed pivot's ``PivotResult``, in execution order.
        modules: the module index of each result.
        cells: each module's final cell (where it was frozen), in module order.
        sim_steps: Bullet steps taken.
        wall_s: wall-clock time of the replay, seconds.
    """

    results: list = field(default_factory=list)
    modules: list = field(default_factory=list)
    cells: list = field(default_factory=list)
    sim_steps: int = 0
    wall_s: float = 0.0

    @property
    def ok(self) -> bool:
        """Whether every pivot landed and touched nothing it should not."""
        return all(r.ok for r in self.results)

    def failures(self) -> list[tuple[int, int, PivotResult]]:
        """(module, that module's pivot index, result) of every pivot that was not ``ok``."""
        count: dict[int, int] = {}
        out = []
        for m, r in zip(self.modules, self.results):
            i = count[m] = count.get(m, -1) + 1
            if not r.ok:
                out.append((m, i, r))
        return out

    def worst(self) -> dict:
        """The replay's extremes: the largest landing and turn errors, penetration and torque; the smallest gap.

        Keys: ``position_error`` and ``penetration`` (sphere radii), ``turn_error`` (radians),
        ``peak_torque`` (weight x sphere radius), ``closest`` (sphere radii).
        """
        def peak(name):
            return max((getattr(r, name) for r in self.results), default=0.0)

        out = {n: peak(n) for n in ("position_error", "turn_error", "penetration", "peak_torque")}
        out["closest"] = min((r.closest for r in self.results), default=float("inf"))
        return out


def _paths(modules) -> list[ModulePath]:
    return [m if isinstance(m, ModulePath) else ModulePath(tuple(m[0]), tuple(m[1])) for m in modules]


def modules_of(result) -> list[ModulePath]:
    """The modules of a lattice run (``core.lattice_build.LatticeResult``), as ``replay`` takes them, in join order."""
    return [ModulePath(tuple(int(v) for v in info["start"]), tuple(p))
            for info, p in zip(result.robot_info, result.pivots)]


def planned_steps(modules, exe: CubeExec | None = None) -> int:
    """The sim steps a replay of ``modules`` takes (each pivot's ramp and settling), known before it runs."""
    exe = exe or CubeExec()
    return sum(len(ramp(p.angle, exe)) for path in _paths(modules) for p in path.pivots)


def planned_frames(modules, frame_every: int, exe: CubeExec | None = None) -> int:
    """The frames ``replay`` hands ``on_frame`` at ``frame_every``, known before it runs.

    A pivot of n steps gives ``ceil((n - 1) / frame_every) + 1`` (steps 0, ``frame_every``, ... and its
    last); each module one more when it is frozen.
    """
    exe, every = exe or CubeExec(), integer(frame_every, "frame_every", lo=1)
    paths = _paths(modules)
    return len(paths) + sum(-(-(len(ramp(p.angle, exe)) - 1) // every) + 1 for path in paths for p in path.pivots)


def frame_every_for(modules, max_frames: int, exe: CubeExec | None = None, least: int = 1) -> int:
    """The smallest ``frame_every`` >= ``least`` at which a replay has at most ``max_frames`` frames.

    When even a frame at each pivot's first and last steps and at each freeze is more, the
    longest pivot's steps (those frames only).
    """
    exe = exe or CubeExec()
    longest = max((len(ramp(p.angle, exe)) for path in _paths(modules) for p in path.pivots), default=1)
    lo, hi = integer(least, "frame_every", lo=1), max(longest, least)
    while lo < hi:  # planned_frames does not grow with frame_every
        mid = (lo + hi) // 2
        if planned_frames(modules, mid, exe) <= max_frames:
            hi = mid
        else:
            lo = mid + 1
    return lo


def run_points(modules, origin=ORIGIN, frozen=()) -> np.ndarray:
    """Every point a replay's modules reach (m, 3), sphere radii: what a fixed camera must frame.

    The corners of the frozen and spawn cells, and of each pivot's cube at
    every eighth of its turn (the swept volume, closely enough for framing).
    """
    pts = [corners_of(cell_center(c, origin)) for c in frozen]
    for path in _paths(modules):
        pts.append(corners_of(cell_center(path.spawn, origin)))
        for pivot in path.pivots:
            e0, frame = pivot_frame(pivot, origin)
            start = corners_of(cell_center(pivot.start, origin)) - e0
            for f in np.linspace(0.125, 1.0, 8):
                pts.append(e0 + start @ rot_axis(frame[:, 0], f * pivot.angle).T)
    return np.vstack(pts) if pts else np.zeros((0, 3))


def replay(env, modules, origin=ORIGIN, frozen=(), exe: CubeExec | None = None, on_frame=None,
           frame_every: int = 4, world: World | None = None) -> ReplayResult:
    """Execute a run's pivots in Bullet, module after module, under joint control.

    Each module spawns at its cell, takes its pivots one after another
    (``execute_pivot``; between two pivots it is snapped to the lattice at
    the cell the last one ended in), and after its last one is frozen there
    as a static box; then the next module comes, among all frozen so far.

    Args:
        env: the environment (``core.env.Environment``); ignored when ``world`` is given.
        modules: the run's modules in the order they were added: ``ModulePath``, or
            ``(spawn, pivots)`` pairs.
        origin: center of cell (0, 0, 0), sphere radii (the lattice planner's ``Lattice.origin``).
        frozen: cells frozen before the first module (a seed structure).
        exe: execution parameters (default ``CubeExec()``).
        on_frame: ``on_frame(world, points, caption)``, called every ``frame_every`` sim steps of a
            pivot, at each pivot's last step, and when a module is frozen; ``points`` (m, 3) are the
            corners of every module in sight (for a camera), in sphere radii. It must not step the
            simulation (``media.cube_video.CubeRecorder.frame`` draws a frame).
        frame_every: sim steps between two frames, >= 1.
        world: a ``World`` to run in (kept open); None makes one from ``env`` and closes it.

    Returns:
        The ``ReplayResult`` (its ``ok`` says whether every pivot landed cleanly).

    Raises:
        ValueError: a module spawns in an occupied cell, a pivot does not start where its module
            is, or a pivot is not a lattice pivot (the message names the module and the pivot).
    """
    frame_every = integer(frame_every, "frame_every", lo=1)
    paths = _paths(modules)
    own = world is None
    w = World(env) if own else world
    t0, steps0 = time.perf_counter(), w.sim_steps
    out = ReplayResult()
    occupied: dict[tuple, object] = {}
    still: list[np.ndarray] = []  # the frozen modules' corners

    def freeze(cell, who) -> None:
        occupied[cell] = who
        add_frozen_cube(w, cell_center(cell, origin))
        still.append(corners_of(cell_center(cell, origin)))

    try:
        for cell in frozen:
            freeze(tuple(int(v) for v in cell), "seed")
        for m, path in enumerate(paths):
            cell = tuple(int(v) for v in path.spawn)
            if cell in occupied:
                raise ValueError(f"module {m} spawns in cell {cell}, which is occupied")
            for i, pivot in enumerate(path.pivots):
                if tuple(pivot.start) != cell:
                    raise ValueError(f"module {m}, pivot {i}: starts in cell {tuple(pivot.start)}, "
                                     f"but the module is in cell {cell}")
                try:
                    pivot_frame(pivot, origin)
                except ValueError as e:
                    raise ValueError(f"module {m}, pivot {i}: {e}") from None
                on_step = None
                if on_frame is not None:
                    caption = (f"module {m}  pivot {i + 1}/{len(path.pivots)}  {np.degrees(pivot.angle):+.0f} deg  "
                               f"{tuple(pivot.start)} -> {tuple(pivot.end)}")

                    def on_step(body, k, n, caption=caption):
                        if k % frame_every == 0 or k == n - 1:
                            st = w.bc.getLinkState(body, cube.HINGE, computeForwardKinematics=True)
                            pts = np.vstack(still + [corners_of(st[0], quat_to_matrix(st[1]))])
                            on_frame(w, pts, caption)
                out.results.append(execute_pivot(w, pivot, origin, exe, on_step))
                out.modules.append(m)
                cell = tuple(int(v) for v in pivot.end)
            freeze(cell, m)
            out.cells.append(cell)
            if on_frame is not None:
                on_frame(w, np.vstack(still), f"module {m} frozen at {cell}")
    finally:
        out.sim_steps = w.sim_steps - steps0
        out.wall_s = time.perf_counter() - t0
        if own:
            w.close()
    return out
