"""A scenario's geometry, engine-free: the environment, goals, where robots start, the metric.

A structure kind (``StructureKind``, registered by name in
``core.registry.STRUCTURE_KINDS``; the bundled tower, chain, cantilever and
bridge below) says what a structure stands on, where its goals are, how
robots start and what its metric measures. ``layout`` builds a scenario's
environment and goals (and rejects a goal inside the environment);
``spawn_pose`` draws a new robot's start outside the structure;
``metric_value`` is the scenario's metric over the structure; ``touches_far``
is the bridge's crossing test. Lengths in sphere radii.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from . import robot
from .config import Scenario, ScenarioError
from .env import Environment, Motion, Plane, ledge, moved
from .flips import Obstacles
from .kinematics import Pose, flat_pose
from .registry import STRUCTURE_KINDS
from .spawn import area_pose, bounds, check_area
from .structure import Structure


class NoStart(RuntimeError):
    """No free start position for the next robot: the run ends there, cleanly."""


@dataclass
class Layout:
    """The scenario's geometry: environment, goals per side, edges and the far side's test."""

    env: Environment
    goals: list          # goal per spawn side, (3,) each
    edges: list          # x of each side's edge (cylinder axis); [] for the plane
    sides: int = 1
    radius: float = 1.0  # the edge cylinders' radius
    far: Motion | None = None  # a bridge's far ledge (side 1's) carried from the paper's place; None: not moved
    ledges: tuple = ()         # with ``far``: each side's ledge, its primitives as placed


@dataclass(frozen=True)
class StructureKind:
    """What ReactiveBuild builds: a structure kind's ground, goals, spawn rule and metric.

    Attributes:
        environment: the environment kind a scenario of this kind stands on (``plane``, ``ledge``
            or ``gap``; any kind may stand on a ``mesh`` instead).
        metric: the name of its metric (a column of ``growth.csv``, a key of ``summary.json``).
        build: ``build(scenario, mesh) -> Layout``: the environment (``mesh``, a one-element tuple,
            replaces the kind's own ground when the scenario has one; else None) and the goals.
        measure: ``measure(spheres (n, 3, 3), layout, sides (n,)) -> float``: the metric over the
            joined robots' sphere centers (``sides``: each robot's spawn side).
        spawn: ``around`` (on the plane, outside the structure's radius about the origin) or
            ``behind`` (on the ledge top, behind the structure, from each side's edge).
        check: ``check(scenario) -> str | None``: what is wrong with a scenario of this kind
            (None: nothing), beyond the environment kind.
    """

    environment: str
    metric: str
    build: Callable
    measure: Callable
    spawn: str = "around"
    check: Callable | None = None

    def __post_init__(self):
        if self.spawn not in ("around", "behind"):
            raise ValueError(f"spawn must be 'around' or 'behind', got {self.spawn!r}")


def _plane(sc: Scenario, mesh) -> Layout:
    return Layout(Environment(mesh or (Plane(0.0),)), [np.asarray(sc.goal, dtype=float)], [])


def _ledge(sc: Scenario, mesh) -> Layout:
    r = sc.environment.cylinder_radius
    return Layout(Environment(mesh or ledge(0.0, +1, r)), [np.asarray(sc.goal, dtype=float)], [0.0], radius=r)


def _gap(sc: Scenario, mesh) -> Layout:
    r, g = sc.environment.cylinder_radius, np.asarray(sc.goal, dtype=float)
    if sc.model.gap_measure == "axes":
        if sc.environment.gap <= 2.0 * r:
            raise ScenarioError(f"with gap_measure = axes the gap must exceed the cylinders' diameter "
                                f"({2.0 * r:g}), got {sc.environment.gap:g}")
        half = sc.environment.gap / 2.0
    else:
        half = sc.environment.gap / 2.0 + r
    e = sc.environment
    if mesh is None and (e.far_yaw != 0.0 or e.far_offset != 0.0):  # the far ledge turned and moved sideways
        far = Motion.about(np.deg2rad(e.far_yaw), (half, 0.0), e.far_offset)
        near_ledge, far_ledge = ledge(-half, +1, r), tuple(moved(p, far) for p in ledge(+half, -1, r))
        goals = [far.points(np.array([half + g[0], g[1], g[2]])), np.array([-half - g[0], g[1], g[2]])]
        return Layout(Environment(near_ledge + far_ledge), goals, [-half, +half], sides=2, radius=r, far=far,
                      ledges=(near_ledge, far_ledge))
    env = Environment(mesh or ledge(-half, +1, r) + ledge(+half, -1, r))
    goals = [np.array([half + g[0], g[1], g[2]]), np.array([-half - g[0], g[1], g[2]])]
    return Layout(env, goals, [-half, +half], sides=2, radius=r)


def _height(spheres: np.ndarray, lay: Layout, sides) -> float:
    return float(spheres.reshape(-1, 3)[:, 2].max())


def _depth(spheres: np.ndarray, lay: Layout, sides) -> float:
    return float(max(0.0, -spheres.reshape(-1, 3)[:, 2].min()))


def _reach(spheres: np.ndarray, lay: Layout, sides) -> float:
    return float(max(0.0, spheres.reshape(-1, 3)[:, 0].max() - lay.edges[0]))


def _bridge_reach(spheres: np.ndarray, lay: Layout, sides) -> float:
    sides = np.zeros(len(spheres), dtype=int) if sides is None else np.asarray(sides)
    left, right = spheres[sides == 0].reshape(-1, 3), spheres[sides == 1].reshape(-1, 3)
    if lay.far is not None:  # the far side's reach is measured in its ledge's own frame
        right = lay.far.inverse().points(right)
    reach_l = left[:, 0].max() - lay.edges[0] if len(left) else 0.0
    reach_r = lay.edges[1] - right[:, 0].min() if len(right) else 0.0
    return float(max(0.0, reach_l, reach_r))


def _goal_above_plane(sc: Scenario) -> str | None:
    if sc.goal[2] <= 1.0:
        return f"the tower's goal must lie above the plane (z > 1), got z = {sc.goal[2]:g}"
    return None


STRUCTURE_KINDS.register("tower", StructureKind("plane", "height", _plane, _height, "around", _goal_above_plane))
STRUCTURE_KINDS.register("chain", StructureKind("ledge", "depth", _ledge, _depth, "behind"))
STRUCTURE_KINDS.register("cantilever", StructureKind("ledge", "reach", _ledge, _reach, "behind"))
STRUCTURE_KINDS.register("bridge", StructureKind("gap", "reach", _gap, _bridge_reach, "behind"))


def layout(sc: Scenario) -> Layout:
    """Build the environment and goals of a scenario (lengths in sphere radii), as its kind says.

    * tower: the plane z = 0; goal as given.
    * chain, cantilever: a ledge whose top is z = 0, ending at x = 0 in a cylinder
      (axis at x = 0, z = -r); the goal is given relative to the edge's top (0, 0, 0).
    * bridge: two such ledges facing each other, their cylinders' axes ``gap``
      apart (the model's ``gap_measure = "axes"``, the default: edges at x =
      -/+gap/2, faces ``gap - 2 r`` apart); robots from each side target the far
      ledge's top, the goal's x measured beyond the far edge. With ``gap_measure =
      "faces"`` the cylinders' outer faces are ``gap`` apart instead (edges at
      x = -/+(gap/2 + r)). ``[environment] far_yaw`` and ``far_offset`` move the
      far ledge (side 1's): along its edge by the offset, then turned about the
      vertical through its edge's axis at y = 0 (``Layout.far``); side 0's goal
      moves with it, and the far side's spawn and reach are taken in its frame.
    * a ``mesh`` environment replaces the plane or ledges by the mesh and keeps
      the rest: the goals and edges are where they would be (a chain's depth and
      a cantilever's reach measured from x = 0, z = 0; a bridge's sides from
      its edges, as above), so a mesh is placed (``offset``) with its edge there.

    A spawn area with no surface under it is refused here.
    """
    mesh = (sc.environment.mesh(),) if sc.environment.kind == "mesh" else None
    lay = STRUCTURE_KINDS.get(sc.structure).build(sc, mesh)
    for goal in lay.goals:
        if float(lay.env.sdf(goal)) < robot.SPHERE_RADIUS - 1e-9:
            raise ScenarioError(f"the goal {np.round(goal, 3).tolist()} lies inside the environment "
                                f"(a robot's center cannot be there)")
    if sc.spawn.area is not None:
        try:
            check_area(lay.env, sc.spawn.area, lay.sides)
        except ValueError as e:
            raise ScenarioError(str(e)) from None
    return lay


def metric_value(sc: Scenario, lay: Layout, spheres: np.ndarray, sides=None) -> float:
    """The scenario's metric over the structure's sphere centers (n, 3, 3), as its kind measures it.

    height: highest sphere center above the plane; depth: how far the lowest
    sphere center lies below the edge's top (z = 0); reach: how far the
    furthest sphere center lies beyond the edge (the cylinder's axis),
    horizontally; for a bridge, the larger of the two sides' reaches, each
    side's over the robots that came from it (``sides``: (n,) 0 or 1).
    """
    spheres = np.asarray(spheres, dtype=float).reshape(-1, 3, 3)
    if len(spheres) == 0:
        return 0.0
    return STRUCTURE_KINDS.get(sc.structure).measure(spheres, lay, sides)


def spawn_pose(sc: Scenario, lay: Layout, side: int, st: Structure, obs: Obstacles,
               rng: np.random.Generator) -> Pose:
    """A start pose on the plane or ledge top, outside the structure, touching nothing but the ground.

    Args:
        sc: the scenario (its ``spawn`` distances).
        lay: its layout.
        side: the spawn side (0; 0 or 1 for a bridge).
        st: the structure so far.
        obs: what a robot can touch now (the environment and the joined spheres).
        rng: the run's random generator (draws the position and yaw).

    Raises:
        NoStart: no free position after 100 tries.
    """
    sp = sc.spawn
    if sp.area is not None:
        return _area_start(sc, lay, side, st, obs, rng)
    for attempt in range(100):
        yaw = rng.uniform(0, 2 * np.pi)
        extra = sp.min_distance + rng.uniform(0, sp.spread)
        # after 20 misses, step back further each time (and, on a ledge, behind every sphere of the
        # structure, at any height), so a start is always found behind a pile at the back
        wider = attempt >= 20
        if wider:
            extra += 0.5 * (attempt - 19)
        if STRUCTURE_KINDS.get(sc.structure).spawn == "around":
            rad = 0.0 if st.n_robots == 0 else float(np.max(np.linalg.norm(st.spheres.reshape(-1, 3)[:, :2], axis=1)))
            a = rng.uniform(0, 2 * np.pi)
            xy = (rad + robot.ARM + extra) * np.array([np.cos(a), np.sin(a)])
        else:
            sign = 1.0 if side == 0 else -1.0  # side 0's ledge extends toward -x
            edge = lay.edges[side]
            turned = lay.far is not None and side == 1  # drawn in the far ledge's own frame, then carried
            centers = st.spheres.reshape(-1, 3)
            if turned and st.n_robots:
                centers = lay.far.inverse().points(centers)
            on_top = [c for c in centers if (wider or abs(c[2] - 1.0) < 0.5)
                      and sign * (c[0] - edge) < 0] if st.n_robots else []
            back = min([sign * (c[0] - edge) for c in on_top], default=-robot.ARM)
            x = edge + sign * (min(back, -robot.ARM) - robot.ARM - extra)
            xy = np.array([x, rng.uniform(-sc.model.lateral, sc.model.lateral)])   # the band: Model.lateral
            if turned:
                xy, yaw = lay.far.points(np.array([xy[0], xy[1], 0.0]))[:2], yaw + lay.far.yaw
        pose = flat_pose(xy, yaw)
        if obs.clearance(pose.spheres(), obs.near(pose.p, 5.0)).min() >= -1e-9 and \
                float(lay.env.sdf(pose.spheres()).max()) <= robot.SPHERE_RADIUS + 1e-6:
            near = obs.near(pose.p, robot.ARM + 2 * robot.SPHERE_RADIUS + 0.05)
            if len(near) == 0:
                return pose
    raise NoStart("could not find a free start position for a new robot")


def _area_start(sc: Scenario, lay: Layout, side: int, st: Structure, obs: Obstacles,
                rng: np.random.Generator) -> Pose:
    """A start in ``[spawn] area``: lowered onto the top surface, clear of the structure.

    Clear as the structure's own rules ask: no joined sphere within reach of the robot's center.
    """
    top = bounds(lay.env)[1]

    def clear(pose: Pose) -> bool:
        return len(obs.near(pose.p, robot.ARM + 2 * robot.SPHERE_RADIUS + 0.05)) == 0

    pose = area_pose(lay.env, sc.spawn.area, side, rng, clear, top)
    if pose is None:
        raise NoStart("could not find a free start position in the spawn area")
    return pose


def touches_far(contacts, lay: Layout, side: int) -> bool:
    """Whether a climber with these ``contacts`` touches the far side's ledge (the bridge's crossing test).

    A robot from side s has crossed when one of its spheres touches the far
    ledge (the environment beyond the gap's middle: x > 0 for the left side,
    x < 0 for the right) on its top: at a contact point no lower than half
    the cylinder's radius below the top face. Touching the far ledge's
    nose from below, or its underside, is not crossing (a robot that went
    under the cylinder has not reached the other side).

    With the far ledge moved (``Layout.far``: turned, offset), "beyond the
    gap's middle" is read as nearer the far ledge's solid than the near one's,
    the two ledges' primitives as placed (``Layout.ledges``).

    ``contacts`` are the climber's ``(sphere, partner, point)`` (``Climber.contacts``).
    """
    if lay.far is not None:
        near, far = Environment(lay.ledges[side]), Environment(lay.ledges[1 - side])
        return any(partner == "env" and point[2] >= -0.5 * lay.radius
                   and float(far.sdf(np.asarray(point))) < float(near.sdf(np.asarray(point)))
                   for _, partner, point in contacts)
    sign = 1.0 if side == 0 else -1.0
    for _, partner, point in contacts:
        if partner == "env" and sign * point[0] > 0 and point[2] >= -0.5 * lay.radius:
            return True
    return False
