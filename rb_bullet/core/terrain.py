"""Terrain meshes made from numbers: unions of boxes, heightfield solids, OBJ text.

The bundled mesh scenarios' meshes (``tools/make_meshes.py``), the mesh
tests and the geometry study are built here, closed and outward-oriented,
so ``core.mesh`` signs their distances exactly. Engine-free; lengths in
sphere radii, z up.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np


def _merge(quads: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (n, 3) and faces (m, 3) of quads (k, 4, 3), each split in two, corners merged by position."""
    q = np.concatenate(quads).reshape(-1, 4, 3)
    corners, idx = np.unique(np.round(q.reshape(-1, 3), 9), axis=0, return_inverse=True)
    idx = idx.reshape(-1, 4)
    faces = np.concatenate([idx[:, [0, 1, 2]], idx[:, [0, 2, 3]]])
    return corners, faces


def box_union(boxes) -> tuple[np.ndarray, np.ndarray]:
    """The closed surface of a union of axis-aligned boxes, outward-oriented.

    Args:
        boxes: ``[(lo, hi), ...]``, each corner (3,) in sphere radii.

    Returns:
        ``(vertices (n, 3), faces (m, 3))``: the boundary between the boxes' union and the rest,
        on the grid of every box's coordinates (coplanar faces stay split along it).
    """
    boxes = [(np.asarray(lo, float), np.asarray(hi, float)) for lo, hi in boxes]
    axes = [np.unique(np.concatenate([[lo[k], hi[k]] for lo, hi in boxes])) for k in range(3)]
    mids = [0.5 * (a[1:] + a[:-1]) for a in axes]
    X, Y, Z = np.meshgrid(*mids, indexing="ij")
    full = np.zeros(X.shape, bool)
    for lo, hi in boxes:
        full |= (X > lo[0]) & (X < hi[0]) & (Y > lo[1]) & (Y < hi[1]) & (Z > lo[2]) & (Z < hi[2])
    pad = np.pad(full, 1)
    quads = []
    for k in range(3):
        # a face between cells i-1 and i along axis k where exactly one is full
        lo_side = np.take(pad, range(0, pad.shape[k] - 1), axis=k)
        hi_side = np.take(pad, range(1, pad.shape[k]), axis=k)
        others = [j for j in range(3) if j != k]
        sl = [slice(1, -1)] * 3
        sl[k] = slice(None)
        lo_side, hi_side = lo_side[tuple(sl)], hi_side[tuple(sl)]
        for outward, mask in ((+1, lo_side & ~hi_side), (-1, hi_side & ~lo_side)):
            ii = np.argwhere(mask)
            if not len(ii):
                continue
            a, b = others
            pos = axes[k][ii[:, k]]
            a0, a1 = axes[a][ii[:, a]], axes[a][ii[:, a] + 1]
            b0, b1 = axes[b][ii[:, b]], axes[b][ii[:, b] + 1]
            q = np.zeros((len(ii), 4, 3))
            q[:, :, k] = pos[:, None]
            # counter-clockwise seen from outside: (a, b, k) is right-handed for k = 0, 2 and left for k = 1
            ccw = (outward > 0) == (k != 1)
            order = [(a0, b0), (a1, b0), (a1, b1), (a0, b1)] if ccw else [(a0, b0), (a0, b1), (a1, b1), (a1, b0)]
            for c, (va, vb) in enumerate(order):
                q[:, c, a], q[:, c, b] = va, vb
            quads.append(q)
    return _merge(quads)


def heightfield(xs, ys, z, bottom: float) -> tuple[np.ndarray, np.ndarray]:
    """A closed solid under heights ``z`` (nx, ny) over nodes ``xs`` (nx,), ``ys`` (ny,), down to ``bottom``.

    The top is the node grid (each cell two triangles), the sides vertical, the base flat at ``bottom``.
    """
    xs, ys, z = np.asarray(xs, float), np.asarray(ys, float), np.asarray(z, float)
    if np.any(z <= bottom):
        raise ValueError("every height must lie above the bottom")
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    top = np.stack([X, Y, z], -1)
    base = np.stack([X, Y, np.full_like(z, bottom)], -1)
    quads = [np.stack([top[:-1, :-1], top[1:, :-1], top[1:, 1:], top[:-1, 1:]], 2).reshape(-1, 4, 3),
             np.stack([base[:-1, :-1], base[:-1, 1:], base[1:, 1:], base[1:, :-1]], 2).reshape(-1, 4, 3)]
    for edge, flip in ((np.s_[0, :], True), (np.s_[-1, :], False), (np.s_[:, 0], False), (np.s_[:, -1], True)):
        t, b = top[edge], base[edge]
        q = np.stack([b[:-1], b[1:], t[1:], t[:-1]], 1)
        quads.append(q[:, ::-1] if flip else q)
    return _merge(quads)


def obj_text(vertices: np.ndarray, faces: np.ndarray) -> str:
    """A Wavefront OBJ of the mesh (1-based face indices)."""
    lines = [f"v {x:.9g} {y:.9g} {z:.9g}" for x, y, z in np.asarray(vertices, float)]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in np.asarray(faces, int)]
    return "\n".join(lines) + "\n"


def write_obj(path: str | Path, vertices: np.ndarray, faces: np.ndarray) -> Path:
    """Write the mesh as OBJ text to ``path``; returns the path."""
    p = Path(path)
    p.write_text(obj_text(vertices, faces))
    return p


def slab_with_pillar(half: float = 20.0, thick: float = 2.0, pillar=(3.0, 3.0, 6.0),
                     at=(0.0, 0.0)) -> tuple[np.ndarray, np.ndarray]:
    """A square slab (top at z = 0, ``half`` wide each way, ``thick`` deep) with a box pillar on it.

    ``pillar``: its half widths in x and y and its height above the slab; ``at``: its center (x, y).
    """
    px, py, ph = pillar
    return box_union([((-half, -half, -thick), (half, half, 0.0)),
                      ((at[0] - px, at[1] - py, -thick), (at[0] + px, at[1] + py, ph))])


def stairs(steps: int = 4, rise: float = 2.0, run: float = 6.0, width: float = 30.0, start: float = 6.0,
           back: float = 20.0, thick: float = 2.0) -> tuple[np.ndarray, np.ndarray]:
    """A flat floor (top z = 0) from ``x = -back`` that climbs ``steps`` steps up +x from ``x = start``.

    Each step rises ``rise`` over ``run``; the top landing is one run long; ``width`` along y.
    """
    hw = width / 2.0
    boxes = [((-back, -hw, -thick), (start + (steps + 1) * run, hw, 0.0))]
    for i in range(steps):
        x0 = start + i * run
        boxes.append(((x0, -hw, -thick), (start + (steps + 1) * run, hw, (i + 1) * rise)))
    return box_union(boxes)


def boulders(n: int = 12, half: float = 25.0, seed: int = 0, res: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """A square field (top z = 0 away from the rocks) with ``n`` rounded boulders, as one heightfield solid.

    Each boulder is the cap of an ellipsoid (radii 2 to 4.5 across, 1.5 to 4 high) at a random
    place; where two meet the higher wins. Nodes every ``res``; the base at z = -2.
    """
    rng = np.random.default_rng(seed)
    xs = ys = np.arange(-half, half + 1e-9, res)
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    z = np.zeros_like(X)
    for _ in range(n):
        cx, cy = rng.uniform(-half + 5, half - 5, 2)
        a, h = rng.uniform(2.0, 4.5), rng.uniform(1.5, 4.0)
        r2 = ((X - cx) ** 2 + (Y - cy) ** 2) / a**2
        z = np.maximum(z, h * np.sqrt(np.clip(1.0 - r2, 0.0, None)))
    return heightfield(xs, ys, z, -2.0)


def slope(angle_deg: float = 15.0, half: float = 25.0, flat: float = 8.0) -> tuple[np.ndarray, np.ndarray]:
    """A floor, flat (z = 0) up to ``x = flat``, then rising at ``angle_deg`` up +x to ``x = half``.

    It spans ``-half..half`` in x and y.
    """
    xs = np.array([-half, flat, half])
    ys = np.array([-half, half])
    t = np.tan(np.radians(angle_deg))
    z = np.repeat(np.maximum(xs - flat, 0.0)[:, None] * t, 2, axis=1)
    return heightfield(xs, ys, z, -2.0)


def overhang(depth: float = 10.0, lip: float = 4.0, width: float = 30.0, back: float = 30.0,
             drop: float = 60.0) -> tuple[np.ndarray, np.ndarray]:
    """A cliff whose top (z = 0) ends at x = 0 in a lip ``lip`` thick that juts out over a wall set back ``depth``.

    The cliff's face below the lip is at ``x = -depth``, down to ``z = -drop``.
    """
    hw = width / 2.0
    return box_union([((-back, -hw, -drop), (-depth, hw, 0.0)), ((-back, -hw, -lip), (0.0, hw, 0.0))])
