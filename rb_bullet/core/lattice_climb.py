"""ReactiveBuild's two algorithms on the lattice module, engine-free: the climb and the recruitment.

Algorithm 1 (``climb``): the module takes, pivot after pivot, the legal pivot
(``lattice.pivots``) that gets closest to the goal (its center's distance
to the goal, in sphere radii), and stops

* ``reversal``: when the next pivot would reverse, as ``REVERSALS`` reads it;
* ``recruited``: when, after a pivot, a face of a module it touches carries a
  zone value >= 1 (Algorithm 1's ``max(comm_in) >= 1``);
* ``crossed``: when the caller's test says so (a bridge's far ledge);
* ``stuck``: no legal pivot; ``budget``: ``max_flips`` pivots made
  (FireAnt3D's flip budget, ``config.GaitParams.max_flips``).

The reversal readings (the paper: "stop when the next step would move
backwards"), a named choice:

* ``progress`` (the default): no pivot gets closer to the goal than the
  module's best distance so far by ``margin``, or the best returns it to a
  cell it has been in. Evidence: on a lattice, distances tie exactly (the
  four faces of a column are one distance from a goal above it), so at a
  local best (the top of a column) the best pivots are several equal steps
  down; under ``undo`` the module then takes one at random and walks over the
  top down a side it has not visited, and stops there rather than on top.
* ``undo`` (FireAnt3D's adopted reading, ``config.Model.reversal``): the best
  pivot, closer or not, returns it to a cell it has been in.
* ``last``: the literal one-step reversal: the best pivot lands on the cell
  it just left.

Ties (pivots to equally distant cells, within ``TIE``) are broken by the
run's random generator (``ties = "random"``, the default: a fixed order would
lean every structure one way) or by ``lattice.pivots``' order (``first``).

Algorithm 2 (``zone_values``): a module's contact zones are its six faces.
Each joined module's recruit value comes from its sensed force through the
rule registered in ``core.registry.RECRUITMENT_RULES`` (``paper``:
``min(floor(B^(sensed/F - 1)), J)``); a zone's value is the largest
``recruit(s) - hops`` over the modules ``s``, a hop being a face bond or a
move between two faces of one module (Algorithm 2's -1 across a bond and -2
across a bond and on to another zone), floored at 0, as
``core.recruitment.propagate`` computes for FireAnt3D's spheres.

Units: lengths in sphere radii, forces in sphere weights.
"""
from __future__ import annotations

import heapq
from dataclasses import dataclass, field

import numpy as np

from . import cube
from .lattice import FACE_INDEX, FACES, Cell, Lattice, neg, pivots

#: Algorithm 1's reversal readings; the first is the default.
REVERSALS = ("progress", "undo", "last")
#: How ties between equally good pivots are broken; the first is the default.
TIES = ("random", "first")
#: Distances within this of the best tie, in sphere radii.
TIE = 1e-9


def zone_values(recruit, bonds, n: int) -> np.ndarray:
    """The zone values (n, 6) at Algorithm 2's fixed point, faces as zones.

    Args:
        recruit: (n,) non-negative integer recruit values.
        bonds: ``(a, face, b)``: module ``a``'s face ``face`` on module ``b``'s opposite face; environment
            bonds (``b`` None or negative) carry no messages.
        n: modules.

    Returns:
        (n, 6) int64: ``max(0, max_s recruit(s) - hops(s, zone))``.
    """
    r = np.asarray(recruit, dtype=np.int64).reshape(-1)
    if len(r) != n:
        raise ValueError(f"recruit has {len(r)} values for {n} modules")
    if n and r.min() < 0:
        raise ValueError(f"recruit values must be >= 0, got {r.min()}")
    across = {}
    for a, f, b in bonds:
        if b is None or b < 0:
            continue
        za, zb = 6 * a + f, 6 * b + FACE_INDEX[neg(FACES[f])]
        across.setdefault(za, []).append(zb)
        across.setdefault(zb, []).append(za)
    value = np.repeat(r, 6)
    heap = [(-int(v), z) for z, v in enumerate(value) if v > 1]
    heapq.heapify(heap)
    while heap:  # the largest value first: a zone's value is final when it is popped
        v, z = heapq.heappop(heap)
        v = -v
        if v != value[z] or v <= 1:
            continue
        base = 6 * (z // 6)
        for y in across.get(z, []) + [base + k for k in range(6) if base + k != z]:
            if value[y] < v - 1:
                value[y] = v - 1
                heapq.heappush(heap, (-(v - 1), y))
    return value.reshape(n, 6)


def recruited(lat: Lattice, cell: Cell, zones) -> bool:
    """Algorithm 1's test: a module at ``cell`` touches a module face whose zone value is >= 1."""
    if zones is None or not len(zones):
        return False
    for f, who in lat.contacts(cell):
        if who != "env" and zones[who, FACE_INDEX[neg(FACES[f])]] >= 1:
            return True
    return False


@dataclass(frozen=True)
class ClimbParams:
    """How a module climbs (Algorithm 1 on the lattice); see the module docstring and ``core.lattice``.

    Attributes:
        reversal: one of ``REVERSALS``.
        ties: one of ``TIES``.
        margin: the ``progress`` reading's margin, in sphere radii: 0 (a pivot must be closer by more than
            ``TIE``). FireAnt3D's 0.05 (``config.GaitParams.margin``) guards predicted poses against noise; lattice
            distances are exact, and a step along a ledge toward a goal 600 below gains only 0.03.
        max_flips: the pivot budget of one module (``config.GaitParams.max_flips``).
        clearance: which cells a pivot needs free (``lattice.CLEARANCES``).
        hang: whether a module may end a pivot with every contact above it.
    """

    reversal: str = REVERSALS[0]
    ties: str = TIES[0]
    margin: float = 0.0
    max_flips: int = 200
    clearance: str = "swept"
    hang: bool = True

    def __post_init__(self):
        if self.reversal not in REVERSALS:
            raise ValueError(f"reversal must be one of {', '.join(REVERSALS)}, got {self.reversal!r}")
        if self.ties not in TIES:
            raise ValueError(f"ties must be one of {', '.join(TIES)}, got {self.ties!r}")
        if not isinstance(self.max_flips, int) or isinstance(self.max_flips, bool) or self.max_flips < 1:
            raise ValueError(f"max_flips must be an integer >= 1, got {self.max_flips!r}")
        if not (isinstance(self.margin, (int, float)) and self.margin >= 0):
            raise ValueError(f"margin must be a number >= 0 of sphere radii, got {self.margin!r}")


@dataclass
class Climb:
    """One module's climb.

    Attributes:
        start: the cell it started in.
        cell: the cell it stopped in.
        pivots: the pivots it made, in order (``cube.Pivot``).
        reason: why it stopped (``reversal``, ``recruited``, ``crossed``, ``stuck``, ``budget``).
    """

    start: Cell
    cell: Cell
    pivots: list = field(default_factory=list)
    reason: str = ""


def climb(lat: Lattice, start: Cell, goal, zones, params: ClimbParams, rng: np.random.Generator,
          crossed=None) -> Climb:
    """Algorithm 1 for a module at ``start`` (not in ``lat.modules``), toward ``goal`` (3,), in sphere radii.

    Args:
        lat: the lattice with the joined modules.
        start: the module's first cell.
        goal: its goal point (3,), in sphere radii.
        zones: (n, 6) the joined modules' zone values (``zone_values``), or None.
        params: how it climbs.
        rng: the run's generator (drawn only to break ties).
        crossed: ``crossed(cell) -> bool``, checked after each pivot (None: never).

    Returns:
        The climb: where it stopped, its pivots and why.
    """
    goal = np.asarray(goal, dtype=float)
    out = Climb(start, start)
    visited, prev = {start}, None
    best_so_far = float(np.linalg.norm(lat.center(start) - goal))
    while True:
        if len(out.pivots) >= params.max_flips:
            out.reason = "budget"
            return out
        cands = pivots(lat, out.cell, params.clearance, params.hang)
        if not cands:
            out.reason = "stuck"
            return out
        dist = np.linalg.norm(np.stack([lat.center(p.end) for p in cands]) - goal, axis=1)
        low = float(dist.min())
        ties = [p for p, d in zip(cands, dist.tolist()) if d <= low + TIE]
        best = ties[0] if len(ties) == 1 or params.ties == "first" else ties[int(rng.integers(len(ties)))]
        if _reverses(best, low, best_so_far, visited, prev, params):
            out.reason = "reversal"
            return out
        prev, out.cell = out.cell, best.end
        visited.add(best.end)
        out.pivots.append(best)
        best_so_far = min(best_so_far, low)
        if crossed is not None and crossed(out.cell):
            out.reason = "crossed"
            return out
        if recruited(lat, out.cell, zones):
            out.reason = "recruited"
            return out


def _reverses(best: cube.Pivot, low: float, best_so_far: float, visited, prev, params: ClimbParams) -> bool:
    if params.reversal == "last":
        return best.end == prev
    back = best.end in visited
    if params.reversal == "undo":
        return back
    return back or not (low < best_so_far - max(params.margin, TIE))

