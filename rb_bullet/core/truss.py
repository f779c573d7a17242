"""The truss FEM of the ReactiveBuild paper, section 3: forces in robots and bonds.

What it models. Four nodes in a regular tetrahedron sit at every robot
center, every sphere center and every environment contact point (the last
fixed). Pin-jointed linear truss elements (tension/compression only) join:
the nodes of each tetrahedron among themselves (6 per tetrahedron, stiffness
``k_sphere``); each sphere's nodes to its robot's center nodes (16 per arm,
``k_arm``); the nodes of two bonded spheres (16 per bond, ``k_bond``); a
sphere's nodes to its environment contact's nodes (16, ``k_bond``). Every
sphere node carries ``node_load`` along gravity; center nodes carry none.
One sparse linear solve (small deflections) gives the displacements; the
element forces then give, per connection, an axial and a shear force and a
torsion and a bending moment.

What it does not model: contact without a bond, friction, large
deflections, dynamics. It imports no physics engine.

Units: lengths in sphere radii; forces in sphere weights (a sphere weighs
``4 * node_load``, 1 by default); moments in weight x sphere radius, divided
by ``moment_unit`` where they enter ``sensed_force``; stress in weight per
sphere radius squared. Stiffnesses are EA (force), so an element of length
L has axial stiffness EA / L.

Sign conventions. A connection joins tetrahedron A to tetrahedron B: A is
the robot's center for an arm (B its sphere) and sphere ``bond.a`` for a
bond (B sphere ``bond.b`` or the environment contact). The connection's
force F is the sum of its element forces acting on A's nodes: the force B
exerts on A. Its axis is the unit vector from A's point to B's point
(center -> sphere, sphere a -> sphere b, sphere -> contact point). Axial =
F . axis, positive in tension (B pulls A towards it), negative in
compression; shear = |F - axial axis| >= 0. The moment M of those forces is
taken about the robot's center for an arm and about the bond's contact
point for a bond, so that a bond's values do not depend on which sphere is
called ``a`` (the paper does not say; about sphere a's center the bending
would change with the order the bonds were recorded in); torsion = M . axis
(signed, right hand about the axis); bending = |M - torsion axis| >= 0.

Robots with no load path to the environment are left out of the solve and
reported (``TrussResult.floating``), or refused with ``strict=True``.

The grounded part's system K u = f is assembled and solved in ``core.truss_solver`` (conjugate gradients with a
two-level preconditioner, a direct sparse solve for small structures and as the fallback; every answer checked by its
backward error). A previous solution (``guess``) starts it nearer the answer, and from 201 robots hands on a factor
kept across joins (``core.truss_factor``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .checks import choice, number, vector
from .contact import contact_stress
from .readings import DEFAULTS, LENGTH_UNITS, READINGS
from .robot import N_SPHERES
from .sensing import sensed_force
from .structure import Structure
from .truss_factor import solve_free
from .truss_solver import StructureError, assemble

#: Shortest element accepted, in sphere radii (shorter means coincident nodes).
MIN_ELEMENT_LENGTH = 1e-6

# Regular tetrahedra, circumradius 1, in the orientations of ``tet_orient``: on alternate corners of a cube
# aligned with the world axes (``cube``), or a vertex straight up and a base edge along x (``upright``).
# Every tetrahedron uses the same world-fixed orientation (it does not turn with its robot), so the mesh of
# a structure depends on positions only. Half turns about the world axes map the cube's onto itself (so
# they are exact symmetries of its mesh); mirrors do not.
_TET = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]], dtype=float) / math.sqrt(3.0)
_UP = np.radians([90.0, 210.0, 330.0])
_TETS = {"cube": _TET, "upright": np.vstack([[0.0, 0.0, 1.0], np.stack(
    [math.sqrt(8.0) / 3.0 * np.cos(_UP), math.sqrt(8.0) / 3.0 * np.sin(_UP), np.full(3, -1.0 / 3.0)], axis=1)])}
_IN_TET = np.array([(i, j) for i in range(4) for j in range(i + 1, 4)])      # (6, 2)
_CROSS = np.array([(i, j) for i in range(4) for j in range(4)])              # (16, 2)
_TETS_PER_ROBOT = 1 + N_SPHERES  # center, then spheres 0..2


@dataclass(frozen=True)
class TrussParams:
    """FEM parameters; the defaults are the paper's (section 3).

    Attributes:
        tet_radius: circumradius of each node tetrahedron, in sphere radii;
            in (0, 0.5) so tetrahedra of touching parts cannot overlap. All
            tetrahedra share one world-fixed orientation, ``tet_orient``'s
            (``Model.tet_orient``: ``cube`` or ``upright``).
        env_nodes: where an environment contact's tetrahedron sits: at the
            contact point (``surface``) or one sphere radius ``inside`` the
            environment (``Model.env_nodes``).
        k_sphere: EA of the elements inside a tetrahedron (the paper's
            "in-sphere" elements), in weights.
        k_bond: EA of sphere-sphere and sphere-environment elements.
        k_arm: EA of the robot-structure elements (sphere nodes to the
            robot's center nodes).
        node_load: load on each sphere node along ``gravity``, in weights
            (0.25: a sphere weighs 1). Center nodes carry none.
        contact_radius: radius of the circular contact used for bond stress,
            in sphere radii.
        moment_unit: length (sphere radii) by which bending moments are
            divided before they enter ``sensed_force``. The paper does not
            say in which unit moments enter, and the unit scales every
            threshold F. The default is ``Model.moment_unit``'s, read once
            from ``config.DEFAULTS``: the diameter, 2 (inf, bending left out, for ``none``).
        moment_about: where an arm's moment (``arm_bending``) is taken:
            ``center`` (the robot's center) or ``sphere`` (the sphere's
            center); the paper does not say.
        axial: how axial forces enter ``sensed_force``: ``magnitude``
            (|axial| + bending) or ``signed`` (axial + bending, tension
            positive, the mean floored at 0; ``core.sensing``).
        sensed_at: which connections ``sensed_force`` averages: the
            robot's ``arms`` or its spheres' ``bonds`` (``core.sensing``).
        gravity: direction of the load (3,); only its direction is used.
    """

    tet_radius: float = 0.25
    k_sphere: float = 5e10
    k_bond: float = 1e10
    k_arm: float = 2e9
    node_load: float = 0.25
    contact_radius: float = 0.5
    moment_unit: float = LENGTH_UNITS[DEFAULTS["moment_unit"]]
    moment_about: str = DEFAULTS["moment_about"]
    axial: str = DEFAULTS["axial"]
    sensed_at: str = DEFAULTS["sensed_at"]
    gravity: tuple[float, float, float] = (0.0, 0.0, -1.0)
    tet_orient: str = DEFAULTS["tet_orient"]
    env_nodes: str = DEFAULTS["env_nodes"]

    def __post_init__(self) -> None:
        for name in ("k_sphere", "k_bond", "k_arm", "node_load", "contact_radius", "moment_unit"):
            if not (name == "moment_unit" and self.moment_unit == math.inf):   # inf: bending left out
                number(getattr(self, name), f"TrussParams.{name}", lo=0.0, lo_open=True)
        number(self.tet_radius, "TrussParams.tet_radius", lo=0.0, lo_open=True, hi=0.5, hi_open=True)
        for name in ("moment_about", "axial", "sensed_at", "tet_orient", "env_nodes"):
            choice(getattr(self, name), READINGS[name], f"TrussParams.{name}")
        try:
            g = vector(self.gravity, (3,), "TrussParams.gravity")
        except ValueError:
            g = np.zeros(3)
        if not np.any(g):
            raise ValueError(f"TrussParams.gravity must be a finite nonzero 3-vector, got {self.gravity!r}")
        object.__setattr__(self, "gravity", tuple(float(x) for x in g))

    @property
    def load_vector(self) -> np.ndarray:
        """(3,) load on one sphere node, in weights."""
        g = np.asarray(self.gravity)
        return self.node_load * g / np.linalg.norm(g)

    @property
    def nodes(self) -> np.ndarray:
        """(4, 3) a node tetrahedron's nodes about its point: ``tet_radius`` times ``tet_orient``'s unit one."""
        return self.tet_radius * _TETS[self.tet_orient]


@dataclass(frozen=True)
class TrussResult:
    """What ``solve`` returns. n robots, m bonds (in ``Structure.bonds`` order).

    Floating robots (listed in ``floating``) are left out of the solve: all
    their values, and those of bonds among them, are 0.

    Attributes:
        sensed_force: (n,) per robot, the mean over its three arms (or,
            ``sensed_at="bonds"``, its bonds) of |axial| + |bending| /
            moment_unit (``axial="signed"``: of axial + |bending| /
            moment_unit, floored at 0); ``core.sensing``.
        arm_axial: (n, 3) signed axial force per arm [robot, sphere], in
            weights (positive = tension).
        arm_shear: (n, 3) shear force magnitude.
        arm_bending: (n, 3) bending moment magnitude about the center, in
            weight x sphere radius.
        arm_torsion: (n, 3) signed torsion about the arm's axis.
        bond_axial: (m,) signed axial force (positive = tension).
        bond_shear: (m,) shear force magnitude.
        bond_bending: (m,) bending moment magnitude about the contact point.
        bond_torsion: (m,) signed torsion.
        bond_force: (m, 3) force that ``b`` (or the environment) exerts on ``a``.
        bond_moment: (m, 3) its moment about the contact point.
        bond_stress: (m,) von Mises stress on a circular contact of radius
            a = contact_radius: sigma = |N|/A + |M_b| a / I, tau = |V|/A +
            |T| a / J_p, A = pi a^2, I = pi a^4 / 4, J_p = pi a^4 / 2,
            stress = sqrt(sigma^2 + 3 tau^2), in weight / sphere radius^2.
        peak_stress: max of ``bond_stress`` (0 without bonds).
        env_reaction: (3,) total force the environment exerts, in weights.
        displacements: (n, 4, 3) mean displacement of each tetrahedron
            [robot, 0 = center / 1 + k = sphere k, xyz], in sphere radii.
        floating: ids of robots with no load path to the environment.
        node_displacements: (n, 4, 4, 3) displacement of every node
            [robot, tetrahedron, node, xyz]; what ``solve(..., guess=)``
            starts from.
        iterations: conjugate-gradient iterations of the solve; None when it
            was solved directly (or nothing was solved).
        unknowns: the size of the linear system solved: the displacement
            components of every node of the grounded robots' tetrahedra (48
            per robot); 0 when nothing was solved.
        reuse: what a solve given this result as its ``guess`` reuses: a preconditioner it grows
            (``truss_solver.Reuse``, or a ``truss_factor.OnCG``), a factor (``truss_factor.Factored``), or None.
    """

    sensed_force: np.ndarray
    arm_axial: np.ndarray
    arm_shear: np.ndarray
    arm_bending: np.ndarray
    arm_torsion: np.ndarray
    bond_axial: np.ndarray
    bond_shear: np.ndarray
    bond_bending: np.ndarray
    bond_torsion: np.ndarray
    bond_force: np.ndarray
    bond_moment: np.ndarray
    bond_stress: np.ndarray
    peak_stress: float
    env_reaction: np.ndarray
    displacements: np.ndarray
    floating: tuple[int, ...]
    node_displacements: np.ndarray | None = None
    iterations: int | None = None
    unknowns: int = 0
    reuse: object = field(default=None, repr=False, compare=False)


def _connections(structure: Structure, moment_about: str = "center", env_nodes: str = "surface"):
    """Tetrahedron points and the A/B tetrahedra of every connection.

    Returns:
        ``(points, tet_a, tet_b, ref)``: ``points`` (T, 3) tetrahedron centers
        (4 per robot, then one per environment bond); per connection (3n arms
        in [robot, sphere] order, then m bonds): A and B tetrahedron indices
        and the (3,) point the connection's moment is taken about (an arm's:
        its robot's center, or with ``moment_about="sphere"`` its sphere's;
        a bond's: its contact point). An environment bond's point is its
        contact, or with ``env_nodes="inside"`` its sphere's center mirrored through it.
    """
    n = structure.n_robots
    a, b, bpts = structure.bond_table()
    env = b[:, 0] < 0
    at = bpts[env] if env_nodes == "surface" else 2.0 * bpts[env] - structure.spheres[a[env, 0], a[env, 1]]
    points = np.concatenate([
        np.concatenate([structure.centers[:, None], structure.spheres], axis=1).reshape(-1, 3), at])
    robot_tet = _TETS_PER_ROBOT * np.arange(n)
    arm_a = np.repeat(robot_tet, N_SPHERES)
    arm_b = (robot_tet[:, None] + 1 + np.arange(N_SPHERES)).ravel()
    bond_a = _TETS_PER_ROBOT * a[:, 0] + 1 + a[:, 1]
    bond_b = np.empty(len(a), dtype=np.int64)
    bond_b[~env] = _TETS_PER_ROBOT * b[~env, 0] + 1 + b[~env, 1]
    bond_b[env] = _TETS_PER_ROBOT * n + np.arange(int(env.sum()))
    tet_a = np.concatenate([arm_a, bond_a])
    tet_b = np.concatenate([arm_b, bond_b])
    ref = np.concatenate([points[arm_a if moment_about == "center" else arm_b], bpts])
    return points, tet_a, tet_b, ref


def _tet_block(params: TrussParams) -> np.ndarray:
    """(12, 12) stiffness of one tetrahedron's 6 inner elements (the same for all)."""
    x = params.nodes
    i, j = _IN_TET[:, 0], _IN_TET[:, 1]
    d = x[j] - x[i]
    length = np.linalg.norm(d, axis=1)
    w = np.sqrt(params.k_sphere / length)[:, None] * d / length[:, None]
    blk = w[:, :, None] * w[:, None, :]                                  # (6, 3, 3)
    inc = np.zeros((6, 4))
    inc[np.arange(6), i], inc[np.arange(6), j] = 1.0, -1.0
    return np.einsum("ep,eq,eab->paqb", inc, inc, blk).reshape(12, 12)


def _connection_blocks(e, kl):
    """Stiffness blocks of fully connected tetrahedron pairs.

    Args:
        e: (G, 16, 3) element unit vectors, A node -> B node, ``_CROSS`` order.
        kl: (G, 16) element stiffnesses EA / L.

    Returns:
        ``(diag_a, diag_b, off)``: the additions to A's and B's node diagonal
        blocks (G, 4, 3, 3) and the A-B block (G, 12, 12), rows A's dofs,
        columns B's.
    """
    w = np.sqrt(kl)[..., None] * e            # w w^T is exactly symmetric
    blk = (w[..., :, None] * w[..., None, :]).reshape(-1, 4, 4, 3, 3)   # [g, p, q, a, b]
    off = -blk.transpose(0, 1, 3, 2, 4).reshape(-1, 12, 12)
    return blk.sum(axis=2), blk.sum(axis=1), off


def _guess_vector(guess, n: int, free: np.ndarray, bond_a, bond_b, tet_a, tet_b) -> np.ndarray | None:
    """Node displacements of the free tetrahedra from a previous solution, or None."""
    if guess is None:
        return None
    if isinstance(guess, TrussResult):
        guess = guess.node_displacements
        if guess is None:
            return None
    try:
        g = np.asarray(guess, dtype=float)
    except (TypeError, ValueError):
        g = np.zeros(0)
    if g.ndim == 3 and g.shape[1:] == (_TETS_PER_ROBOT, 3):      # per tetrahedron: translate its nodes
        g = np.repeat(g[:, :, None], 4, axis=2)
    if g.ndim != 4 or g.shape[1:] != (_TETS_PER_ROBOT, 4, 3) or not np.all(np.isfinite(g)):
        got = f"got {guess!r}" if g.size == 0 else f"got shape {g.shape}"
        raise ValueError("guess must be a TrussResult or finite displacements of shape "
                         f"(robots, {_TETS_PER_ROBOT}, 4, 3) or (robots, {_TETS_PER_ROBOT}, 3), {got}")
    u = np.zeros((_TETS_PER_ROBOT * n, 4, 3))
    m = min(len(g), n)                              # robots past the guess's end start at rest...
    u[:_TETS_PER_ROBOT * m] = g[:m].reshape(-1, 4, 3)
    # ... or, if bonded to robots it has, moved with the spheres they are bonded to
    a, b = bond_a[:, 0], bond_b[:, 0]
    robot = b >= 0
    new_a, new_b = robot & (a >= m) & (b < m), robot & (b >= m) & (a < m)
    to = np.concatenate([a[new_a], b[new_b]])
    if len(to):
        tet = np.concatenate([tet_b[new_a], tet_a[new_b]])
        shift = np.zeros((n, 3))
        np.add.at(shift, to, u[tet].mean(axis=1))
        count = np.bincount(to, minlength=n)
        moved = count > 0
        u.reshape(n, -1, 3)[moved] = (shift[moved] / count[moved, None])[:, None, :]
    return u[free].ravel()


def _split(vec, axis):
    """Signed component along ``axis`` and magnitude of the rest: (G,), (G,)."""
    along = np.einsum("ij,ij->i", vec, axis)
    rest = np.linalg.norm(vec - along[:, None] * axis, axis=1)
    return along, rest


def _empty_result(n: int, m: int, floating: tuple[int, ...]) -> TrussResult:
    z = np.zeros
    return TrussResult(z(n), z((n, 3)), z((n, 3)), z((n, 3)), z((n, 3)), z(m), z(m), z(m), z(m),
                       z((m, 3)), z((m, 3)), z(m), 0.0, z(3), z((n, _TETS_PER_ROBOT, 3)), floating,
                       z((n, _TETS_PER_ROBOT, 4, 3)))


def solve(structure: Structure, params: TrussParams = TrussParams(), strict: bool = False,
          guess: "TrussResult | np.ndarray | None" = None, method: str = "auto",
          loads: np.ndarray | None = None) -> TrussResult:
    """Assemble and solve the truss of ``structure``.

    Args:
        structure: robots and bonds (positions in sphere radii).
        params: FEM parameters.
        strict: raise instead of leaving floating robots out.
        guess: where the iterative solve starts: a previous ``TrussResult``
            (its ``node_displacements``), or node displacements (robots, 4,
            4, 3), or tetrahedron displacements (robots, 4, 3). Row i is
            robot i; robots past its end start at 0, so the result of the
            structure before a robot joined is a good guess. It changes
            only how many iterations are needed, never the answer (beyond
            ``truss_solver.CG_RTOL``), its ``reuse`` neither; ignored by the direct solve.
        method: ``"auto"`` (conjugate gradients, falling back to the
            direct solve; direct for very small structures) or
            ``"direct"`` (sparse LU).
        loads: (n, 3, 3) extra loads on the spheres [robot, sphere, xyz], in weights (active robots
            resting on them, ``core.crowd.contact_loads``), spread over the sphere's four nodes.

    Returns:
        A ``TrussResult`` (see there for shapes, units and signs).

    Raises:
        StructureError: when ``strict`` and some robots have no load path to
            the environment (named in the message); when a connection's
            nodes coincide; when the solve is singular or its residual is
            above ``truss_solver.RESIDUAL_TOL``.
    """
    if method not in ("auto", "direct"):
        raise ValueError(f'method must be "auto" or "direct", got {method!r}')
    n, m = structure.n_robots, len(structure.bonds)
    grounded = structure.connected_to_env()
    floating = tuple(int(i) for i in np.flatnonzero(~grounded))
    if floating and strict:
        raise StructureError(f"robots {list(floating)} have no load path to the environment")
    if not grounded.any():
        return _empty_result(n, m, floating)

    points, tet_a, tet_b, ref = _connections(structure, params.moment_about, params.env_nodes)
    x = points[:, None, :] + params.nodes[None]                      # (T, 4, 3) nodes
    n_tet = _TETS_PER_ROBOT * n
    # free tetrahedra: those of grounded robots, numbered in order; the rest fixed
    free_id = np.full(len(points), -1, dtype=np.int64)
    free = np.flatnonzero(np.repeat(grounded, _TETS_PER_ROBOT))
    free_id[free] = np.arange(len(free))
    bond_a, bond_b, _ = structure.bond_table()
    conn = np.flatnonzero(np.concatenate([np.repeat(grounded, N_SPHERES), grounded[bond_a[:, 0]]]))
    ta, tb = tet_a[conn], tet_b[conn]
    xa = x[ta][:, _CROSS[:, 0]]                                       # (G, 16, 3) A-side nodes
    d = x[tb][:, _CROSS[:, 1]] - xa
    length = np.linalg.norm(d, axis=2)
    if (length < MIN_ELEMENT_LENGTH).any():
        c = int(conn[np.flatnonzero((length < MIN_ELEMENT_LENGTH).any(axis=1))[0]])
        what = (f"arm {divmod(c, N_SPHERES)}" if c < 3 * n
                else f"bond {c - 3 * n} {structure.bonds[c - 3 * n]}")
        raise StructureError(f"{what}: its two node tetrahedra coincide (points too close)")
    e = d / length[..., None]
    kl = np.where(conn < 3 * n, params.k_arm, params.k_bond)[:, None] / length

    diag_a, diag_b, off = _connection_blocks(e, kl)
    fa, fb = free_id[ta], free_id[tb]
    both = fb >= 0                          # environment tetrahedra are fixed
    diag = np.zeros((len(free), 4, 3, 3))
    np.add.at(diag, fa, diag_a)
    np.add.at(diag, fb[both], diag_b[both])
    off, rows, cols = off[both], fa[both], fb[both]
    k, dblk = assemble(_tet_block(params), diag, off, rows, cols)
    f = np.zeros((len(free), 4, 3))
    f[free % _TETS_PER_ROBOT != 0] = params.load_vector          # sphere nodes only
    if loads is not None:
        f += np.insert(np.asarray(loads, dtype=float), 0, 0.0, axis=1).reshape(-1, 1, 3)[free] / 4.0
    u = np.zeros_like(x)
    n_arms = N_SPHERES * int(grounded.sum())       # arms come first in conn, all between free tets
    x0 = _guess_vector(guess, n, free, bond_a, bond_b, tet_a[3 * n:], tet_b[3 * n:])
    u_free, iterations, reuse = solve_free(k, dblk, off, rows, cols, n_arms, points[free], params.nodes,
                                           f.ravel(), method, x0, free, getattr(guess, "reuse", None))
    u[free] = u_free.reshape(-1, 4, 3)

    # element tensions; the force of each element on its A node, summed per connection
    du = u[tb][:, _CROSS[:, 1]] - u[ta][:, _CROSS[:, 0]]
    f_el = (kl * np.einsum("gij,gij->gi", e, du))[..., None] * e        # (G, 16, 3)
    force = np.zeros((3 * n + m, 3))
    moment = np.zeros((3 * n + m, 3))
    force[conn] = f_el.sum(axis=1)
    moment[conn] = np.cross(xa - ref[conn, None, :], f_el).sum(axis=1)
    axis = points[tet_b] - points[tet_a]
    axis /= np.linalg.norm(axis, axis=1)[:, None]
    axial, shear = _split(force, axis)
    torsion, bending = _split(moment, axis)

    arm, bond = slice(0, 3 * n), slice(3 * n, 3 * n + m)
    stress = contact_stress(axial[bond], shear[bond], bending[bond], torsion[bond], params.contact_radius)
    arm_axial, arm_bending = axial[arm].reshape(n, 3), bending[arm].reshape(n, 3)
    env_bond = bond_b[:, 0] < 0
    return TrussResult(
        sensed_force=sensed_force(arm_axial, arm_bending, axial[bond], bending[bond], bond_a, bond_b,
                                  params.moment_unit, params.axial, params.sensed_at),
        arm_axial=arm_axial, arm_shear=shear[arm].reshape(n, 3),
        arm_bending=arm_bending, arm_torsion=torsion[arm].reshape(n, 3),
        bond_axial=axial[bond], bond_shear=shear[bond], bond_bending=bending[bond],
        bond_torsion=torsion[bond], bond_force=force[bond], bond_moment=moment[bond],
        bond_stress=stress, peak_stress=float(stress.max()) if m else 0.0,
        env_reaction=force[bond][env_bond].sum(axis=0),
        displacements=u[:n_tet].mean(axis=1).reshape(n, _TETS_PER_ROBOT, 3),
        floating=floating, node_displacements=u[:n_tet].reshape(n, _TETS_PER_ROBOT, 4, 3),
        iterations=iterations, unknowns=int(u_free.size), reuse=reuse)
