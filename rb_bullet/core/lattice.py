"""The cube module's lattice, engine-free: cells, the environment as cells, and the pivots between cells.

What it holds. Cells ``(i, j, k)`` of pitch ``cube.EDGE``; cell ``(i, j, k)``
is the cube of edge ``EDGE`` centered at ``origin + EDGE * (i, j, k)``. Each
cell is free, held by a module (its id), or part of the environment. The
environment (``core.env.Environment``: planes, boxes, cylinders) becomes
cells by a named rule (``ENV_RULES``). ``pivots`` lists the moves of the
pivoting-cube model from a cell, as ``cube.Pivot``.

What it does not hold: forces (``core.lattice_truss``), the climbing policy
and recruitment (``core.lattice_climb``), the build loop
(``core.lattice_build``). It imports no physics engine.

The origin (``for_layout``). The ground's top face is a cell boundary, so
modules in layer ``k = 0`` rest on the ground: the plane's height, or for a
ledge the top of its first primitive (its slab). Where the layout has edges
(a ledge, a bridge), the outer face of side 0's edge cylinder (``edge +
radius``) is a cell boundary too, so that side's ledge ends on the lattice; a
bridge's far ledge lies where the gap puts it, generally off the lattice
(the misalignment the paper's section 1 warns of). Cells are centered on
``y = 0``, where the goals lie.

The environment as cells (``ENV_RULES``, a named choice; the paper has no
lattice):

* ``overlap`` (the default): a cell is the environment's when any solid
  overlaps its interior. Cells left to modules never overlap the true
  geometry, so a run's pivots can be replayed by a physics engine without a
  module entering the environment; the price is that a rounded or off-lattice
  edge grows out to the next cell boundary (by up to one ``EDGE``).
* ``center``: when the solid holds the cell's center (the nearest
  voxelization; a module may then overlap the true geometry by up to
  ``EDGE / 2``).

The pivots (the pivoting-cube model, as 3D M-Blocks move). A module at cell
``c`` turns rigidly about one of its edges, shared with a *supporting
neighbour*: a face neighbour ``c + s`` held by a module or the environment
(the edge lies on that shared face, on the side facing direction ``t``, ``t``
perpendicular to ``s``). Turning toward ``t``, it lands

* after 90 degrees on ``c + t`` (a step along the surface of the neighbour,
  or, with the neighbour a wall beside it and ``t`` up, a step up the wall),
* after 180 degrees on ``c + t + s`` (over the neighbour's convex edge, onto
  its face that looks along ``t``).

Rules, each with the evidence:

* The target cell is free.
* ``clearance`` (``CLEARANCES``): ``swept`` (the default) asks every cell the
  turning cube passes through to be free: for 90 degrees, besides the target,
  the cells one ``-s`` ("up", away from the neighbour) from the start and
  from the target; for 180 degrees also the cell between (``c + t``), the
  cell up from it, and the two beyond it along ``t`` (``c + 2t`` and ``c + 2t
  + s``). These are the cells a cube of edge ``a`` rotating about its edge
  sweeps (its far corner travels on a radius ``a sqrt 2``); a rigid module,
  as an M-Block is, passes through them, so the engine's replay collides
  with nothing. ``path`` is the lenient reading of the sliding-cube model:
  only the target and, for 180 degrees, the cell between.
* After the move the module is in face contact with something (a module or
  the environment) other than the cell it left.
* ``hang`` (default True, as ``config.GaitParams.hang``): a module may end
  with all its contacts above it, hanging under a ceiling, held there by its
  face-to-face bond (modules bond face to face, to each other and to the
  environment, as FireAnt3D's spheres do); with False such a move is refused.

A pivot's ``edge_axis`` is ``t x s`` and its ``angle`` is positive (+pi/2 or
+pi, right-hand rule): the turn that takes the module's center from ``c`` to
its target about ``edge_point = center(c) + (s + t) EDGE / 2``.

Units: lengths in sphere radii (as everywhere in the package), angles in radians.
"""
from __future__ import annotations

import math

import numpy as np

from . import cube
from .env import Box, Cylinder, Environment, Plane, Turned

Cell = tuple[int, int, int]

#: How the environment becomes cells (see the module docstring); the first is the default.
ENV_RULES = ("overlap", "center")
#: Which cells a pivot needs free (see the module docstring); the first is the default.
CLEARANCES = ("swept", "path")
#: Face normals as integer tuples, in ``cube.FACE_NORMALS`` order (+x, -x, +y, -y, +z, -z).
FACES: tuple[Cell, ...] = tuple(tuple(int(x) for x in n) for n in cube.FACE_NORMALS)
#: Index of each face normal in ``FACES``.
FACE_INDEX = {n: i for i, n in enumerate(FACES)}
#: A solid's overlap of a cell counts only beyond this depth, in sphere radii (touching is not overlapping).
TOL = 1e-9
#: The environment marker in ``Lattice.at``.
ENV = "env"


def add(a: Cell, b: Cell, k: int = 1) -> Cell:
    """The cell ``a + k b``."""
    return (a[0] + k * b[0], a[1] + k * b[1], a[2] + k * b[2])


def neg(a: Cell) -> Cell:
    """The direction ``-a``."""
    return (-a[0], -a[1], -a[2])


def cross(a: Cell, b: Cell) -> Cell:
    """The cross product ``a x b`` of two integer directions."""
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _overlaps(prim, lo: np.ndarray, hi: np.ndarray) -> bool:
    """Whether the solid of ``prim`` overlaps the open box ``(lo, hi)`` (3,) each, deeper than ``TOL``."""
    if isinstance(prim, Turned):  # a turned box or cylinder (a bridge's turned far ledge)
        return prim.overlaps_box(lo, hi, TOL)
    if isinstance(prim, Plane):
        return bool(lo[2] < prim.height - TOL)
    if isinstance(prim, Box):
        c, h = np.asarray(prim.center), np.asarray(prim.half)
        return bool(np.all(lo < c + h - TOL) and np.all(hi > c - h + TOL))
    if isinstance(prim, Cylinder):
        a = prim._ax
        c = np.asarray(prim.center)
        if not (lo[a] < c[a] + prim.half_length - TOL and hi[a] > c[a] - prim.half_length + TOL):
            return False
        o = [i for i in range(3) if i != a]
        near = np.clip(c[o], lo[o], hi[o])  # the cross-section's point nearest the axis
        return bool(np.linalg.norm(near - c[o]) < prim.radius - TOL)
    raise ValueError(f"the lattice takes planes, boxes and cylinders, not {type(prim).__name__} "
                     f"(a mesh environment has no cells yet)")


def _top(prim) -> float:
    if isinstance(prim, Turned):  # turning about the vertical keeps the top
        return _top(prim.inner)
    if isinstance(prim, Plane):
        return float(prim.height)
    if isinstance(prim, Box):
        return float(prim.center[2] + prim.half[2])
    if isinstance(prim, Cylinder):
        return float(prim.center[2] + prim.radius)
    raise ValueError(f"the lattice takes planes, boxes and cylinders, not {type(prim).__name__} "
                     f"(a mesh environment has no cells yet)")


class Lattice:
    """The cells: the environment's (computed on demand, kept) and the modules'.

    Args:
        env: the environment (planes, boxes, cylinders), in sphere radii.
        origin: (3,) the center of cell (0, 0, 0), in sphere radii.
        rule: how the environment becomes cells, one of ``ENV_RULES``.
        pitch: the cell edge, in sphere radii (``cube.EDGE``).

    Attributes:
        modules: cell -> module id of every module placed (``place``).

    Raises:
        ValueError: an unknown rule, a pitch that is not positive, or a primitive the lattice cannot take.
    """

    def __init__(self, env: Environment, origin=(0.0, 0.0, 0.0), rule: str = ENV_RULES[0],
                 pitch: float = cube.EDGE):
        if rule not in ENV_RULES:
            raise ValueError(f"env rule must be one of {', '.join(ENV_RULES)}, got {rule!r}")
        if not (isinstance(pitch, (int, float)) and math.isfinite(pitch) and pitch > 0):
            raise ValueError(f"pitch must be a positive number of sphere radii, got {pitch!r}")
        for prim in env.primitives:
            _top(prim)  # refuses what the lattice cannot take, now
        self.env, self.rule, self.pitch = env, rule, float(pitch)
        self.origin = np.asarray(origin, dtype=float).reshape(3)
        self.modules: dict[Cell, int] = {}
        self._env: dict[Cell, bool] = {}

    def center(self, cell: Cell) -> np.ndarray:
        """The center (3,) of ``cell``, in sphere radii."""
        return self.origin + self.pitch * np.asarray(cell, dtype=float)

    def cell_of(self, point) -> Cell:
        """The cell whose cube holds ``point`` (3,) (the nearest center)."""
        q = np.rint((np.asarray(point, dtype=float) - self.origin) / self.pitch)
        return (int(q[0]), int(q[1]), int(q[2]))

    def is_env(self, cell: Cell) -> bool:
        """Whether ``cell`` is the environment's, by ``rule``."""
        got = self._env.get(cell)
        if got is None:
            c = self.center(cell)
            if self.rule == "center":
                got = bool(self.env.primitives) and float(self.env.sdf(c)) < 0.0
            else:
                h = 0.5 * self.pitch
                got = any(_overlaps(p, c - h, c + h) for p in self.env.primitives)
            self._env[cell] = got
        return got

    def at(self, cell: Cell):
        """What holds ``cell``: a module id, ``ENV``, or None (free)."""
        m = self.modules.get(cell)
        if m is not None:
            return m
        return ENV if self.is_env(cell) else None

    def free(self, cell: Cell) -> bool:
        """Whether ``cell`` is free (neither a module's nor the environment's)."""
        return cell not in self.modules and not self.is_env(cell)

    def place(self, cell: Cell, module: int) -> None:
        """Put module ``module`` in ``cell``.

        Raises:
            ValueError: the cell is not free.
        """
        if not self.free(cell):
            raise ValueError(f"cell {cell} is not free (held by {self.at(cell)!r})")
        self.modules[cell] = module

    def contacts(self, cell: Cell) -> list[tuple[int, object]]:
        """The face contacts of a module in ``cell``: ``(face index, partner)``, partner a module id or ``ENV``."""
        out = []
        for f, n in enumerate(FACES):
            who = self.at(add(cell, n))
            if who is not None:
                out.append((f, who))
        return out


def for_layout(lay, rule: str = ENV_RULES[0]) -> Lattice:
    """The lattice of a layout (``core.layout.Layout``), its origin as the module docstring says.

    Raises:
        ValueError: an environment without primitives, or with one the lattice cannot take (a mesh).
    """
    prims = lay.env.primitives
    if not prims:
        raise ValueError("the lattice needs an environment with a ground")
    planes = [p for p in prims if isinstance(p, Plane)]
    ground = _top(planes[0] if planes else prims[0])
    x0 = float(lay.edges[0]) + float(lay.radius) if lay.edges else 0.0
    h = 0.5 * cube.EDGE
    origin = (x0 + h if lay.edges else 0.0, 0.0, ground + h)
    return Lattice(lay.env, origin, rule)


def _sweep(start: Cell, s: Cell, t: Cell, quarter_turns: int, clearance: str) -> tuple[Cell, list[Cell]]:
    """The target and the cells that must be free (target included) for a pivot from ``start``."""
    up = neg(s)
    if quarter_turns == 1:
        target = add(start, t)
        need = [target] if clearance == "path" else [target, add(start, up), add(target, up)]
    else:
        mid = add(start, t)
        target = add(mid, s)
        need = [target, mid]
        if clearance == "swept":
            need += [add(start, up), add(mid, up), add(mid, t), add(add(mid, t), s)]
    return target, need


def pivots(lat: Lattice, start: Cell, clearance: str = CLEARANCES[0], hang: bool = True) -> list[cube.Pivot]:
    """Every legal pivot of a module at ``start`` (the module itself not in ``lat.modules``).

    Listed in a fixed order: support ``s`` over ``FACES``, then direction
    ``t`` over ``FACES``, the 90-degree turn before the 180-degree one.

    Args:
        lat: the lattice (modules and environment), without the moving module.
        start: the module's cell.
        clearance: which cells the turn needs free (``CLEARANCES``).
        hang: whether it may end with every contact above it.

    Returns:
        The legal pivots, as ``cube.Pivot`` (``edge_point`` in sphere radii, world frame).
    """
    if clearance not in CLEARANCES:
        raise ValueError(f"clearance must be one of {', '.join(CLEARANCES)}, got {clearance!r}")
    out = []
    h = 0.5 * lat.pitch
    for s in FACES:
        if lat.at(add(start, s)) is None:
            continue  # no supporting neighbour there (a module or the environment holds none)
        for t in FACES:
            if t == s or t == neg(s):
                continue
            for quarter_turns in (1, 2):
                target, need = _sweep(start, s, t, quarter_turns, clearance)
                if not all(lat.free(c) for c in need):
                    continue
                touching = [FACES[f] for f, _ in lat.contacts(target) if add(target, FACES[f]) != start]
                if not touching or (not hang and all(n == (0, 0, 1) for n in touching)):
                    continue
                point = lat.center(start) + h * np.add(s, t)
                out.append(cube.Pivot(start=start, end=target,
                                      edge_point=tuple(float(x) for x in point),
                                      edge_axis=tuple(float(x) for x in cross(t, s)),
                                      angle=quarter_turns * math.pi / 2))
    return out


def rotate(point, pivot: cube.Pivot, fraction: float = 1.0) -> np.ndarray:
    """``point`` (3,) turned about the pivot's edge by ``fraction`` of its angle (Rodrigues), in sphere radii."""
    k = np.asarray(pivot.edge_axis, dtype=float)
    p0 = np.asarray(pivot.edge_point, dtype=float)
    v = np.asarray(point, dtype=float) - p0
    th = fraction * pivot.angle
    return p0 + v * math.cos(th) + np.cross(k, v) * math.sin(th) + k * np.dot(k, v) * (1 - math.cos(th))
