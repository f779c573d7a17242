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

How the grounded part is solved. K is symmetric positive definite. By
default (``method="auto"``) it is solved by conjugate gradients with a
two-level preconditioner built on what makes K hard: the elements inside a
tetrahedron are 25-70 times stiffer than those between tetrahedra, so each
tetrahedron moves almost rigidly. The preconditioner is a symmetric V-cycle:
damped block Jacobi on each tetrahedron's 12x12 diagonal block (its own
deformation), an exact sparse LU solve of K restricted to rigid motions of
coarse aggregates (6 per aggregate: each tetrahedron alone, or on large
structures bonded sphere tetrahedra two by two, which needs about three
times the iterations but a much cheaper factorization), then block Jacobi
again. CG stops when the true residual is at ``CG_RTOL`` of the load, or at
rounding level (``CG_BACKWARD_TOL``, for stiff slender structures whose
residual cannot get lower in floating point, the direct solve's neither). If
it does not get there in ``CG_MAXITER`` iterations, or the preconditioner
cannot be built, the system is solved directly instead (sparse LU, SuperLU
in symmetric mode, minimum degree on K + K^T), as it is for very small
structures and with ``method="direct"``; every answer passes the same
backward-error check (``RESIDUAL_TOL``). A previous solution (``guess``)
starts CG nearer the answer when a structure grows a robot at a time.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.sparse import bsr_matrix, coo_matrix, csc_matrix
from scipy.sparse.linalg import splu

from .robot import N_SPHERES
from .structure import Structure

#: Backward error |K u - f|_inf / (|K|_inf |u|_inf + |f|_inf) above which a
#: solve is rejected (a stable solve gives about 1e-16; a singular one, O(1)).
RESIDUAL_TOL = 1e-9
#: Shortest element accepted, in sphere radii (shorter means coincident nodes).
MIN_ELEMENT_LENGTH = 1e-6
#: Relative residual |f - K u|_2 / |f|_2 at which conjugate gradients stop. A
#: connection force's error is at most the sum of the nodal residuals on one
#: side of it, <= sqrt(dofs) |f - K u|_2: on the 1000-robot benchmark pile
#: 6e-7 weights, 2e-10 of its weight, far inside the 1e-6 the tests ask.
CG_RTOL = 1e-10
#: ... or a backward error |f - K u|_inf / (|K|_inf |u|_inf + |f|_inf) this
#: small: rounding level, what the direct solve reaches (about 1e-16).
CG_BACKWARD_TOL = 1e-15
#: Conjugate-gradient iterations before falling back to the direct solve (the
#: piles measured need 5-9 with single tetrahedra as aggregates, about 25 with
#: pairs).
CG_MAXITER = 200
#: Below this many free tetrahedra (25 robots) the direct solve is as fast: use it.
DIRECT_BELOW = 100
#: From this many free tetrahedra (500 robots) on, the coarse level takes
#: bonded sphere tetrahedra two by two: about 3 times the iterations, but a
#: coarse factorization 4-5 times cheaper, which is what counts on large piles
#: (measured on the benchmark's towers: even at about 500 robots, 1.5x faster at 1000).
PAIRS_FROM = 2000

# Regular tetrahedron, circumradius 1, on alternate corners of a cube aligned
# with the world axes. Every tetrahedron uses this same world-fixed
# orientation (it does not turn with its robot), so the mesh of a structure
# depends on positions only. Half turns about the world axes map it onto
# itself (so they are exact symmetries of the mesh); mirrors do not.
_TET = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]], dtype=float) / math.sqrt(3.0)
_IN_TET = np.array([(i, j) for i in range(4) for j in range(i + 1, 4)])      # (6, 2)
_CROSS = np.array([(i, j) for i in range(4) for j in range(4)])              # (16, 2)
_TETS_PER_ROBOT = 1 + N_SPHERES  # center, then spheres 0..2


class StructureError(ValueError):
    """The structure cannot be solved: floating robots (strict mode), degenerate
    geometry or a singular or inaccurate solve. The message names the cause."""


@dataclass(frozen=True)
class TrussParams:
    """FEM parameters; the defaults are the paper's (section 3).

    Attributes:
        tet_radius: circumradius of each node tetrahedron, in sphere radii;
            in (0, 0.5) so tetrahedra of touching parts cannot overlap. All
            tetrahedra share one world-fixed orientation.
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
            say in which unit moments enter; 1 (weight x sphere radius) is
            our choice, and it scales every threshold F.
        gravity: direction of the load (3,); only its direction is used.
    """

    tet_radius: float = 0.25
    k_sphere: float = 5e10
    k_bond: float = 1e10
    k_arm: float = 2e9
    node_load: float = 0.25
    contact_radius: float = 0.5
    moment_unit: float = 1.0
    gravity: tuple[float, float, float] = (0.0, 0.0, -1.0)

    def __post_init__(self) -> None:
        for name in ("tet_radius", "k_sphere", "k_bond", "k_arm", "node_load",
                     "contact_radius", "moment_unit"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)) \
                    or not math.isfinite(v) or v <= 0:
                raise ValueError(f"TrussParams.{name} must be a positive finite number, got {v!r}")
        if self.tet_radius >= 0.5:
            raise ValueError("TrussParams.tet_radius must be below 0.5 (sphere radii), "
                             f"got {self.tet_radius!r}")
        try:
            g = np.asarray(self.gravity, dtype=float)
        except (TypeError, ValueError):
            g = np.zeros(0)
        if g.shape != (3,) or not np.all(np.isfinite(g)) or not np.any(g):
            raise ValueError(f"TrussParams.gravity must be a finite nonzero 3-vector, got {self.gravity!r}")
        object.__setattr__(self, "gravity", tuple(float(x) for x in g))

    @property
    def load_vector(self) -> np.ndarray:
        """(3,) load on one sphere node, in weights."""
        g = np.asarray(self.gravity)
        return self.node_load * g / np.linalg.norm(g)


@dataclass(frozen=True)
class TrussResult:
    """What ``solve`` returns. n robots, m bonds (in ``Structure.bonds`` order).

    Floating robots (listed in ``floating``) are left out of the solve: all
    their values, and those of bonds among them, are 0.

    Attributes:
        sensed_force: (n,) per robot, the mean over its three arms of
            |axial| + |bending| / moment_unit.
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


def _connections(structure: Structure):
    """Tetrahedron points and the A/B tetrahedra of every connection.

    Returns:
        ``(points, tet_a, tet_b, ref)``: ``points`` (T, 3) tetrahedron centers
        (4 per robot, then one per environment bond); per connection (3n arms
        in [robot, sphere] order, then m bonds): A and B tetrahedron indices
        and the (3,) point the connection's moment is taken about.
    """
    n = structure.n_robots
    a, b, bpts = structure.bond_table()
    env = b[:, 0] < 0
    points = np.concatenate([
        np.concatenate([structure.centers[:, None], structure.spheres], axis=1).reshape(-1, 3),
        bpts[env]])
    robot_tet = _TETS_PER_ROBOT * np.arange(n)
    arm_a = np.repeat(robot_tet, N_SPHERES)
    arm_b = (robot_tet[:, None] + 1 + np.arange(N_SPHERES)).ravel()
    bond_a = _TETS_PER_ROBOT * a[:, 0] + 1 + a[:, 1]
    bond_b = np.empty(len(a), dtype=np.int64)
    bond_b[~env] = _TETS_PER_ROBOT * b[~env, 0] + 1 + b[~env, 1]
    bond_b[env] = _TETS_PER_ROBOT * n + np.arange(int(env.sum()))
    tet_a = np.concatenate([arm_a, bond_a])
    tet_b = np.concatenate([arm_b, bond_b])
    ref = np.concatenate([points[arm_a], bpts])
    return points, tet_a, tet_b, ref


def _tet_block(params: TrussParams) -> np.ndarray:
    """(12, 12) stiffness of one tetrahedron's 6 inner elements (the same for all)."""
    x = params.tet_radius * _TET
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


def _assemble(tet_block, diag, off, off_rows, off_cols):
    """Symmetric stiffness matrix from 12x12 tetrahedron blocks.

    Args:
        tet_block: (12, 12) inner block added to every free tetrahedron.
        diag: (F, 4, 3, 3) node diagonal blocks of the F free tetrahedra.
        off: (B, 12, 12) blocks between free tetrahedra ``off_rows`` and
            ``off_cols`` (each pair once; the transpose is added here).

    Returns:
        ``(k, dblk)``: the (12F, 12F) matrix in BSR form (12x12 blocks,
        sorted) and its (F, 12, 12) diagonal blocks.
    """
    n_free = len(diag)
    full = np.zeros((n_free, 4, 3, 4, 3))
    node = np.arange(4)
    full[:, node, :, node, :] = diag.transpose(1, 0, 2, 3)
    dblk = full.reshape(n_free, 12, 12) + tet_block
    data = np.concatenate([dblk, off, off.transpose(0, 2, 1)])
    rows = np.concatenate([np.arange(n_free), off_rows, off_cols])
    cols = np.concatenate([np.arange(n_free), off_cols, off_rows])
    order = np.argsort(rows * n_free + cols, kind="stable")
    indptr = np.concatenate([[0], np.cumsum(np.bincount(rows, minlength=n_free))])
    k = bsr_matrix((data[order], cols[order], indptr), shape=(12 * n_free, 12 * n_free))
    k.has_sorted_indices = True
    return k, dblk


def _to_csc(k) -> csc_matrix:
    """CSC form of the symmetric BSR stiffness (its CSR arrays are K^T's CSC ones)."""
    k = k.tocsr()
    return csc_matrix((k.data, k.indices, k.indptr), shape=k.shape)


def _factor_solve(k, f: np.ndarray) -> np.ndarray:
    """Solve K u = f once (sparse LU, symmetric ordering), checking the backward error."""
    if not isinstance(k, csc_matrix):
        k = _to_csc(k)
    try:
        u = splu(k, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                 options={"SymmetricMode": True}).solve(f)
    except RuntimeError as exc:  # SuperLU: "Factor is exactly singular"
        raise StructureError(f"singular stiffness matrix ({exc}); "
                             "a mechanism or degenerate geometry") from None
    _check_backward_error(k, f, u)
    return u


def _inf_norm(k) -> float:
    """|K|_inf; for the BSR stiffness from its blocks (every block row holds its diagonal)."""
    if isinstance(k, bsr_matrix):
        return float(np.add.reduceat(np.abs(k.data).sum(axis=2), k.indptr[:-1], axis=0).max())
    return float(abs(k).sum(axis=1).max())


def _check_backward_error(k, f: np.ndarray, u: np.ndarray) -> None:
    """Raise StructureError unless |K u - f|_inf / (|K|_inf |u|_inf + |f|_inf) <= RESIDUAL_TOL."""
    k_norm = _inf_norm(k)
    err = np.abs(k @ u - f).max() / (k_norm * np.abs(u).max() + np.abs(f).max())
    if not np.isfinite(err) or err > RESIDUAL_TOL:
        raise StructureError(f"truss solve inaccurate: backward error {err:.3g} > {RESIDUAL_TOL}; "
                             "the stiffness matrix is singular or nearly so")


def _aggregates(n_free: int, rows, cols, n_arms: int, pairs: bool) -> np.ndarray:
    """Coarse aggregate of each free tetrahedron: itself, or with ``pairs`` the
    tetrahedra of a greedy matching over the sphere-sphere bonds two by two."""
    if not pairs:
        return np.arange(n_free)
    agg = np.full(n_free, -1, dtype=np.int64)
    n_agg = 0
    for a, b in zip(rows[n_arms:].tolist(), cols[n_arms:].tolist()):
        if agg[a] < 0 and agg[b] < 0:
            agg[a] = agg[b] = n_agg
            n_agg += 1
    alone = agg < 0
    agg[alone] = n_agg + np.arange(int(alone.sum()))
    return agg


class _TwoLevel:
    """The two-level preconditioner of the module docstring, for the free system.

    Args:
        k: the free stiffness (BSR, 12x12 blocks); dblk its diagonal blocks.
        off, rows, cols: its off-diagonal blocks (each pair once).
        centers: (F, 3) center of each free tetrahedron.
        agg: (F,) coarse aggregate of each tetrahedron (``_aggregates``).
        tet_radius: node tetrahedron circumradius.
    """

    def __init__(self, k, dblk, off, rows, cols, centers, agg, tet_radius: float):
        n_free = len(dblk)
        self.k = k
        # block Jacobi D^-1 from D = L L^T (LinAlgError if a block is not positive definite)
        linv = np.linalg.inv(np.linalg.cholesky(dblk))
        self.dinv = linv.transpose(0, 2, 1) @ linv
        # damping: omega * lambda_max(D^-1 K) <= 1 (< 2, so the V-cycle is SPD), with
        # lambda_max bounded by the block row sums of |L_i^-1 K_ij L_j^-T|_F (and 1 for i = j)
        norms = np.linalg.norm(linv[rows] @ off @ linv[cols].transpose(0, 2, 1), axis=(1, 2))
        bound = 1.0 + (np.bincount(rows, norms, n_free) + np.bincount(cols, norms, n_free)).max()
        self.omega = 1.0 / bound
        # rigid motions of each aggregate about its centroid, as node displacements (F, 12, 6)
        n_agg = int(agg.max()) + 1
        size = np.bincount(agg, minlength=n_agg)
        centroid = np.stack([np.bincount(agg, centers[:, a], n_agg) for a in range(3)], 1) / size[:, None]
        lever = (centers - centroid[agg])[:, None, :] + tet_radius * _TET[None]    # (F, 4, 3)
        basis = np.zeros((n_free, 4, 3, 6))
        basis[..., :3] = np.eye(3)
        for a in range(3):
            basis[..., 3 + a] = np.cross(np.eye(3)[a], lever)                     # rotation about a
        basis = basis.reshape(n_free, 12, 6)
        self.p = bsr_matrix((basis, agg, np.arange(n_free + 1)), shape=(12 * n_free, 6 * n_agg)).tocsr()
        self.pt = self.p.T.tocsr()
        # Galerkin coarse matrix P^T K P from the blocks (duplicates summed by COO -> CSC)
        bt = basis.transpose(0, 2, 1)
        blocks = np.concatenate([bt @ dblk @ basis, bt[rows] @ off @ basis[cols]])
        br = np.concatenate([agg, agg[rows]])
        bc = np.concatenate([agg, agg[cols]])
        blocks = np.concatenate([blocks, blocks[n_free:].transpose(0, 2, 1)])
        br, bc = np.concatenate([br, bc[n_free:]]), np.concatenate([bc, br[n_free:]])
        six = np.arange(6)
        sr = np.broadcast_to((6 * br)[:, None, None] + six[None, :, None], blocks.shape)
        sc = np.broadcast_to((6 * bc)[:, None, None] + six[None, None, :], blocks.shape)
        coarse = coo_matrix((blocks.ravel(), (sr.ravel(), sc.ravel())), shape=(6 * n_agg, 6 * n_agg)).tocsc()
        self.lu = splu(coarse, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                       options={"SymmetricMode": True})   # RuntimeError if singular

    def _smooth(self, r):
        return self.omega * (self.dinv @ r.reshape(-1, 12, 1)).ravel()

    def __call__(self, r):
        z = self._smooth(r)
        z += self.p @ self.lu.solve(self.pt @ (r - self.k @ z))
        z += self._smooth(r - self.k @ z)
        return z


def _pcg(k, f, precond, x0, rtol: float, maxiter: int):
    """Preconditioned CG from ``x0``: ``(x, iterations)``, or ``(None, iterations)`` when it fails.

    Converged means, on the true residual r = f - K x, |r|_2 <= rtol |f|_2,
    or a backward error |r|_inf / (|K|_inf |x|_inf + |f|_inf) at rounding
    level (``CG_BACKWARD_TOL``: a stiff, slender structure's residual can
    not get below rtol in floating point, the direct solve's neither).
    """
    target = rtol * np.linalg.norm(f)
    x = x0.copy()
    r = f - k @ x
    restarts, k_norm = 0, None
    z = precond(r)
    p = z.copy()
    rz = r @ z
    for it in range(maxiter + 1):
        if np.linalg.norm(r) <= target:
            # the recurrence drifts from the true residual: confirm on the latter
            r = f - k @ x
            if np.linalg.norm(r) <= target:
                return x, it
            if k_norm is None:
                k_norm = _inf_norm(k)
            if np.abs(r).max() <= CG_BACKWARD_TOL * (k_norm * np.abs(x).max() + np.abs(f).max()):
                return x, it
            restarts += 1
            if restarts > 2:
                break
            z = precond(r)
            p = z.copy()
            rz = r @ z
        if it == maxiter:
            break
        q = k @ p
        pq = p @ q
        if not (pq > 0 and rz > 0 and np.isfinite(pq)):
            break                                   # not SPD as seen: give up
        alpha = rz / pq
        x += alpha * p
        r -= alpha * q
        z = precond(r)
        rz, rz_old = r @ z, rz
        p = z + (rz / rz_old) * p
    return None, it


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


def _solve_free(k, dblk, off, rows, cols, n_arms, centers, f, params, method, x0):
    """Displacements of the free dofs (iterative with direct fallback, or direct), and
    the CG iterations (None for a direct solve)."""
    n_free = len(dblk)
    if method == "auto" and n_free >= DIRECT_BELOW:
        try:
            agg = _aggregates(n_free, rows, cols, n_arms, pairs=n_free >= PAIRS_FROM)
            pre = _TwoLevel(k, dblk, off, rows, cols, centers, agg, params.tet_radius)
        except (np.linalg.LinAlgError, RuntimeError):
            pre = None                              # singular blocks: let the direct solve say why
        if pre is not None:
            u, iterations = _pcg(k, f, pre, np.zeros_like(f) if x0 is None else x0, CG_RTOL, CG_MAXITER)
            if u is not None:
                try:
                    _check_backward_error(k, f, u)
                    return u, iterations
                except StructureError:
                    pass                            # let the direct solve decide
    return _factor_solve(k, f), None


def contact_stress(axial, shear, bending, torsion, radius: float) -> np.ndarray:
    """Von Mises stress on a circular contact of radius a from its forces and moments.

    sigma = |N| / A + |M_b| a / I and tau = |V| / A + |T| a / J_p, with
    A = pi a^2, I = pi a^4 / 4, J_p = pi a^4 / 2; stress = sqrt(sigma^2 + 3 tau^2).

    Args:
        axial, shear: (m,) forces N and V, in weights.
        bending, torsion: (m,) moments M_b and T, in weight x sphere radius.
        radius: contact radius a, in sphere radii.

    Returns:
        (m,) stress, in weight / sphere radius^2.
    """
    a = radius
    area, inertia, polar = math.pi * a * a, math.pi * a ** 4 / 4, math.pi * a ** 4 / 2
    sigma = np.abs(axial) / area + np.abs(bending) * a / inertia
    tau = np.abs(shear) / area + np.abs(torsion) * a / polar
    return np.sqrt(sigma ** 2 + 3 * tau ** 2)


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
          guess: "TrussResult | np.ndarray | None" = None, method: str = "auto") -> TrussResult:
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
            ``CG_RTOL``); ignored by the direct solve.
        method: ``"auto"`` (conjugate gradients, falling back to the
            direct solve; direct for very small structures) or
            ``"direct"`` (sparse LU).

    Returns:
        A ``TrussResult`` (see there for shapes, units and signs).

    Raises:
        StructureError: when ``strict`` and some robots have no load path to
            the environment (named in the message); when a connection's
            nodes coincide; when the solve is singular or its residual is
            above ``RESIDUAL_TOL``.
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

    points, tet_a, tet_b, ref = _connections(structure)
    x = points[:, None, :] + params.tet_radius * _TET[None]          # (T, 4, 3) nodes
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
    k, dblk = _assemble(_tet_block(params), diag, off, rows, cols)
    f = np.zeros((len(free), 4, 3))
    f[free % _TETS_PER_ROBOT != 0] = params.load_vector          # sphere nodes only
    u = np.zeros_like(x)
    n_arms = N_SPHERES * int(grounded.sum())       # arms come first in conn, all between free tets
    x0 = _guess_vector(guess, n, free, bond_a, bond_b, tet_a[3 * n:], tet_b[3 * n:])
    u_free, iterations = _solve_free(k, dblk, off, rows, cols, n_arms, points[free], f.ravel(),
                                     params, method, x0)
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
        sensed_force=(np.abs(arm_axial) + arm_bending / params.moment_unit).mean(axis=1),
        arm_axial=arm_axial, arm_shear=shear[arm].reshape(n, 3),
        arm_bending=arm_bending, arm_torsion=torsion[arm].reshape(n, 3),
        bond_axial=axial[bond], bond_shear=shear[bond], bond_bending=bending[bond],
        bond_torsion=torsion[bond], bond_force=force[bond], bond_moment=moment[bond],
        bond_stress=stress, peak_stress=float(stress.max()) if m else 0.0,
        env_reaction=force[bond][env_bond].sum(axis=0),
        displacements=u[:n_tet].mean(axis=1).reshape(n, _TETS_PER_ROBOT, 3),
        floating=floating, node_displacements=u[:n_tet].reshape(n, _TETS_PER_ROBOT, 4, 3),
        iterations=iterations)
