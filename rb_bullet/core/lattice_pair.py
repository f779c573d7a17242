"""The lattice module on a bridge whose far ledge is turned or moved: two lattices, one per ledge, engine-free.

The paper (section 1) warns that a latticed structure started from more than
one place is likely misaligned. On a bridge (``[environment] far_yaw``,
``far_offset``; ``core.layout``) each side's modules start on their own
ledge, so each side here lives on a lattice aligned with the ledge it starts
from: side 0's is the bridge's one lattice of ``core.lattice.for_layout``;
side 1's is that lattice carried with the far ledge (the same turn about the
vertical and the same sideways move, ``Layout.far``), so that the far ledge
stands on its lattice as it does on the unmoved bridge's. With no turn and
no offset the two are one lattice, as today, and ``run`` is
``core.lattice_build.run`` byte for byte (which refuses a moved far ledge).

The rules between the two lattices (``SideLattice``):

* Modules of different lattices never overlap: a cell is free only when its
  cube overlaps no module cube of the other lattice, a geometric test
  between turned cubes (``core.env.rectangles_overlap`` seen from above, the
  layers shared since both ledges' tops are at z = 0), touching allowed.
* They bond only where faces meet aligned: when the two lattices coincide
  (no turn, an offset a whole number of pitches) a module of the other
  lattice in a face-neighbouring cell is a neighbour as one of its own (a
  support to pivot about, a face to bond to and to be recruited by); when
  they do not, no face of one meets a face of the other aligned, so a module
  never bonds to, pivots about or is recruited through the other half. It
  may not end a pivot held only by the other half.

What "crossed" means when the halves cannot bond. As on every bridge
(``core.lattice_build.crossing_test``, ``core.layout.touches_far``), a
module has crossed when one of its faces lies on an environment cell of its
own lattice that the far ledge's solid fills (by the lattice's ``env_rule``),
at a face center no lower than half the edge cylinder's radius below the
ledge top. A module reaches such a cell only over modules of its own side,
so with misaligned halves a crossing needs one half to span the whole gap
as a cantilever to the other ledge: the other half, though it may stand
right beside it, carries nobody over. The record says whether the halves
bonded (``LatticeResult.bonds`` between sides).

The truss (``core.lattice_truss``) is solved over every module's cell in
its own lattice's numbering: with misaligned halves the two are separate
bodies, each held by the environment, and statics under vertical gravity
do not change with a turn about the vertical; with coinciding lattices the
far side's cells are shifted into the near numbering and bonds cross.

Units: lengths in sphere radii, angles in radians (``Layout.far``).
"""
from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from . import lattice_build
from .config import Scenario
from .env import Environment, Motion, ledge, moved, rectangles_overlap
from .lattice import ENV, FACES, TOL, Cell, Lattice, _overlaps, add, for_layout
from .lattice_build import LatticeParams, LatticeResult, add_modules, check, solve_and_record
from .layout import Layout, layout


class SideLattice(Lattice):
    """One side's lattice, in its own frame, that sees the other side's modules.

    Args:
        env: the environment in this lattice's frame.
        origin, rule: as ``Lattice``'s (the origin in this frame).
        to_world: the motion from this frame to the world (side 0's: none).

    Attributes:
        other: the other side's lattice (set by ``pair``).
        shift: when the two lattices coincide, the cell ``c + shift`` of ``other`` is this one's ``c``;
            None when they do not.
    """

    def __init__(self, env: Environment, origin, rule: str, to_world: Motion):
        super().__init__(env, origin, rule)
        self.to_world, self.other, self.shift = to_world, None, None
        self.world_centers: list[np.ndarray] = []   # this lattice's modules' centers, in the world
        self._blocked: dict[Cell, bool] = {}
        self._blocked_at = -1                        # how many modules the other lattice had when cached

    def world(self, cell: Cell) -> np.ndarray:
        """The center (3,) of ``cell`` in the world, in sphere radii."""
        return self.to_world.points(self.center(cell))

    def place(self, cell: Cell, module: int) -> None:
        """Put module ``module`` in ``cell`` (free as ``free`` says)."""
        super().place(cell, module)
        self.world_centers.append(self.world(cell))

    def at(self, cell: Cell):
        """A module id (of this lattice, or of the other where the two coincide), ``ENV``, or None."""
        m = self.modules.get(cell)
        if m is not None:
            return m
        if self.shift is not None:
            m = self.other.modules.get(add(cell, self.shift))
            if m is not None:
                return m
        return ENV if self.is_env(cell) else None

    def free(self, cell: Cell) -> bool:
        """Whether ``cell`` is held by nothing and its cube overlaps no module of the other lattice."""
        return self.at(cell) is None and not self.blocked(cell)

    def blocked(self, cell: Cell) -> bool:
        """Whether the cube of ``cell`` overlaps a module cube of the other lattice (touching is not)."""
        o = self.other
        if o is None or self.shift is not None or not o.world_centers:
            return False
        if len(o.world_centers) != self._blocked_at:
            self._blocked, self._blocked_at = {}, len(o.world_centers)
        got = self._blocked.get(cell)
        if got is None:
            got = cubes_overlap(self.center(cell), self.pitch, self.to_world.inverse().points(
                np.array(o.world_centers)), o.to_world.yaw - self.to_world.yaw)
            self._blocked[cell] = got
        return got


def cubes_overlap(center, pitch: float, others: np.ndarray, yaw: float) -> bool:
    """Whether the axis-aligned cube at ``center`` (3,) overlaps any of the cubes at ``others`` (m, 3).

    All of edge ``pitch``; ``others`` turned by ``yaw`` (radians) about the vertical through their centers,
    all in one frame, lengths in sphere radii. Overlapping means by more than ``lattice.TOL``.
    """
    c = np.asarray(center, dtype=float)
    others = np.asarray(others, dtype=float).reshape(-1, 3)
    h = 0.5 * pitch
    near = (np.abs(others[:, 2] - c[2]) < pitch - TOL) & \
        (np.linalg.norm(others[:, :2] - c[:2], axis=1) < 2.0 * math.sqrt(2.0) * h)
    half = np.array([h, h])
    return any(rectangles_overlap(c[:2], half, 0.0, q[:2], half, yaw, TOL) for q in others[near])


def _coincide(lay: Layout, pitch: float) -> Cell | None:
    """The far lattice's cell shift onto the near one when the two coincide (no turn, whole pitches), or None."""
    m = lay.far
    if m.yaw != 0.0:
        return None
    k = np.array([m.tx, m.ty]) / pitch
    if np.all(np.abs(k - np.rint(k)) < 1e-9):
        return (int(np.rint(k[0])), int(np.rint(k[1])), 0)
    return None


def pair(lay: Layout, rule: str) -> tuple[SideLattice, SideLattice]:
    """The two sides' lattices of a misaligned bridge (``Layout.far`` set), linked."""
    base = for_layout(lay, rule)
    far = lay.far
    near_local = tuple(moved(p, far.inverse()) for p in lay.ledges[0])
    a = SideLattice(lay.env, base.origin, rule, Motion())
    b = SideLattice(Environment(near_local + ledge(lay.edges[1], -1, lay.radius)), base.origin, rule, far)
    a.other, b.other = b, a
    shift = _coincide(lay, base.pitch)
    if shift is not None:
        a.shift, b.shift = (-shift[0], -shift[1], 0), shift
    return a, b


def crossing_test(lat: SideLattice, lay: Layout, side: int):
    """The crossing test of a module from ``side`` on its lattice ``lat`` (the module docstring's reading)."""
    inv = lat.to_world.inverse()
    far = tuple(moved(p, inv) for p in lay.ledges[1 - side])   # the far ledge in this lattice's frame
    h = 0.5 * lat.pitch

    def far_cell(cell: Cell) -> bool:
        c = lat.center(cell)
        if lat.rule == "center":
            return float(Environment(far).sdf(c)) < 0.0
        return any(_overlaps(p, c - h, c + h) for p in far)

    def crossed(cell: Cell) -> bool:
        for f, who in lat.contacts(cell):
            if who == ENV:
                mid = lat.center(cell) + h * np.asarray(FACES[f], dtype=float)
                if mid[2] >= -0.5 * lay.radius and far_cell(add(cell, FACES[f])):
                    return True
        return False

    return crossed


@dataclasses.dataclass
class PairResult(LatticeResult):
    """A misaligned bridge's run: ``LatticeResult`` with both lattices (``lattices``) and world centers.

    ``cells`` are each module's cell in its own side's lattice (``robot_info``'s ``side``).
    """

    lattices: tuple = ()

    @property
    def centers(self) -> np.ndarray:
        """(n, 3) the modules' centers in the world, in sphere radii."""
        return np.array([self.lattices[r["side"]].world(c) for c, r in zip(self.cells, self.robot_info)]
                        ).reshape(-1, 3)

    def truss_cells(self) -> list[Cell]:
        """The cells the truss is solved over (the far side's shifted into the near numbering if they coincide)."""
        b = self.lattices[1]
        return [c if r["side"] == 0 or b.shift is None else add(c, b.shift)
                for c, r in zip(self.cells, self.robot_info)]

    def summary(self) -> dict:
        """``LatticeResult.summary`` with the far ledge's turn (degrees) and offset among the params."""
        out = super().summary()
        e = self.scenario.environment
        out["params"].update({"far_yaw": e.far_yaw, "far_offset": e.far_offset})
        return out

    def structure(self) -> dict:
        """The structure: each module's cell in its side's lattice, its world center; both lattices."""
        out = super().structure()
        for m, c in zip(out["modules"], self.centers):
            m["center"] = [round(float(x), 6) for x in c]
        for bd in out["bonds"]:
            a, f = bd["a"]
            lat = self.lattices[self.robot_info[a]["side"]]
            p = lat.center(self.cells[a]) + 0.5 * lat.pitch * np.asarray(FACES[f], dtype=float)
            bd["point"] = [round(float(x), 6) for x in lat.to_world.points(p)]
        out["lattices"] = [{"origin": [float(x) for x in lat.origin], "yaw": lat.to_world.yaw,
                            "shift": [lat.to_world.tx, lat.to_world.ty]} for lat in self.lattices]
        return out


def _join(res: PairResult, start: Cell, c, side: int, t0: float) -> dict:
    """Join the module that climbed on its side's lattice: bonds, truss, recruitment, the row."""
    lat = res.lattices[side]
    mid = len(res.cells)
    touching = lat.contacts(c.cell)
    lat.place(c.cell, mid)
    res.cells.append(c.cell)
    for f, who in touching:
        res.bonds.append((mid, f, None if who == ENV else who))
    res.pivots.append([dataclasses.replace(p, edge_point=tuple(float(x) for x in lat.to_world.points(
        np.asarray(p.edge_point))), edge_axis=tuple(float(x) for x in lat.to_world.vectors(
            np.asarray(p.edge_axis)))) for p in c.pivots])
    res.robot_info.append({"start": start, "stop_reason": c.reason, "side": side, "flips": len(c.pivots),
                           "crossed": c.reason == "crossed"})
    return solve_and_record(res, res.truss_cells(), c, t0)


def run(sc: Scenario, rng: np.random.Generator | None = None, params: LatticeParams | None = None,
        on_join=None) -> LatticeResult:
    """``core.lattice_build.run``, and a misaligned bridge (``Layout.far`` set) by ``run_misaligned``.

    Args and result as ``core.lattice_build.run``'s.
    """
    t_run = time.perf_counter()
    check(sc)
    lay = layout(sc)
    if lay.far is None:
        return lattice_build.run(sc, rng, params, on_join)
    rng = np.random.default_rng(sc.seed) if rng is None else rng
    return run_misaligned(sc, lay, rng, LatticeParams() if params is None else params, on_join, t_run)


def run_misaligned(sc: Scenario, lay: Layout, rng: np.random.Generator, params: LatticeParams, on_join,
                   t_run: float) -> PairResult:
    """Build a misaligned bridge (``lay.far`` set) with cube modules, each side on its own ledge's lattice.

    Args and result as ``core.lattice_build.run``'s (``lay``: the scenario's layout; ``t_run``: when the
    run began, ``time.perf_counter()``); the result's pivots have their edge points and axes in the world.
    """
    lats = pair(lay, params.env_rule)
    res = PairResult(sc, params, lats[0], lay, lattices=lats)
    tests = [crossing_test(lats[s], lay, s) for s in (0, 1)]
    goals = [lay.goals[0], lats[1].to_world.inverse().points(np.asarray(lay.goals[1], dtype=float))]
    return add_modules(res, lats, goals, tests, _join, rng, on_join, t_run)
