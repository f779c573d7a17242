"""The gait's test worlds, engine-free: ``floor``, ``wall``, ``ceiling``, ``edge`` and ``pile``.

Each world is an environment, frozen robots, a random start pose, a goal and
a success test, so the same world serves the debug command, the tests and
the benchmark; ``walk`` runs one robot in a world in Bullet (importing the
simulator only when called). Lengths in sphere radii.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Callable

import numpy as np

from ..core import robot
from ..core.config import GaitParams
from ..core.env import Box, Cylinder, Environment, Plane
from ..core.kinematics import Pose, flat_pose, rot_axis
from ..core.piles import random_pile

if TYPE_CHECKING:  # the simulator is imported only when a walk runs
    from ..sim.climber import ExecParams

WORLDS = ("floor", "wall", "ceiling", "edge", "pile")

#: The stop rule of the gait study (``Model.reversal``'s ``progress``). Each world's goal is
#: within reach (a summit, a wall's top, a point past an edge) and the study asks whether the
#: robot gets there, so a walk stops only when no flip gets it closer than its best so far; a
#: build's robots stop by the model's rule (``undo``) instead.
STUDY_REVERSAL = "progress"


def study_gait(**kw) -> GaitParams:
    """The gait study's ``GaitParams``: the defaults with ``STUDY_REVERSAL``; ``kw`` sets the rest."""
    return GaitParams(**{"reversal": STUDY_REVERSAL, **kw})


@dataclass
class GaitWorld:
    """One gait test world, drawn for one seed."""

    name: str
    env: Environment
    start: Pose
    goal: np.ndarray
    success: Callable[[Pose], bool]
    frozen: list = field(default_factory=list)
    info: dict = field(default_factory=dict)


def _on_face(point, normal, yaw, rng=None) -> Pose:
    """A robot lying flat on a face whose outward ``normal`` is given, spheres touching it."""
    n = np.asarray(normal, dtype=float)
    n /= np.linalg.norm(n)
    z = np.array([0.0, 0.0, 1.0])
    axis = np.cross(z, n)
    if np.linalg.norm(axis) < 1e-9:
        R0 = np.eye(3) if n[2] > 0 else rot_axis(np.array([1.0, 0.0, 0.0]), np.pi)
    else:
        R0 = rot_axis(axis, float(np.arccos(np.clip(z @ n, -1, 1))))
    R = R0 @ rot_axis(z, yaw)
    return Pose(np.asarray(point, dtype=float) + n * robot.SPHERE_RADIUS, R, np.zeros(6))


def floor(rng: np.random.Generator) -> GaitWorld:
    """Walk on a flat floor to a goal on it; success: within one step of it."""
    start = flat_pose(rng.uniform(-3, 3, 2), rng.uniform(0, 2 * np.pi))
    a, r = rng.uniform(0, 2 * np.pi), rng.uniform(10, 16)
    goal = np.array([r * np.cos(a), r * np.sin(a), robot.SPHERE_RADIUS])

    def ok(p: Pose) -> bool:
        return float(np.linalg.norm(p.p[:2] - goal[:2])) <= robot.STEP

    return GaitWorld("floor", Environment((Plane(0.0),)), start, goal, ok)


def wall(rng: np.random.Generator) -> GaitWorld:
    """From the floor up a vertical wall (face at x = 6) to a goal 12 up it."""
    env = Environment((Plane(0.0), Box((16.0, 0.0, 20.0), (10.0, 20.0, 20.0))))
    start = flat_pose([rng.uniform(-4, 0), rng.uniform(-4, 4)], rng.uniform(0, 2 * np.pi))
    goal = np.array([6.0 - robot.SPHERE_RADIUS, rng.uniform(-3, 3), 12.0])

    def ok(p: Pose) -> bool:
        return float(np.linalg.norm(p.p - goal)) <= robot.STEP

    return GaitWorld("wall", env, start, goal, ok)


def ceiling(rng: np.random.Generator) -> GaitWorld:
    """Up a wall (face at x = 6) onto a ceiling (underside at z = 8) and along it."""
    env = Environment((Box((16.0, 0.0, -2.0), (10.0, 20.0, 10.0)), Box((-4.0, 0.0, 10.0), (20.0, 20.0, 2.0))))
    start = _on_face([6.0, rng.uniform(-3, 3), rng.uniform(-6, -2)], [-1, 0, 0], rng.uniform(0, 2 * np.pi))
    goal = np.array([rng.uniform(-4, -1), rng.uniform(-3, 3), 8.0 - robot.SPHERE_RADIUS])

    def ok(p: Pose) -> bool:
        return float(np.linalg.norm(p.p - goal)) <= robot.STEP

    return GaitWorld("ceiling", env, start, goal, ok)


def rounded_block(rc: float = 1.0, depth: float = 20.0) -> tuple:
    """A block whose top (z = 0, x < 0) meets its vertical face (x = 0) over a cylinder of radius ``rc``."""
    return (Box((-10.0 - rc / 2, 0.0, -depth / 2), (10.0 - rc / 2, 20.0, depth / 2)),
            Box((-rc / 2, 0.0, -(depth + rc) / 2), (rc / 2, 20.0, (depth - rc) / 2)),
            Cylinder((-rc, 0.0, -rc), rc, 20.0, "y"))


def edge(rng: np.random.Generator) -> GaitWorld:
    """Over the cylinder that rounds a ledge's edge and down its far face."""
    env = Environment(rounded_block())
    start = flat_pose([rng.uniform(-10, -6), rng.uniform(-3, 3)], rng.uniform(0, 2 * np.pi), z=robot.SPHERE_RADIUS)
    goal = np.array([robot.SPHERE_RADIUS, rng.uniform(-3, 3), -10.0])

    def ok(p: Pose) -> bool:
        return float(np.linalg.norm(p.p - goal)) <= robot.STEP

    return GaitWorld("edge", env, start, goal, ok)


def pile(rng: np.random.Generator, n_min: int = 30, n_max: int = 60) -> GaitWorld:
    """Up and over a random pile of 30-60 frozen robots; goal 65 above its top.

    Success: the summit (center within 3 of the pile's highest sphere center, or higher).
    """
    n = int(rng.integers(n_min, n_max + 1))
    frozen = random_pile(n, rng)
    top = float(max(p.spheres()[:, 2].max() for p in frozen))
    a = rng.uniform(0, 2 * np.pi)
    start = flat_pose([12 * np.cos(a), 12 * np.sin(a)], rng.uniform(0, 2 * np.pi))
    goal = np.array([0.0, 0.0, top + 65.0])

    def ok(p: Pose) -> bool:
        return float(p.p[2]) >= top - 3.0

    return GaitWorld("pile", Environment((Plane(0.0),)), start, goal, ok, frozen, {"robots": n, "top": top})


def make(name: str, seed: int) -> GaitWorld:
    """The world ``name`` drawn with ``seed``."""
    if name not in WORLDS:
        raise ValueError(f"unknown world {name!r}; choose one of {', '.join(WORLDS)}")
    return globals()[name](np.random.default_rng(seed))


def walk(world_name: str, seed: int, gait: GaitParams | None = None, exe: ExecParams | None = None,
         max_flips: int | None = None, gui: bool = False, on_flip=None, visual: bool = False):
    """Walk one robot in a named test world (``WORLDS``), in Bullet.

    Returns ``(climber, gait_world)``; the climber's ``world`` is still open (close it).
    ``on_flip(climber)`` is called after every flip (for snapshots).
    """
    from ..sim.climber import Climber, ExecParams
    from ..sim.world import World

    gw = make(world_name, seed)
    w = World(gw.env, gui=gui, visual=visual or gui)
    for pose in gw.frozen:
        w.add_frozen(pose)
    c = Climber(w, gw.start, gw.goal, gait or study_gait(), exe or ExecParams())
    c.run(max_flips, after_flip=None if on_flip is None else (lambda cl: on_flip(cl) and None))
    return c, gw
