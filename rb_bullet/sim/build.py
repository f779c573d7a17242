"""The ReactiveBuild loop: robots added one at a time, each climbing a frozen
structure until it stops (Algorithm 1), then joining it; after every join the
truss is solved and recruitment recomputed (Algorithm 2).

What the loop records is the output contract of the README: a metrics row
per robot, the final structure, and a summary.
"""
from __future__ import annotations

import logging
import time
from collections import Counter
from dataclasses import dataclass, field

import numpy as np

from .. import __version__
from ..core import recruitment, robot, truss
from ..core.config import GaitParams, Scenario, ScenarioError
from ..core.env import Environment, Plane, ledge
from ..core.kinematics import Pose, flat_pose
from ..core.structure import Structure
from .climber import Climber, ExecParams
from .world import World

log = logging.getLogger(__name__)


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


def layout(sc: Scenario) -> Layout:
    """Build the environment and goals of a scenario (lengths in sphere radii).

    * tower: the plane z = 0; goal as given.
    * chain, cantilever: a ledge whose top is z = 0, ending at x = 0 in a cylinder
      (axis at x = 0, z = -r); the goal is given relative to the edge's top (0, 0, 0).
    * bridge: two such ledges facing each other, their cylinders' outer faces
      ``gap`` apart (edges at x = -/+(gap/2 + r)); robots from each side target the
      far ledge's top, the goal's x measured beyond the far edge.
    """
    r = sc.environment.cylinder_radius
    g = np.asarray(sc.goal, dtype=float)
    if sc.structure == "tower":
        lay = Layout(Environment((Plane(0.0),)), [g], [])
    elif sc.structure in ("chain", "cantilever"):
        lay = Layout(Environment(ledge(0.0, +1, r)), [g], [0.0], radius=r)
    else:
        half = sc.environment.gap / 2.0 + r
        env = Environment(ledge(-half, +1, r) + ledge(+half, -1, r))
        goal_l = np.array([half + g[0], g[1], g[2]])
        goal_r = np.array([-half - g[0], g[1], g[2]])
        lay = Layout(env, [goal_l, goal_r], [-half, +half], sides=2, radius=r)
    for goal in lay.goals:
        if float(lay.env.sdf(goal)) < robot.SPHERE_RADIUS - 1e-9:
            raise ScenarioError(f"the goal {np.round(goal, 3).tolist()} lies inside the environment "
                                f"(a robot's center cannot be there)")
    return lay


@dataclass
class BuildResult:
    """Everything a run produced (``output.write`` turns it into files)."""

    scenario: Scenario
    structure: Structure
    rows: list = field(default_factory=list)
    robot_info: list = field(default_factory=list)
    fem: truss.TrussResult | None = None
    zones: np.ndarray | None = None
    crossed: bool = False
    robots_to_cross: int | None = None
    sim_steps: int = 0
    wall_s: float = 0.0
    timing: dict = field(default_factory=dict)
    interrupted: bool = False   # stopped early (Ctrl-C): ``rows`` holds the robots finished
    end: str = "robots"         # why the run ended: robots (the budget), crossed, no_start

    def metric(self) -> float:
        return float(self.rows[-1][self.scenario.metric]) if self.rows else 0.0

    def summary(self) -> dict:
        sc = self.scenario
        params = {"F": sc.params.F, "B": sc.params.B, "J": sc.params.J}
        if sc.structure == "bridge":
            params["gap"] = sc.environment.gap
        reasons = Counter(r["stop_reason"] for r in self.rows)
        out = {"scenario": sc.name, "structure": sc.structure, "seed": sc.seed, "params": params,
               "robots": len(self.rows), "joined": self.structure.n_robots,
               "stop_reasons": dict(sorted(reasons.items())),
               "peak_stress": float(self.fem.peak_stress) if self.fem is not None else 0.0,
               "max_sensed_force": float(np.max(self.fem.sensed_force)) if self.fem is not None
               and len(self.fem.sensed_force) else 0.0}
        out[sc.metric] = self.metric()
        if sc.structure == "bridge":
            out["crossed"] = self.crossed
            out["robots_to_cross"] = self.robots_to_cross
        out.update({"end": self.end, "interrupted": self.interrupted, "sim_steps": self.sim_steps,
                    "wall_s": round(self.wall_s, 3), "version": __version__})
        return out


def metric_value(sc: Scenario, lay: Layout, spheres: np.ndarray, sides=None) -> float:
    """The scenario's metric over the structure's sphere centers (n, 3, 3).

    height: highest sphere center above the plane; depth: how far the lowest
    sphere center lies below the edge's top (z = 0); reach: how far the
    furthest sphere center lies beyond the edge (the cylinder's axis),
    horizontally; for a bridge, the larger of the two sides' reaches, each
    side's over the robots that came from it (``sides``: (n,) 0 or 1).
    """
    spheres = np.asarray(spheres, dtype=float).reshape(-1, 3, 3)
    if len(spheres) == 0:
        return 0.0
    flat = spheres.reshape(-1, 3)
    if sc.metric == "height":
        return float(flat[:, 2].max())
    if sc.metric == "depth":
        return float(max(0.0, -flat[:, 2].min()))
    if sc.structure == "cantilever":
        return float(max(0.0, flat[:, 0].max() - lay.edges[0]))
    sides = np.zeros(len(spheres), dtype=int) if sides is None else np.asarray(sides)
    left, right = spheres[sides == 0].reshape(-1, 3), spheres[sides == 1].reshape(-1, 3)
    reach_l = left[:, 0].max() - lay.edges[0] if len(left) else 0.0
    reach_r = lay.edges[1] - right[:, 0].min() if len(right) else 0.0
    return float(max(0.0, reach_l, reach_r))


def _spawn(sc: Scenario, lay: Layout, side: int, st: Structure, obs, rng: np.random.Generator) -> Pose:
    """A start pose on the plane or ledge top, outside the structure, touching nothing but the ground."""
    sp = sc.spawn
    for attempt in range(100):
        yaw = rng.uniform(0, 2 * np.pi)
        extra = sp.min_distance + rng.uniform(0, sp.spread)
        # after 20 misses, step back further each time (and, on a ledge, behind every sphere of the
        # structure, at any height), so a start is always found behind a pile at the back
        wider = attempt >= 20
        if wider:
            extra += 0.5 * (attempt - 19)
        if sc.structure == "tower":
            rad = 0.0 if st.n_robots == 0 else float(np.max(np.linalg.norm(st.spheres.reshape(-1, 3)[:, :2], axis=1)))
            a = rng.uniform(0, 2 * np.pi)
            xy = (rad + robot.ARM + extra) * np.array([np.cos(a), np.sin(a)])
        else:
            sign = 1.0 if side == 0 else -1.0  # side 0's ledge extends toward -x
            edge = lay.edges[side]
            on_top = [c for c in st.spheres.reshape(-1, 3) if (wider or abs(c[2] - 1.0) < 0.5)
                      and sign * (c[0] - edge) < 0] if st.n_robots else []
            back = min([sign * (c[0] - edge) for c in on_top], default=-robot.ARM)
            x = edge + sign * (min(back, -robot.ARM) - robot.ARM - extra)
            xy = np.array([x, rng.uniform(-2.0, 2.0)])
        pose = flat_pose(xy, yaw)
        if obs.clearance(pose.spheres(), obs.near(pose.p, 5.0)).min() >= -1e-9 and \
                float(lay.env.sdf(pose.spheres()).max()) <= robot.SPHERE_RADIUS + 1e-6:
            near = obs.near(pose.p, robot.ARM + 2 * robot.SPHERE_RADIUS + 0.05)
            if len(near) == 0:
                return pose
    raise NoStart("could not find a free start position for a new robot")


def run(sc: Scenario, gait: GaitParams | None = None, exe: ExecParams | None = None,
        fem: truss.TrussParams | None = None, on_robot=None, on_flip=None, on_end=None,
        progress=None, visual: bool = False) -> BuildResult:
    """Run a scenario to its end.

    Args:
        sc: the scenario.
        gait, exe, fem: model parameters (defaults: the adopted ones).
        on_robot: called as ``on_robot(result, world)`` after each join.
        on_flip: called as ``on_flip(climber, result, world)`` after each flip.
        on_end: called as ``on_end(result, world)`` once the last robot has joined,
            while the world is still open (for a final still).
        progress: called as ``progress(done, total)`` after each robot.
        visual: give frozen robots visual bodies (needed to render; slower).
    """
    t_run = time.perf_counter()
    gait = gait or GaitParams()
    exe = exe or ExecParams()
    fem = fem or truss.TrussParams()
    rng = np.random.default_rng(sc.seed)
    lay = layout(sc)
    res = BuildResult(sc, Structure())
    res.timing = {"gait_s": 0.0, "fem_s": 0.0, "recruit_s": 0.0}
    zones = np.zeros((0, 3), dtype=int)
    world = World(lay.env, visual=visual)
    try:
        for n in range(1, sc.robots + 1):
            t0 = time.perf_counter()
            side = (n - 1) % lay.sides
            goal = lay.goals[side]
            try:
                start = _spawn(sc, lay, side, res.structure, world.obstacles(), rng)
            except NoStart:
                res.end = "no_start"  # recorded; the robots so far stand
                log.warning("robot %d: no free start position; the run ends with %d robots", n, n - 1)
                break
            climber = Climber(world, start, goal, gait, exe)
            crossed = False

            def recruited(c, _z=zones):
                return recruitment.is_recruited(_z, [p for _, p, _ in c.contacts() if p != "env"]) \
                    if len(_z) else False

            def after_flip(c):
                nonlocal crossed
                if lay.sides == 2 and _touches_far(c, lay, side):
                    crossed = True
                if on_flip is not None:
                    on_flip(c, res, world)
                return "crossed" if crossed else None

            reason = climber.run(gait.max_flips, recruited, after_flip)
            t1 = time.perf_counter()
            contacts = climber.contacts_all()
            pose = climber.pose
            steps = climber.sim_steps
            climber.remove()
            rid = res.structure.add_robot(pose.p, pose.spheres())
            for k, partner, point in contacts:
                res.structure.add_bond((rid, k), None if partner == "env" else tuple(partner), point)
            world.add_frozen(pose)
            res.fem = truss.solve(res.structure, fem, guess=res.fem)  # the last solution starts the solver
            t2 = time.perf_counter()
            rv = recruitment.recruit_value(res.fem.sensed_force, sc.params.F, sc.params.B, sc.params.J)
            zones = recruitment.propagate(np.atleast_1d(rv), [(b.a, b.b) for b in res.structure.robot_bonds()])
            res.zones = zones
            t3 = time.perf_counter()
            res.timing["gait_s"] += t1 - t0
            res.timing["fem_s"] += t2 - t1
            res.timing["recruit_s"] += t3 - t2
            res.sim_steps += steps
            res.robot_info.append({"stop_reason": reason, "side": side, "flips": len(climber.trace),
                                   "crossed": crossed})
            res.rows.append({
                "n": n, sc.metric: round(metric_value(sc, lay, res.structure.spheres,
                                                      [r["side"] for r in res.robot_info]), 6),
                "peak_stress": round(float(res.fem.peak_stress), 6),
                "max_sensed_force": round(float(np.max(res.fem.sensed_force)), 6),
                "max_recruit": int(np.max(zones)) if zones.size else 0,
                "stop_reason": reason, "flips": len(climber.trace), "sim_steps": steps,
                "wall_s": round(time.perf_counter() - t0, 4)})
            if on_robot is not None:
                on_robot(res, world)
            if progress is not None:
                progress(n, sc.robots)
            if crossed:
                res.crossed, res.robots_to_cross = True, n
                res.end = "crossed"
                break
        if on_end is not None:
            on_end(res, world)
    finally:
        world.close()
    res.wall_s = time.perf_counter() - t_run
    return res


def _touches_far(c: Climber, lay: Layout, side: int) -> bool:
    """Whether the climber touches the far side's ledge (the bridge's crossing test).

    A robot from side s has crossed when one of its spheres touches the far
    ledge (the environment beyond the gap's middle: x > 0 for the left side,
    x < 0 for the right) on its top: at a contact point no lower than half
    the cylinder's radius below the top face. Touching the far ledge's
    nose from below, or its underside, is not crossing (a robot that went
    under the cylinder has not reached the other side).
    """
    sign = 1.0 if side == 0 else -1.0
    for _, partner, point in c.contacts():
        if partner == "env" and sign * point[0] > 0 and point[2] >= -0.5 * lay.radius:
            return True
    return False
