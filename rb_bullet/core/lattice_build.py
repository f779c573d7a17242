"""The lattice module's build loop, engine-free: ReactiveBuild's four structures built with cubes.

``run(scenario, rng, params) -> LatticeResult`` adds modules one at a time,
as the paper's simulator adds robots (section 3): each starts on the ground
(``spawn_cell``), climbs by Algorithm 1 (``core.lattice_climb.climb``),
stops, and joins: it bonds face to face to every module and environment cell
it touches, the truss is solved (``core.lattice_truss``), and recruitment is
recomputed (Algorithm 2, faces as zones). A bridge's sides alternate, and its
run ends when a module crosses. The result holds the structure (cells and
face bonds), one growth row per module (as ``growth.csv``'s), a summary with
the fields of FireAnt3D's ``summary.json``, and every module's pivots in
order (``LatticeResult.pivots``), for an engine to replay.

What is reused: the scenario (``core.config.Scenario``: F, B, J, the robot
budget, the seed, the recruit rule ``model.recruit_rule`` and its force unit
``model.force_unit``), its layout (``core.layout.layout``: environment, goals,
edges), the structure kind's metric (measured over module centers, each
standing where a FireAnt3D's three sphere centers would), and its spawn rule
(``around`` a tower, ``behind`` on a ledge) with ``spawn.min_distance`` and
``spawn.spread``, snapped to the lattice, or a ``[spawn] area`` (a start over
the area's ground); a mesh environment's cells are read from the mesh
(``core.lattice_mesh``). Not taken: several active robots (``active``) and
breakable bonds (``bond_strength``): each is refused with a ``ScenarioError``. The model's
readings of FireAnt3D's gait and truss (``policy``, ``reversal``,
``measure``, ``sensed_at``, ``moment_unit`` and the like) do not apply: the
module's own are ``LatticeParams``, recorded in the summary's ``lattice``.

Determinism: the one generator (``np.random.default_rng(scenario.seed)``
unless given) draws every start and breaks every tie, in a fixed order, so
the same seed gives the same run (the ``wall_s`` fields aside).

Units: lengths in sphere radii, forces in sphere weights, stresses in weight per sphere radius squared.
"""
from __future__ import annotations

import dataclasses
import json
import time
from collections import Counter
from dataclasses import dataclass, field

import numpy as np

from . import cube, recruitment
from .config import Scenario, ScenarioError
from .lattice import ENV_RULES, FACES, Cell, Lattice, add
from .lattice_climb import ClimbParams, climb, zone_values
from .lattice_mesh import area_cell, check_ground, for_layout
from .lattice_truss import CubeTrussParams, CubeTrussResult
from .lattice_truss import solve as solve_truss
from .layout import Layout, NoStart, layout
from .output import growth_csv
from .registry import STRUCTURE_KINDS
from .version import __version__

#: The robot's name in records (``summary.json``'s ``robot``).
ROBOT = "cube"
#: Start attempts before the run ends with ``no_start`` (as ``core.layout.spawn_pose``).
TRIES = 100


@dataclass(frozen=True)
class LatticeParams:
    """The lattice module's readings (each documented where it is used).

    Attributes:
        climb: Algorithm 1 on the lattice (``core.lattice_climb.ClimbParams``).
        truss: the FEM (``core.lattice_truss.CubeTrussParams``).
        env_rule: how the environment becomes cells (``core.lattice.ENV_RULES``).
    """

    climb: ClimbParams = field(default_factory=ClimbParams)
    truss: CubeTrussParams = field(default_factory=CubeTrussParams)
    env_rule: str = ENV_RULES[0]

    def __post_init__(self):
        if self.env_rule not in ENV_RULES:
            raise ValueError(f"env_rule must be one of {', '.join(ENV_RULES)}, got {self.env_rule!r}")

    def readings(self) -> dict:
        """The readings as one flat dict (the summary's ``lattice``)."""
        c, t = self.climb, self.truss
        return {"reversal": c.reversal, "ties": c.ties, "clearance": c.clearance, "hang": c.hang,
                "max_flips": c.max_flips, "env_rule": self.env_rule, "sensed": t.sensed, "contact": t.contact}


@dataclass
class LatticeResult:
    """Everything a lattice run produced.

    Attributes:
        scenario: the scenario run.
        params: the lattice readings.
        lattice: the lattice (its ``origin``, ``pitch`` and ``modules``).
        layout: the scenario's layout.
        cells: each module's cell, in join order (module id = index).
        bonds: ``(a, face, b)`` each: module ``a``'s face ``face`` (``lattice.FACES``) on module ``b``, or on
            the environment (``b`` None).
        rows: one growth row per module (``core.output.GROWTH_COLUMNS``' keys).
        robot_info: per module: ``start`` (its spawn cell), ``stop_reason``, ``side``, ``flips``, ``crossed``.
        pivots: per module, its pivots in order (``cube.Pivot``).
        fem: the last truss solve.
        zones: (n, 6) the zone values after the last join.
        crossed, robots_to_cross: a bridge's crossing, and at which module.
        end: ``robots`` (the budget), ``crossed`` or ``no_start``.
        wall_s: the run's wall time, in seconds.
    """

    scenario: Scenario
    params: LatticeParams
    lattice: Lattice
    layout: Layout
    cells: list = field(default_factory=list)
    bonds: list = field(default_factory=list)
    rows: list = field(default_factory=list)
    robot_info: list = field(default_factory=list)
    pivots: list = field(default_factory=list)
    fem: CubeTrussResult | None = None
    zones: np.ndarray | None = None
    crossed: bool = False
    robots_to_cross: int | None = None
    end: str = "robots"
    wall_s: float = 0.0

    @property
    def centers(self) -> np.ndarray:
        """(n, 3) the modules' centers, in sphere radii."""
        return np.array([self.lattice.center(c) for c in self.cells]).reshape(-1, 3)

    def metric(self) -> float:
        """The scenario's metric after the last module (0 before any)."""
        return float(self.rows[-1][self.scenario.metric]) if self.rows else 0.0

    def pivot_log(self) -> list[tuple[int, cube.Pivot]]:
        """Every pivot of the run in order, as ``(module id, pivot)``: what an engine replays."""
        return [(i, p) for i, ps in enumerate(self.pivots) for p in ps]

    def summary(self) -> dict:
        """The ``summary.json`` contents: FireAnt3D's fields, with ``robot`` and the ``lattice`` readings."""
        sc = self.scenario
        params = {"F": sc.params.F, "B": sc.params.B, "J": sc.params.J}
        if sc.structure == "bridge":
            params["gap"] = sc.environment.gap
        fem = self.fem
        out = {"scenario": sc.name, "structure": sc.structure, "robot": ROBOT, "seed": sc.seed, "params": params,
               "model": dataclasses.asdict(sc.model), "lattice": self.params.readings(),
               "robots": len(self.rows), "joined": len(self.cells),
               "stop_reasons": dict(sorted(Counter(r["stop_reason"] for r in self.rows).items())),
               "peak_stress": float(fem.peak_stress) if fem is not None else 0.0,
               "max_sensed_force": float(fem.sensed_force.max()) if fem is not None and len(self.cells) else 0.0,
               sc.metric: self.metric()}
        if sc.structure == "bridge":
            out["crossed"], out["robots_to_cross"] = self.crossed, self.robots_to_cross
        out.update({"pivots": sum(len(p) for p in self.pivots), "end": self.end, "interrupted": False,
                    "sim_steps": 0, "wall_s": round(self.wall_s, 3), "version": __version__})
        return out

    def structure(self) -> dict:
        """The structure as plain data (``structure.json``'s role): modules, face bonds, the lattice."""
        fem, zones, lat = self.fem, self.zones, self.lattice
        mods = []
        for i, c in enumerate(self.cells):
            mods.append({"id": i, "cell": list(c), "center": [round(float(x), 6) for x in lat.center(c)],
                         "side": self.robot_info[i]["side"], "stop_reason": self.robot_info[i]["stop_reason"],
                         "sensed_force": round(float(fem.sensed_force[i]), 6),
                         "recruit": int(zones[i].max()), "zones": [int(v) for v in zones[i]]})
        bonds = []
        for k, (a, f, b) in enumerate(self.bonds):
            point = lat.center(self.cells[a]) + 0.5 * lat.pitch * np.asarray(FACES[f], dtype=float)
            bonds.append({"a": [a, f], "b": "env" if b is None else [b, f ^ 1],
                          "point": [round(float(x), 6) for x in point],
                          "stress": round(float(fem.bond_stress[k]), 6)})
        return {"robot": ROBOT, "lattice": {"origin": [float(x) for x in lat.origin], "pitch": lat.pitch,
                                            "env_rule": lat.rule}, "modules": mods, "bonds": bonds}

    def pivots_json(self) -> list[dict]:
        """``pivot_log`` as plain data: ``module``, ``start``, ``end``, ``edge_point``, ``edge_axis``, ``angle``."""
        return [{"module": i, "start": list(p.start), "end": list(p.end), "edge_point": list(p.edge_point),
                 "edge_axis": list(p.edge_axis), "angle": p.angle} for i, p in self.pivot_log()]

    def files(self) -> dict[str, str]:
        """The run's files as text, by name.

        ``summary.json``, ``growth.csv`` (``core.output``'s columns), ``structure.json`` (``structure``) and
        ``pivots.json`` (``pivots_json``): what a command writes (atomically, as ``core.output.write`` does).
        """
        return {"summary.json": json.dumps(self.summary(), indent=1) + "\n", "growth.csv": growth_csv(self),
                "structure.json": json.dumps(self.structure()) + "\n",
                "pivots.json": json.dumps(self.pivots_json()) + "\n"}


def check(sc: Scenario) -> None:
    """Refuse, with one ``ScenarioError`` line, what the lattice loop does not take (before a run writes anything)."""
    if sc.active is not None:
        raise ScenarioError("the cube robot's loop runs one module at a time: active is not taken")
    if sc.params.bond_strength is not None:
        raise ScenarioError("the cube robot's bonds do not break: bond_strength is not taken")
    if sc.environment.kind == "mesh":
        check_ground(sc)  # the lattice's ground under the spawn area (core.lattice_mesh)


def _near_module(lat: Lattice, cell: Cell) -> bool:
    """Whether any module holds one of the 26 cells around ``cell``."""
    return any((cell[0] + i, cell[1] + j, cell[2] + k) in lat.modules
               for i in (-1, 0, 1) for j in (-1, 0, 1) for k in (-1, 0, 1))


def spawn_cell(sc: Scenario, lay: Layout, lat: Lattice, side: int, rng: np.random.Generator) -> Cell:
    """A start cell in layer 0 on the ground, clear of every module (none in the 26 cells around it).

    The structure kind's rule, as ``core.layout.spawn_pose`` draws it, snapped to the lattice: ``around``:
    at ``rad + EDGE + min_distance + U(0, spread)`` from the z axis at a uniform angle (``rad``: the
    modules' furthest center from the axis); ``behind``: ``EDGE + min_distance + U(0, spread)`` behind the
    hindmost module on the side's ledge top (behind its edge), at ``y ~ U(-2, 2)``. After 20 misses each
    try steps back ``0.5 (attempt - 19)`` further (and counts modules at any height as on top). With a
    ``[spawn] area``: ``core.lattice_mesh.area_cell`` (the cell over the ground at a point of the area).

    Raises:
        NoStart: no such cell after ``TRIES`` tries.
    """
    if sc.spawn.area is not None:  # a start over the area's ground (core.lattice_mesh)
        return area_cell(sc.spawn.area, lat, side, rng)
    sp, kind = sc.spawn, STRUCTURE_KINDS.get(sc.structure).spawn
    centers = np.array([lat.center(c) for c in lat.modules]).reshape(-1, 3)
    for attempt in range(TRIES):
        extra = sp.min_distance + rng.uniform(0, sp.spread)
        wider = attempt >= 20
        if wider:
            extra += 0.5 * (attempt - 19)
        if kind == "around":
            rad = float(np.max(np.linalg.norm(centers[:, :2], axis=1))) if len(centers) else 0.0
            a = rng.uniform(0, 2 * np.pi)
            xy = (rad + cube.EDGE + extra) * np.array([np.cos(a), np.sin(a)])
        else:
            sign = 1.0 if side == 0 else -1.0
            face = lay.edges[side] + sign * lay.radius
            top = centers[(np.abs(centers[:, 2] - lat.center((0, 0, 0))[2]) < 1e-6) | wider] if len(centers) \
                else centers
            behind = [sign * (c[0] - face) for c in top if sign * (c[0] - face) < 0]
            back = min(behind, default=-0.5 * cube.EDGE)
            xy = np.array([face + sign * (min(back, -0.5 * cube.EDGE) - cube.EDGE - extra), rng.uniform(-2.0, 2.0)])
        c = lat.cell_of((xy[0], xy[1], lat.origin[2]))
        cell = (c[0], c[1], 0)
        if lat.free(cell) and lat.is_env(add(cell, (0, 0, -1))) and not _near_module(lat, cell):
            return cell
    raise NoStart("could not find a free start cell for a new module")


def crossing_test(lat: Lattice, lay: Layout, side: int):
    """The bridge's crossing test for a module from ``side``, as ``core.layout.touches_far`` reads it.

    A module has crossed when one of its faces lies on an environment cell of the far ledge (beyond the
    gap's middle, x = 0) at a face center no lower than half the edge cylinder's radius below the top.
    """
    sign = 1.0 if side == 0 else -1.0

    def crossed(cell: Cell) -> bool:
        for f, who in lat.contacts(cell):
            if who == "env":
                n = np.asarray(FACES[f], dtype=float)
                mid = lat.center(cell) + 0.5 * lat.pitch * n
                if sign * lat.center(add(cell, FACES[f]))[0] > 0 and mid[2] >= -0.5 * lay.radius:
                    return True
        return False

    return crossed


def _measure(sc: Scenario, lay: Layout, centers: np.ndarray, sides) -> float:
    spheres = np.repeat(centers[:, None, :], 3, axis=1)  # each module's center where a robot's spheres are
    return float(STRUCTURE_KINDS.get(sc.structure).measure(spheres, lay, np.asarray(sides)))


def join(res: LatticeResult, start: Cell, c, side: int, t0: float) -> dict:
    """Join the module that climbed (``c``, a ``lattice_climb.Climb``): bonds, truss, recruitment, the row."""
    lat = res.lattice
    mid = len(res.cells)
    touching = lat.contacts(c.cell)
    lat.place(c.cell, mid)
    res.cells.append(c.cell)
    for f, who in touching:
        res.bonds.append((mid, f, None if who == "env" else who))
    res.pivots.append(list(c.pivots))
    res.robot_info.append({"start": start, "stop_reason": c.reason, "side": side, "flips": len(c.pivots),
                           "crossed": c.reason == "crossed"})
    return solve_and_record(res, res.cells, c, t0)


def solve_and_record(res: LatticeResult, cells, c, t0: float) -> dict:
    """The end of a join: the truss over ``cells``, Algorithm 2 over the faces, the growth row (appended)."""
    sc = res.scenario
    res.fem = solve_truss(cells, res.bonds, res.params.truss)
    p = sc.params
    rv = recruitment.recruit_values(sc.model.recruit_rule, res.fem.sensed_force / sc.model.weight_unit,
                                    p.F, p.B, p.J)
    res.zones = zone_values(rv, res.bonds, len(res.cells))
    sides = [r["side"] for r in res.robot_info]
    row = {"n": len(res.rows) + 1, sc.metric: round(_measure(sc, res.layout, res.centers, sides), 6),
           "peak_stress": round(float(res.fem.peak_stress), 6),
           "max_sensed_force": round(float(res.fem.sensed_force.max()), 6),
           "max_recruit": int(res.zones.max()), "stop_reason": c.reason, "flips": len(c.pivots),
           "sim_steps": 0, "wall_s": round(time.perf_counter() - t0, 4)}
    res.rows.append(row)
    return row


def run(sc: Scenario, rng: np.random.Generator | None = None, params: LatticeParams | None = None,
        on_join=None) -> LatticeResult:
    """Build the scenario's structure with cube modules, one at a time, engine-free.

    Args:
        sc: the scenario (structure kind, F, B, J, robots, seed, goal, spawn, model readings).
        rng: the run's generator (default ``np.random.default_rng(sc.seed)``).
        params: the lattice readings (default ``LatticeParams()``).
        on_join: called as ``on_join(result, row)`` after each module joins (progress, media), or None.

    Returns:
        The run's ``LatticeResult``.

    Raises:
        ScenarioError: what the lattice loop does not take (``active``, ``bond_strength``), or a bad
            layout.
    """
    t_run = time.perf_counter()
    check(sc)
    rng = np.random.default_rng(sc.seed) if rng is None else rng
    params = LatticeParams() if params is None else params
    lay = layout(sc)
    if lay.far is not None:
        raise ScenarioError("a bridge with far_yaw or far_offset has a lattice per ledge: core.lattice_pair.run "
                            "builds it")
    res = LatticeResult(sc, params, for_layout(lay, params.env_rule, sc.spawn.area), lay)
    tests = [crossing_test(res.lattice, lay, s) if lay.sides == 2 else None for s in range(lay.sides)]
    return add_modules(res, [res.lattice] * lay.sides, lay.goals, tests, join, rng, on_join, t_run)


def add_modules(res: LatticeResult, lattices, goals, tests, join_fn, rng, on_join, t_run: float) -> LatticeResult:
    """The loop: modules added one at a time, side after side, each spawned, climbing and joined.

    ``lattices``, ``goals`` and ``tests`` are each side's lattice, goal (in that lattice's frame) and
    crossing test; ``join_fn(res, start, climb, side, t0)`` joins a module and returns its row. The
    run ends with the budget, when no module can start (``no_start``) or when one crosses.
    """
    sc, lay, params = res.scenario, res.layout, res.params
    for i in range(sc.robots):
        side = i % lay.sides
        t0 = time.perf_counter()
        try:
            start = spawn_cell(sc, lay, lattices[side], side, rng)
        except NoStart:
            res.end = "no_start"
            break
        c = climb(lattices[side], start, goals[side], res.zones, params.climb, rng, tests[side])
        row = join_fn(res, start, c, side, t0)
        if on_join is not None:
            on_join(res, row)
        if c.reason == "crossed":
            res.crossed, res.robots_to_cross, res.end = True, len(res.cells), "crossed"
            break
    res.wall_s = time.perf_counter() - t_run
    return res
