"""The truss FEM of the paper's section 3, for cube modules: bar forces, sensed force, bond stress.

What it models (the paper's truss, its nodes put where a cube has them).
Every module has 8 nodes, its corners, fully connected by 28 pin-jointed
bars (12 edges, 12 face diagonals, 4 body diagonals), each of axial
stiffness ``k_bar / L`` (``k_bar`` is EA; the paper's 2e9 for "robot
structure elements"). Each node carries an eighth of the module's weight
along gravity (``weight``: ``cube.MASS`` sphere masses weigh ``cube.MASS``
sphere weights, the package's unit).

A face bond (two modules face to face) joins the 4 corner pairs of the
shared face. The two corners of a pair sit at one point, so no bar can join
them; each pair is *linked* by a zero-length spring of stiffness ``k_bond /
EDGE`` along every axis (as stiff as a bar of EA ``k_bond``, the paper's 1e10
for connection elements, one edge long). Merging the pair into one node is
that link's limit of infinite stiffness; it is not taken, because a merged
bond carries no force of its own and so has no stress to report. A module's
face on the environment (a support) links its 4 corners the same way to 4
fixed points at the same places.

One sparse linear solve (scipy, small deflections) gives the displacements,
then the bar forces (tension positive) and the links' forces.

Readings (named choices, the defaults first):

* ``sensed`` (``SENSED``): a module's ``sensed_force`` is the ``max`` of its 28
  bars' |axial force| (the default: where a member yields first, what a
  force-sensing module would act on), or their ``mean`` (as FireAnt3D's
  reading averages over its arms). Pin-jointed bars carry no bending, so
  there is no moment to add, unlike FireAnt3D's arms.
* ``contact`` (``CONTACTS``): a bond's stress is the von Mises stress
  ``sqrt(sigma^2 + 3 tau^2)`` of its resultant (the sum of its 4 links'
  forces and their moment about the face's center) on a section: ``face``
  (the default), the bonded square face of side ``EDGE``: ``sigma = |N| / A
  + (|M_1| + |M_2|) / S`` (A = EDGE^2, S = EDGE^3 / 6, ``M_1``, ``M_2`` the
  bending moment's components along the face's edges: the corner's stress),
  ``tau = |V| / A + |T| / (0.208 EDGE^3)`` (a square's torsion, Roark); or
  ``circle``, FireAnt3D's circular contact of radius ``contact_radius``
  (``core.truss.contact_stress``), for a like-for-like comparison.

Signs follow ``core.truss``: a bond's force is the force module ``b`` (or
the environment) exerts on module ``a``; its axis is ``a``'s outward face
normal; axial is positive in tension.

Units: lengths in sphere radii, forces in sphere weights, moments in weight
x sphere radius, stresses in weight per sphere radius squared. Imports no
physics engine.
"""
from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.linalg import spsolve

from . import cube
from .lattice import FACES
from .truss import contact_stress

#: The readings of ``sensed_force`` and of a bond's section; the first of each is the default.
SENSED = ("max", "mean")
CONTACTS = ("face", "circle")
#: Corner k of a module is at ``(2 bit - 1) EDGE / 2`` along each axis, bits ``(k & 1, k >> 1 & 1, k >> 2 & 1)``.
CORNERS = np.array([[(k >> a) & 1 for a in range(3)] for k in range(8)], dtype=float) * 2.0 - 1.0
#: The 28 bars of a module: every pair of its corners, (28, 2).
BARS = np.array(list(itertools.combinations(range(8), 2)), dtype=np.int64)
#: Torsion constant of a square section: tau_max = T / (ALPHA_SQUARE a^3) (Roark).
ALPHA_SQUARE = 0.208
# row and column offsets within a node's 3 x 3 block
_R = np.arange(3)[None, :, None]
_C = np.arange(3)[None, None, :]


def face_corners(face: int) -> np.ndarray:
    """The 4 corner indices (4,) on face ``face`` (an index into ``lattice.FACES``), in ascending order."""
    n = np.asarray(FACES[face], dtype=float)
    return np.flatnonzero(CORNERS @ n > 0)


def _mirror(corner: np.ndarray, face: int) -> np.ndarray:
    """The neighbour's corner (across ``face``) at the same point as ``corner``: the bit of the face's axis flipped."""
    axis = int(np.flatnonzero(FACES[face])[0])
    return corner ^ (1 << axis)


@dataclass(frozen=True)
class CubeTrussParams:
    """FEM parameters of the cube module (see the module docstring).

    Attributes:
        k_bar: EA of a module's bars, in weights (the paper's robot-structure 2e9).
        k_bond: EA of a bond's link, in weights: a link is a spring of ``k_bond / edge`` per sphere radius
            along each axis (the paper's connection elements, 1e10).
        weight: a module's weight, in sphere weights (``cube.MASS``), an eighth on each corner.
        edge: the module's edge, in sphere radii (``cube.EDGE``).
        sensed: ``max`` or ``mean`` over the bars' |axial| (``SENSED``).
        contact: ``face`` or ``circle``: the section of a bond's stress (``CONTACTS``).
        contact_radius: the circle's radius, in sphere radii (FireAnt3D's 0.5).
        gravity: (3,) the load's direction (only the direction is used).
    """

    k_bar: float = 2e9
    k_bond: float = 1e10
    weight: float = cube.MASS
    edge: float = cube.EDGE
    sensed: str = SENSED[0]
    contact: str = CONTACTS[0]
    contact_radius: float = 0.5
    gravity: tuple = (0.0, 0.0, -1.0)

    def __post_init__(self):
        for name in ("k_bar", "k_bond", "weight", "edge", "contact_radius"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"CubeTrussParams.{name} must be a positive number, got {v!r}")
        if self.sensed not in SENSED:
            raise ValueError(f"CubeTrussParams.sensed must be one of {', '.join(SENSED)}, got {self.sensed!r}")
        if self.contact not in CONTACTS:
            raise ValueError(f"CubeTrussParams.contact must be one of {', '.join(CONTACTS)}, got {self.contact!r}")
        g = np.asarray(self.gravity, dtype=float)
        if g.shape != (3,) or not np.all(np.isfinite(g)) or np.linalg.norm(g) == 0:
            raise ValueError(f"CubeTrussParams.gravity must be a nonzero 3-vector, got {self.gravity!r}")


@dataclass(frozen=True)
class CubeTrussResult:
    """What the solve gives.

    Attributes:
        u: (n, 8, 3) node displacements, in sphere radii.
        bar_force: (n, 28) axial force of each bar (``BARS``), tension positive, in weights.
        sensed_force: (n,) each module's reading of its bars, in weights.
        link_force: (m, 4, 3) per bond, the force on each of ``a``'s 4 face corners (``face_corners``), in weights.
        axial, shear: (m,) the bond's resultant along its axis (tension positive) and across it, in weights.
        bending, torsion: (m,) its moment about the face's center: across the axis (magnitude) and along it
            (signed), in weight x sphere radius.
        bond_stress: (m,) von Mises stress on the section (``contact``), in weight / sphere radius^2.
        peak_stress: the largest ``bond_stress`` (0 without bonds).
    """

    u: np.ndarray
    bar_force: np.ndarray
    sensed_force: np.ndarray
    link_force: np.ndarray
    axial: np.ndarray
    shear: np.ndarray
    bending: np.ndarray
    torsion: np.ndarray
    bond_stress: np.ndarray
    peak_stress: float


def solve(cells, bonds, params: CubeTrussParams = CubeTrussParams()) -> CubeTrussResult:
    """Solve the truss of modules at ``cells`` joined by ``bonds``.

    Args:
        cells: (n, 3) integer cells of the modules (positions ``edge * cell``; the origin does not matter).
        bonds: ``(a, face, b)`` each: module ``a``'s face ``face`` (an index into ``lattice.FACES``) on module
            ``b``'s opposite face, or on the environment when ``b`` is None or negative.
        params: the FEM's parameters.

    Returns:
        The displacements, bar forces, sensed forces and bond forces and stresses.

    Raises:
        ValueError: a bond naming an unknown module or face, two bonded modules not face to face, or a
            structure with no support (nothing touches the environment).
    """
    cells = np.asarray(cells, dtype=np.int64).reshape(-1, 3)
    n, a_len = len(cells), params.edge
    bonds = [(int(a), int(f), None if b is None or b < 0 else int(b)) for a, f, b in bonds]
    for a, f, b in bonds:
        if not (0 <= a < n and 0 <= f < len(FACES) and (b is None or 0 <= b < n)):
            raise ValueError(f"bond {(a, f, b)} names a module outside 0..{n - 1} or a face outside 0..5")
        if b is not None and tuple(cells[b] - cells[a]) != FACES[f]:
            raise ValueError(f"bond {(a, f, b)}: modules {a} and {b} are not face to face across face {f}")
    if n and not any(b is None for _, _, b in bonds):
        raise ValueError("the structure has no support: no module touches the environment")
    pos = a_len * cells[:, None, :] + 0.5 * a_len * CORNERS[None, :, :]         # (n, 8, 3)
    dof = 24 * n
    # the bars: k e e^T on the diagonal blocks, -k e e^T off them
    d = pos[:, BARS[:, 1]] - pos[:, BARS[:, 0]]                                 # (n, 28, 3)
    length = np.linalg.norm(d, axis=-1)
    e = d / length[..., None]
    kee = ((params.k_bar / length)[..., None, None] * e[..., :, None] * e[..., None, :]).reshape(-1, 3, 3)
    gi = (8 * np.arange(n)[:, None] + BARS[None, :, 0]).ravel()
    gj = (8 * np.arange(n)[:, None] + BARS[None, :, 1]).ravel()
    blocks = [(gi, gi, kee), (gj, gj, kee), (gi, gj, -kee), (gj, gi, -kee)]
    # the links: k I on the diagonal blocks, -k I off them (an environment link: the diagonal block only)
    k_link = params.k_bond / a_len
    la, lb = [], []
    for a, f, b in bonds:
        ca = face_corners(f)
        la.extend((8 * a + ca).tolist())
        lb.extend((8 * b + _mirror(ca, f)).tolist() if b is not None else [-1] * 4)
    la, lb = np.asarray(la, dtype=np.int64), np.asarray(lb, dtype=np.int64)
    eye = np.broadcast_to(k_link * np.eye(3), (len(la), 3, 3))
    two = lb >= 0
    blocks += [(la, la, eye), (lb[two], lb[two], eye[two]), (la[two], lb[two], -eye[two]),
               (lb[two], la[two], -eye[two])]
    rows = np.concatenate([np.broadcast_to((3 * i)[:, None, None] + _R, (len(i), 3, 3)) for i, _, _ in blocks])
    cols = np.concatenate([np.broadcast_to((3 * j)[:, None, None] + _C, (len(j), 3, 3)) for _, j, _ in blocks])
    vals = np.concatenate([m for _, _, m in blocks])
    g = np.asarray(params.gravity, dtype=float)
    load = np.tile(params.weight / 8.0 * g / np.linalg.norm(g), 8 * n)
    if n:
        K = coo_matrix((vals.ravel(), (rows.ravel(), cols.ravel())), shape=(dof, dof)).tocsc()
        u = np.asarray(spsolve(K, load), dtype=float).reshape(n, 8, 3)
    else:
        u = np.zeros((0, 8, 3))
    du = u[:, BARS[:, 1]] - u[:, BARS[:, 0]]
    bar_force = params.k_bar / length * np.einsum("nbi,nbi->nb", du, e) if n else np.zeros((0, len(BARS)))
    absf = np.abs(bar_force)
    sensed = (absf.max(axis=1) if params.sensed == "max" else absf.mean(axis=1)) if n else np.zeros(0)
    return _bonds(cells, bonds, u, pos, k_link, params, bar_force, sensed)


def _bonds(cells, bonds, u, pos, k_link, params, bar_force, sensed) -> CubeTrussResult:
    m = len(bonds)
    link = np.zeros((m, 4, 3))
    axial, shear, bending, torsion = (np.zeros(m) for _ in range(4))
    m1, m2 = np.zeros(m), np.zeros(m)
    half = 0.5 * params.edge
    for i, (a, f, b) in enumerate(bonds):
        ca = face_corners(f)
        ub = u[b, _mirror(ca, f)] if b is not None else np.zeros((4, 3))
        link[i] = k_link * (ub - u[a, ca])                       # the force b exerts on a's corners
        normal = np.asarray(FACES[f], dtype=float)
        mid = params.edge * cells[a] + half * normal
        force = link[i].sum(axis=0)
        moment = np.cross(pos[a, ca] - mid, link[i]).sum(axis=0)
        axial[i] = force @ normal
        shear[i] = np.linalg.norm(force - axial[i] * normal)
        torsion[i] = moment @ normal
        bend = moment - torsion[i] * normal
        bending[i] = np.linalg.norm(bend)
        inplane = [k for k in range(3) if normal[k] == 0]
        m1[i], m2[i] = abs(bend[inplane[0]]), abs(bend[inplane[1]])
    if params.contact == "circle":
        stress = contact_stress(axial, shear, bending, torsion, params.contact_radius)
    else:
        s = params.edge
        area, modulus = s * s, s ** 3 / 6.0
        sigma = np.abs(axial) / area + (m1 + m2) / modulus
        tau = shear / area + np.abs(torsion) / (ALPHA_SQUARE * s ** 3)
        stress = np.sqrt(sigma ** 2 + 3.0 * tau ** 2)
    return CubeTrussResult(u=u, bar_force=bar_force, sensed_force=sensed, link_force=link, axial=axial,
                           shear=shear, bending=bending, torsion=torsion, bond_stress=stress,
                           peak_stress=float(stress.max()) if m else 0.0)
