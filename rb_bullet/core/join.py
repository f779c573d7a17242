"""The join, engine-free: a robot that stopped climbing becomes part of the structure.

``join`` is what happens after a robot stops, all of it without a physics
engine: the robot is added to the ``Structure`` and bonded to everything it
touches, the truss is solved (warm-started from the last solve), recruitment
is recomputed (Algorithm 2) and the robot's metrics row is recorded in the
run's ``BuildResult``. The simulator hands it a ``StoppedRobot``: where the
robot came to rest and what it touches there. Lengths in sphere radii,
forces in sphere weights.
"""
from __future__ import annotations

import dataclasses
import time
from collections import Counter
from dataclasses import dataclass, field

import numpy as np

from . import bonds, recruitment, truss
from .config import Model, Scenario
from .layout import Layout, metric_value
from .structure import Structure
from .version import __version__


@dataclass(frozen=True)
class StoppedRobot:
    """A robot that has stopped climbing, as the simulator hands it to ``join``.

    Attributes:
        center: (3,) its center, in sphere radii.
        spheres: (3, 3) its sphere centers, in sphere radii.
        contacts: everything each sphere touches: ``(sphere, partner, point)``
            with ``partner`` ``"env"`` or ``(robot id, sphere index)`` and
            ``point`` (3,) the contact point (``Structure.add_bond``).
        stop_reason: why it stopped (``sim.climber.STOP_REASONS``).
        side: the side it was spawned on (0; 0 or 1 for a bridge).
        flips: flips it made.
        sim_steps: simulation steps its climb took.
        crossed: whether it touched the far ledge (a bridge).
    """

    center: np.ndarray
    spheres: np.ndarray
    contacts: list
    stop_reason: str
    side: int = 0
    flips: int = 0
    sim_steps: int = 0
    crossed: bool = False


@dataclass
class BuildResult:
    """Everything a run produced (``output.write`` turns it into files).

    Attributes:
        scenario: the scenario run.
        structure: the joined robots and their bonds.
        rows: one metrics row per robot joined (the ``growth.csv`` rows).
        robot_info: per robot joined: ``stop_reason``, ``side``, ``flips``, ``crossed``.
        fem: the last truss solve (None before the first join).
        zones: (n, 3) the zone values after the last join (Algorithm 2).
        crossed, robots_to_cross: a bridge's crossing, and at which robot.
        sim_steps: Bullet steps of every robot's climb.
        wall_s: the run's wall time, in seconds.
        timing: seconds spent climbing (``gait_s``), in the truss (``fem_s``)
            and in recruitment (``recruit_s``).
        interrupted: stopped early (Ctrl-C); ``rows`` holds the robots finished.
        end: why the run ended: ``robots`` (the budget), ``crossed``, ``no_start``, or
            ``interrupted`` (set by the command that stopped it).
        active: robots climbing at once (``Scenario.active``); None: the paper's loop, and the
            summary and rows leave out ``active``, ``sim_time``, ``waits`` and ``t``.
        sim_time: simulated time from the first spawn to the last join, in tau (``sim.world``).
        waits: flips delayed by another active robot.
        bonds_broken, collapses, robots_lost: with a bond strength (``core.bonds``): bonds
            broken, falls (one per settle that left robots without a load path), robots lost.
        fall_penetration: the deepest overlap of two bodies at any step of any fall, in sphere radii.
    """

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
    timing: dict = field(default_factory=lambda: {"gait_s": 0.0, "fem_s": 0.0, "recruit_s": 0.0})
    interrupted: bool = False
    end: str = "robots"
    active: int | None = None
    sim_time: float = 0.0
    waits: int = 0
    bonds_broken: int = 0
    collapses: int = 0
    robots_lost: int = 0
    fall_penetration: float = 0.0

    def metric(self) -> float:
        """The scenario's metric after the last robot (0 before any)."""
        return float(self.rows[-1][self.scenario.metric]) if self.rows else 0.0

    def summary(self) -> dict:
        """The ``summary.json`` contents (the output contract: ``docs/outputs.md``)."""
        sc = self.scenario
        params = {"F": sc.params.F, "B": sc.params.B, "J": sc.params.J}
        if sc.structure == "bridge":
            params["gap"] = sc.environment.gap
            if sc.environment.far_yaw != 0.0 or sc.environment.far_offset != 0.0:  # the far ledge moved
                params["far_yaw"], params["far_offset"] = sc.environment.far_yaw, sc.environment.far_offset
        reasons = Counter(r["stop_reason"] for r in self.rows)
        out = {"scenario": sc.name, "structure": sc.structure, "seed": sc.seed, "params": params,
               "model": dataclasses.asdict(sc.model),
               "robots": len(self.rows), "joined": self.structure.n_robots,
               "stop_reasons": dict(sorted(reasons.items())),
               "peak_stress": float(self.fem.peak_stress) if self.fem is not None else 0.0,
               "max_sensed_force": float(np.max(self.fem.sensed_force)) if self.fem is not None
               and len(self.fem.sensed_force) else 0.0}
        out[sc.metric] = self.metric()
        env = sc.environment
        if env.kind == "mesh":  # what the run stood on (the view command redraws it from here)
            out["environment"] = {"kind": "mesh", "path": env.path, "scale": env.scale, "offset": list(env.offset),
                                  "triangles": env.mesh().n_triangles}
        if sc.structure == "bridge":
            out["crossed"] = self.crossed
            out["robots_to_cross"] = self.robots_to_cross
        if self.active is not None:
            out.update({"active": self.active, "sim_time": round(self.sim_time, 6), "waits": self.waits})
        if sc.params.bond_strength is not None:
            out.update({"bond_strength": sc.params.bond_strength, "bonds_broken": self.bonds_broken,
                        "collapses": self.collapses, "robots_lost": self.robots_lost,
                        "fall_penetration": round(self.fall_penetration, 6)})
        out.update({"end": self.end, "interrupted": self.interrupted, "sim_steps": self.sim_steps,
                    "wall_s": round(self.wall_s, 3), "version": __version__})
        return out


def truss_params(model: Model, **kw) -> truss.TrussParams:
    """The paper's ``TrussParams`` read as ``model`` says (its truss readings and ``tet_radius``)."""
    return truss.TrussParams(**{"moment_unit": model.length_unit, "moment_about": model.moment_about,
                                "axial": model.axial, "sensed_at": model.sensed_at, "tet_radius": model.tet_radius,
                                "tet_orient": model.tet_orient, "env_nodes": model.env_nodes, **kw})


def join(res: BuildResult, lay: Layout, robot: StoppedRobot, fem: truss.TrussParams | None = None,
         started: float | None = None, t: float | None = None, loads: np.ndarray | None = None,
         fall=None) -> dict:
    """Join ``robot`` to the run ``res``: bonds, truss, recruitment, metrics row.

    Args:
        res: the run so far (changed in place: structure, fem, zones, rows,
            robot_info, sim_steps, timing).
        lay: the scenario's layout (for the metric).
        robot: the robot that stopped.
        fem: truss parameters (default: the paper's, read as the scenario's model says).
        started: ``time.perf_counter()`` when the robot was spawned, for the
            row's ``wall_s`` (default: now, the join's own time).
        t: the sim time of the join, in tau: the row's ``t`` (left out when None).
        loads: (n, 3, 3) loads of active robots on the structure's spheres (``truss.solve``), in weights.
        fall: with a bond strength, what lets loose parts fall (``settle``); None: they are lost.

    Returns:
        The robot's metrics row (also appended to ``res.rows``).
    """
    t0 = time.perf_counter()
    sc, st = res.scenario, res.structure
    rid = st.add_robot(robot.center, robot.spheres)
    for k, partner, point in robot.contacts:
        st.add_bond((rid, k), None if partner == "env" else tuple(partner), point)
    fem = fem or truss_params(sc.model)
    if sc.params.bond_strength is None:
        res.fem = truss.solve(st, fem, guess=res.fem, loads=loads)  # the last solution starts the solver
    res.robot_info.append({"stop_reason": robot.stop_reason, "side": robot.side, "flips": robot.flips,
                           "crossed": robot.crossed})
    if sc.params.bond_strength is not None:
        settle(res, lay, fem, fall)
        st = res.structure
    t1 = time.perf_counter()
    p = sc.params
    # sensed_force is in sphere weights; F in the model's force unit
    rv = recruitment.recruit_values(sc.model.recruit_rule, res.fem.sensed_force / sc.model.weight_unit,
                                    p.F, p.B, p.J)
    res.zones = zones = recruitment.propagate(rv, [(b.a, b.b) for b in st.robot_bonds()])
    t2 = time.perf_counter()
    res.timing["fem_s"] += t1 - t0
    res.timing["recruit_s"] += t2 - t1
    res.sim_steps += robot.sim_steps
    row = {
        "n": len(res.rows) + 1,
        # (every robot can be lost when bonds break)
        sc.metric: round(metric_value(sc, lay, st.spheres, [r["side"] for r in res.robot_info]), 6)
        if st.n_robots else 0.0,
        "peak_stress": round(float(res.fem.peak_stress), 6),
        "max_sensed_force": round(float(np.max(res.fem.sensed_force)), 6) if st.n_robots else 0.0,
        "max_recruit": int(np.max(zones)) if zones.size else 0,
        "stop_reason": robot.stop_reason, "flips": robot.flips, "sim_steps": robot.sim_steps,
        "wall_s": round(time.perf_counter() - (t0 if started is None else started), 4)}
    if t is not None:
        row["t"] = round(float(t), 6)
    if p.bond_strength is not None:
        row["bonds_broken"] = res.bonds_broken
    res.rows.append(row)
    return row


def stays(res: BuildResult) -> bool:
    """Whether the robot joined last is still in the structure (a fall after its join may have lost it).

    A bridge is crossed by a robot that stays: one that touched the far ledge
    and was lost when bonds broke has not crossed (``robot_info`` keeps the
    robots that stay, in join order, so the newest is last when it stays;
    no earlier robot crossed, or the run would have ended).
    """
    return bool(res.robot_info) and bool(res.robot_info[-1].get("crossed"))


#: Most falls in one settle: loose robots left after them are lost.
MAX_FALLS = 20
#: A fall that moves no sphere further than this (sphere radii) left its part where it stood.
STILL = 0.1


def settle(res: BuildResult, lay: Layout, fem: truss.TrussParams, fall=None) -> None:
    """Break overloaded bonds (``bonds.settle``), let loose parts fall, rebond them, and again, until all holds.

    A part that lost its load path falls and rebonds where it comes to rest.
    When it comes to rest where it stood (no sphere moved more than ``STILL``:
    it stands on the same contacts, by which its bonds broke), rebonding there
    would break the same bonds again, for ever; the part cannot be carried by
    bonds of this strength, and its newest robot is shed (lost) instead: the
    rest rebond in place and are solved again, until what is left holds.

    Args:
        res: the run (its structure, fem, robot_info and counts are updated).
        lay: the scenario's layout (its environment, where fallen robots rebond).
        fem: truss parameters.
        fall: called as ``fall(res, parts)`` with the loose parts (robot id lists) of
            ``res.structure``; returns ``(moved, lost, penetration)``: robot id -> rigid motion
            ``(R, t)`` where it came to rest, the ids lost, and the deepest overlap of the fall
            (sphere radii). None: loose robots are lost where they are.
    """
    strength = res.scenario.params.bond_strength
    falls = 0
    while True:  # ends: each pass sheds or loses robots or lets them fall; after MAX_FALLS falls it loses them
        s = bonds.settle(res.structure, strength, fem, guess=res.fem)
        res.structure, res.fem = s.structure, s.fem
        res.bonds_broken += len(s.broken)
        parts = bonds.loose_parts(res.structure)
        if not parts:
            return
        loose = [i for p in parts for i in p]
        if fall is None or falls == MAX_FALLS:
            moved, lost = {}, loose
        else:
            moved, lost, depth = fall(res, parts)
            falls += 1
            res.collapses += 1
            res.fall_penetration = max(res.fall_penetration, float(depth))
            if not lost and bonds.displacement(res.structure, moved) <= STILL:
                moved, lost = {}, [max(loose)]  # it stands where it broke: shed its newest robot
        st, keep = bonds.rebuilt(res.structure, moved, lost)
        bonds.rebond(st, [k for k, old in enumerate(keep) if old in loose], lay.env,
                     nearest=res.scenario.model.bond_contacts == "nearest")
        gone = bonds.unbonded(st)  # nothing to hold them: lost
        if gone:
            st, keep2 = bonds.rebuilt(st, {}, gone)
            keep = [keep[k] for k in keep2]
        res.robots_lost += res.structure.n_robots - st.n_robots
        res.robot_info = [res.robot_info[i] for i in keep]
        res.structure, res.fem = st, None  # ids changed: no warm start
