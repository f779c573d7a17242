"""The lattice on a mesh environment, and starts in a spawn area: cells read from a triangle mesh.

What it holds. ``MeshLattice``: a ``core.lattice.Lattice`` whose environment
may hold ``core.mesh.TriMesh`` solids beside the planes, boxes and cylinders;
``mesh_cells`` voxelizes a mesh by the lattice's rules; ``for_layout`` is
``core.lattice.for_layout`` for any layout (a mesh's ground is its top
surface under the spawn area's middle); ``area_cell`` draws a module's start
in a scenario's ``[spawn] area``. It imports no physics engine.

The rules (as ``core.lattice.ENV_RULES`` reads them for the primitives):

* ``overlap`` (the default): a cell is the environment's when the mesh's
  solid overlaps its interior deeper than ``lattice.TOL``. Exact for a
  closed, outward-oriented mesh: the open cube (shrunk by ``TOL``) meets the
  solid if and only if its center is inside (``TriMesh.sdf`` < 0) or a
  triangle crosses it (the separating-axis test of a triangle against a box:
  the box's 3 face normals, the triangle's normal and the 9 cross products
  of their edges; Akenine-Moeller, "Fast 3D triangle-box overlap testing",
  2001). A cell whose center lies farther than its half diagonal from the
  surface is decided by the sign alone.
* ``center``: when the solid holds the cell's center.

Starts in an area (``area_cell``): a uniform point of the rectangle (side 1
mirrored in x, as ``core.spawn.area_of``), and in its column the cell just
above the environment's highest cell there (the module rests on the
ground's cell); refused when the column has no environment, the cell is
held, or a module holds one of the 26 cells around it.

Units: lengths in sphere radii.
"""
from __future__ import annotations

import math

import numpy as np

from . import cube
from .env import Environment, Plane
from .envspec import ScenarioError
from .lattice import ENV_RULES, TOL, Cell, Lattice, _overlaps
from .lattice import for_layout as _plain_layout
from .layout import NoStart
from .mesh import TriMesh
from .spawn import area_of, bounds

#: Start attempts in an area before the run ends with ``no_start`` (as ``core.lattice_build.TRIES``).
TRIES = 100
#: The deepest a column is searched for the ground below the environment's top, in cells.
MAX_COLUMN = 1000


def _separated(axis: np.ndarray, v0, v1, v2, h: float) -> np.ndarray:
    """Per triangle (n,): whether ``axis`` (n, 3) separates triangle ``(v0, v1, v2)`` from the box ``|x| < h``.

    Touching counts as separated (the box is open); a zero axis separates nothing.
    """
    p0, p1, p2 = (np.einsum("ij,ij->i", axis, v) for v in (v0, v1, v2))
    r = h * np.abs(axis).sum(axis=1)
    lo, hi = np.minimum(np.minimum(p0, p1), p2), np.maximum(np.maximum(p0, p1), p2)
    nonzero = np.abs(axis).sum(axis=1) > 1e-12
    return nonzero & ((lo >= r) | (hi <= -r))


def triangles_cross_box(a: np.ndarray, b: np.ndarray, c: np.ndarray, center, h: float) -> np.ndarray:
    """Whether each triangle ``(a, b, c)`` (n, 3 each) meets the open cube of half edge ``h`` at ``center``.

    The separating-axis test (13 axes); the cube is open: a triangle only touching its surface does not meet it.
    """
    c0 = np.asarray(center, dtype=float)
    v0, v1, v2 = a - c0, b - c0, c - c0
    e = (v1 - v0, v2 - v1, v0 - v2)
    apart = np.zeros(len(a), dtype=bool)
    for k in range(3):  # the box's face normals
        ax = np.zeros_like(v0)
        ax[:, k] = 1.0
        apart |= _separated(ax, v0, v1, v2, h)
    apart |= _separated(np.cross(e[0], e[1]), v0, v1, v2, h)  # the triangle's normal
    for k in range(3):
        unit = np.zeros(3)
        unit[k] = 1.0
        for edge in e:
            apart |= _separated(np.cross(unit, edge), v0, v1, v2, h)
    return ~apart


def mesh_cells(mesh: TriMesh, origin, pitch: float = cube.EDGE, rule: str = ENV_RULES[0]) -> set[Cell]:
    """Every cell of the lattice (``origin``: cell (0, 0, 0)'s center; ``pitch``) that is the mesh's by ``rule``.

    Only cells within the mesh's bounds can be; each is decided as the module docstring says.
    """
    if rule not in ENV_RULES:
        raise ValueError(f"env rule must be one of {', '.join(ENV_RULES)}, got {rule!r}")
    o = np.asarray(origin, dtype=float).reshape(3)
    h = 0.5 * pitch
    lo = np.floor((mesh.lo - o) / pitch + 0.5).astype(int) - 1
    hi = np.ceil((mesh.hi - o) / pitch - 0.5).astype(int) + 1
    idx = np.stack(np.meshgrid(*(np.arange(lo[k], hi[k] + 1) for k in range(3)), indexing="ij"), -1).reshape(-1, 3)
    centers = o + pitch * idx
    d = mesh.sdf(centers)
    inside = d < 0.0
    out = {tuple(int(x) for x in i) for i in idx[inside]}
    if rule == "center":
        return out
    near = ~inside & (d < h * math.sqrt(3.0))
    a, b, c = mesh._a, mesh._b, mesh._c
    tlo, thi = np.minimum(np.minimum(a, b), c), np.maximum(np.maximum(a, b), c)
    hs = h - TOL  # the open cube, shrunk by the tolerance: touching is not overlapping
    for i, ctr in zip(idx[near], centers[near]):
        cand = np.all((tlo < ctr + hs) & (thi > ctr - hs), axis=1)
        if cand.any() and triangles_cross_box(a[cand], b[cand], c[cand], ctr, hs).any():
            out.add(tuple(int(x) for x in i))
    return out


class MeshLattice(Lattice):
    """A ``Lattice`` whose environment may hold meshes (``core.mesh.TriMesh``) beside the primitives.

    Args:
        env: the environment; its meshes are voxelized once (``mesh_cells``), its other primitives
            decided cell by cell as ``Lattice`` decides them.
        origin, rule, pitch: as ``Lattice``'s.
    """

    def __init__(self, env: Environment, origin=(0.0, 0.0, 0.0), rule: str = ENV_RULES[0],
                 pitch: float = cube.EDGE):
        meshes = [p for p in env.primitives if isinstance(p, TriMesh)]
        others = Environment(tuple(p for p in env.primitives if not isinstance(p, TriMesh)))
        super().__init__(others, origin, rule, pitch)
        self.env, self._others = env, others
        self._mesh_cells: set[Cell] = set()
        for m in meshes:
            self._mesh_cells |= mesh_cells(m, self.origin, self.pitch, rule)

    def is_env(self, cell: Cell) -> bool:
        """Whether ``cell`` is the environment's: a mesh's (voxelized) or a primitive's, by ``rule``."""
        got = self._env.get(cell)
        if got is None:
            got = cell in self._mesh_cells
            if not got and self._others.primitives:
                c = self.center(cell)
                if self.rule == "center":
                    got = float(self._others.sdf(c)) < 0.0
                else:
                    got = any(_overlaps(p, c - 0.5 * self.pitch, c + 0.5 * self.pitch)
                              for p in self._others.primitives)
            self._env[cell] = got
        return got


def ground_z(mesh: TriMesh, xy, iters: int = 60) -> np.ndarray:
    """The top surface's height (n,) over points ``xy`` (n, 2), by bisection of the signed distance.

    For a solid with one top surface per column (a heightfield solid); NaN where the column misses it.
    """
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    z_hi = np.full(len(xy), float(mesh.hi[2]) + 1.0)
    z_lo = np.full(len(xy), float(mesh.lo[2]) + 1e-9)
    pts = lambda z: np.column_stack([xy, z])  # noqa: E731
    hit = mesh.sdf(pts(z_lo)) < 0.0
    for _ in range(iters):
        mid = 0.5 * (z_hi + z_lo)
        ins = mesh.sdf(pts(mid)) < 0.0
        z_lo, z_hi = np.where(ins, mid, z_lo), np.where(ins, z_hi, mid)
    return np.where(hit, 0.5 * (z_lo + z_hi), np.nan)


def ground_height(lay, area=None) -> float | None:
    """The lowest top of the layout's meshes over ``area`` (a 9 x 9 grid of its points; (0, 0) when None).

    None where no point of the grid has a mesh under it.
    """
    if area is None:
        xy = np.zeros((1, 2))
    else:
        xs, ys = (np.linspace(area[0][k], area[1][k], 9) for k in range(2))
        xy = np.column_stack([g.ravel() for g in np.meshgrid(xs, ys)])
    tops = np.full(len(xy), -np.inf)
    for m in (p for p in lay.env.primitives if isinstance(p, TriMesh)):
        tops = np.fmax(tops, ground_z(m, xy))
    tops = tops[np.isfinite(tops)]
    return float(tops.min()) if len(tops) else None


def check_ground(sc) -> None:
    """Refuse a mesh scenario with no ground under its spawn area for the lattice (one ``ScenarioError`` line)."""
    from .layout import layout

    area = sc.spawn.area
    if ground_height(layout(sc), area) is None:
        where = "(0, 0)" if area is None else f"the spawn area {[list(c) for c in area]}"
        raise ScenarioError(f"the cube robot's lattice needs the mesh's ground under {where}; there is none")


def for_layout(lay, rule: str = ENV_RULES[0], area=None) -> Lattice:
    """The lattice of a layout: ``core.lattice.for_layout``'s, or on a mesh a ``MeshLattice``.

    On a mesh, cell (0, 0, 0) rests on the lowest ground under ``area`` (the spawn area, by
    ``ground_height``; the point (0, 0) when None), centered on y = 0 and on x = 0 (or, where the
    layout has edges, with side 0's edge on a cell boundary, as ``core.lattice.for_layout`` puts it):
    the ground's top is a cell boundary there, as the plane's is. A layout without a mesh gets
    ``core.lattice.for_layout``'s lattice unchanged.

    Raises:
        ScenarioError: no ground under the area.
    """
    if not any(isinstance(p, TriMesh) for p in lay.env.primitives):
        return _plain_layout(lay, rule)
    ground = ground_height(lay, area)
    if ground is None:
        raise ScenarioError("the cube robot's lattice needs the mesh's ground under the spawn area; there is none")
    h = 0.5 * cube.EDGE
    x0 = float(lay.edges[0]) + float(lay.radius) + h if lay.edges else 0.0
    return MeshLattice(lay.env, (x0, 0.0, ground + h), rule)


def _near_module(lat: Lattice, cell: Cell) -> bool:
    return any((cell[0] + i, cell[1] + j, cell[2] + k) in lat.modules
               for i in (-1, 0, 1) for j in (-1, 0, 1) for k in (-1, 0, 1))


def column_top(lat: Lattice, i: int, j: int) -> Cell | None:
    """The cell just above the highest environment cell of column ``(i, j)``, or None (no environment there)."""
    lo, hi = bounds(lat.env)
    k = lat.cell_of((0.0, 0.0, hi))[2] + 1
    k_floor = lat.cell_of((0.0, 0.0, lo))[2] - 1 if math.isfinite(lo) else k - MAX_COLUMN
    while k > k_floor:
        if lat.is_env((i, j, k - 1)):
            return (i, j, k)
        k -= 1
    return None


def area_cell(area, lat: Lattice, side: int, rng: np.random.Generator) -> Cell:
    """A start cell in the spawn area, as the module docstring says.

    Args:
        area: ``((xmin, ymin), (xmax, ymax))``, in sphere radii.
        lat: the lattice, its modules placed.
        side: the spawn side (1 mirrors the area in x).
        rng: the run's generator (draws x, then y, per try).

    Raises:
        NoStart: no such cell after ``TRIES`` tries.
    """
    lo, hi = area_of(area, side)
    for _ in range(TRIES):
        x, y = rng.uniform(lo[0], hi[0]), rng.uniform(lo[1], hi[1])
        c = lat.cell_of((x, y, lat.origin[2]))
        cell = column_top(lat, c[0], c[1])
        if cell is not None and lat.free(cell) and not _near_module(lat, cell):
            return cell
    raise NoStart("could not find a free start cell for a new module in the spawn area")


def underside(cells_or_centers, kind: str, xy: np.ndarray, half: float) -> np.ndarray:
    """The structure's underside (n,) over points ``xy`` (n, 2): the lowest point of its bodies above each.

    ``kind``: ``"cube"`` (``cells_or_centers`` the modules' centers (m, 3); a module's underside is its
    bottom face, ``half`` below its center, over its square of half edge ``half``) or ``"sphere"`` (the
    spheres' centers (m, 3), radius ``half``: ``z - sqrt(half^2 - r^2)`` within ``r < half``). Inf where
    no body lies above.
    """
    c = np.asarray(cells_or_centers, dtype=float).reshape(-1, 3)
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    out = np.full(len(xy), np.inf)
    for p in c:
        d = xy - p[:2]
        if kind == "cube":
            m = np.all(np.abs(d) < half, axis=1)
            z = np.full(len(xy), p[2] - half)
        else:
            r2 = np.einsum("ij,ij->i", d, d)
            m = r2 < half * half
            z = p[2] - np.sqrt(np.clip(half * half - r2, 0.0, None))
        out = np.where(m, np.minimum(out, z), out)
    return out


def ground_under(env: Environment, xy: np.ndarray) -> np.ndarray:
    """The environment's top (n,) over points ``xy`` (n, 2): a plane's height or a mesh's top surface."""
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    out = np.full(len(xy), -np.inf)
    for p in env.primitives:
        if isinstance(p, Plane):
            out = np.maximum(out, p.height)
        elif isinstance(p, TriMesh):
            out = np.fmax(out, ground_z(p, xy))
        else:
            raise ValueError(f"the ground under a structure is read from planes and meshes, not {type(p).__name__}")
    return out

