"""The truss FEM's linear algebra: assembling K from its blocks and solving K u = f.

K (the stiffness of ``core.truss``'s grounded part) is symmetric positive
definite. By default (``method="auto"``) it is solved by conjugate gradients
with a two-level preconditioner built on what makes K hard: the elements inside a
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
backward-error check (``RESIDUAL_TOL``). A previous solution (``x0``)
starts CG nearer the answer when a structure grows a robot at a time.

Reuse across joins. A join adds a robot's four tetrahedra and its bonds: K
grows by a few block rows and a few old diagonal blocks stiffen. From
``truss_factor.FACTOR_FROM`` free tetrahedra on, a warm-started solve keeps
a sparse direct factor across joins, applies the joins since exactly
(``core.truss_factor``, before this module; not for a structure whose
factor's predicted fill passes ``truss_factor.FILL_MAX``) and falls back to
what follows. The preconditioner
of the last solve (``Reuse``, handed back with every iterative answer) is
kept and grown: the coarse factorization stays; the tetrahedra added since,
those whose blocks changed since and their neighbours (``LOCAL_RINGS``
deep) get a local coarse level of their own rigid motions, exact and small,
applied before and after the factorized one (a symmetric block
Gauss-Seidel step); the smoother is recomputed for the changed blocks. CG
stops on the same true-residual test, so the answer is the same to the
same tolerance; a grown one needs about 1.5-2 times the iterations and is
rebuilt when they rise (``REUSE_GROWTH``), after ``REUSE_SOLVES`` solves,
when the grounded tetrahedra are not the old ones followed by new ones or
have moved, and when CG fails with it (CG is then rerun with a fresh one
before the direct solve).

It knows blocks, not robots: the model (``core.truss``) builds the element
blocks and reads the forces back.
"""
from __future__ import annotations

import copy
import math

import numpy as np
from scipy.sparse import bsr_matrix, coo_matrix, csc_matrix, csr_matrix
from scipy.sparse.linalg import splu

#: Backward error |K u - f|_inf / (|K|_inf |u|_inf + |f|_inf) above which a
#: solve is rejected (a stable solve gives about 1e-16; a singular one, O(1)).
RESIDUAL_TOL = 1e-9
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
#: From this many free tetrahedra (500 robots) on, a preconditioner built for one solve takes bonded sphere
#: tetrahedra two by two as its coarse aggregates: about 3 times the iterations, but a coarse factorization 4-5
#: times cheaper (measured on the benchmark's towers: even at about 500 robots, 1.5x faster at 1000).
PAIRS_FROM = 2000
#: ... and one built to replace a reused one (``Reuse``), from this many (4000
#: robots): its factorization is paid once in many joins, and single
#: tetrahedra, with half the iterations, are the faster up to there (at 2500
#: robots 2.5 against 3.4 s per join over a rebuild's 50 solves; docs/speed.md).
PAIRS_FROM_REUSED = 16000
#: How far the local coarse level of a grown preconditioner reaches: the
#: blocks that changed since its factorization, and their neighbours this
#: many blocks deep (on the growing pile at 1000 robots: 0 rings, 13-17
#: iterations; 3, 11-12; 5, 10-11; a fresh one, 7).
LOCAL_RINGS = 4
#: From this many free tetrahedra (500 robots) on, a warm-started solve (a structure growing a robot at a time)
#: reuses the last solve's preconditioner; below, building one afresh is the cheaper (the growing pile at 100
#: robots: 31 ms of CPU per join fresh, 74 ms grown; at 1000, 856 ms against 445 ms).
REUSE_FROM = 2000
#: Solves one preconditioner serves (the first included) before it is rebuilt.
REUSE_SOLVES = 50
#: ... or rebuilt once a solve needs more than this many times the iterations
#: of its first solve, plus ``REUSE_SLACK``.
REUSE_GROWTH = 2.0
REUSE_SLACK = 4
#: ... or once the iterations its solves needed beyond its first's add up to
#: what a fresh one costs (ski rental): this factor times the square root of
#: its coarse factors' nonzeros per column (at 1000 robots about 28 iterations
#: on the compact pile, 266 per column; 12 on a slender tower, 44; docs/speed.md).
REUSE_EXCESS_PER_ROOT_FILL = 1.7


class StructureError(ValueError):
    """The structure cannot be solved; the message names the cause.

    Floating robots (strict mode), degenerate geometry, or a singular or
    inaccurate solve.
    """


def assemble(tet_block, diag, off, off_rows, off_cols):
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
        raise StructureError(f"singular stiffness matrix ({exc}); a mechanism or degenerate geometry") from None
    _check_backward_error(k, f, u)
    return u


def _inf_norm(k) -> float:
    """|K|_inf, kept on ``k`` (a solve asks twice); BSR from its blocks (every block row holds its diagonal)."""
    if getattr(k, "_inf_norm", None) is None:
        k._inf_norm = (float(np.add.reduceat(np.abs(k.data).sum(axis=2), k.indptr[:-1], axis=0).max())
                       if isinstance(k, bsr_matrix) else float(abs(k).sum(axis=1).max()))
    return k._inf_norm


def _check_backward_error(k, f: np.ndarray, u: np.ndarray) -> None:
    """Raise StructureError unless |K u - f|_inf / (|K|_inf |u|_inf + |f|_inf) <= RESIDUAL_TOL."""
    k_norm = _inf_norm(k)
    err = np.abs(k @ u - f).max() / (k_norm * np.abs(u).max() + np.abs(f).max())
    if not np.isfinite(err) or err > RESIDUAL_TOL:
        raise StructureError(f"truss solve inaccurate: backward error {err:.3g} > {RESIDUAL_TOL}; "
                             "the stiffness matrix is singular or nearly so")


def _aggregates(n_free: int, rows, cols, n_arms: int, pairs: bool) -> np.ndarray:
    """Coarse aggregate (F,) of each free tetrahedron.

    Each tetrahedron alone, or with ``pairs`` the tetrahedra of a greedy
    matching over the sphere-sphere bonds, two by two.
    """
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
        nodes: (4, 3) offsets of a tetrahedron's nodes from its center.
    """

    def __init__(self, k, dblk, off, rows, cols, centers, agg, nodes: np.ndarray):
        n_free = len(dblk)
        self.k, self.dblk, self.n_lu = k, dblk, n_free
        self.rigid = _rigid_basis(nodes)
        self.lu_loc, self.dblk_lu = None, dblk  # the local coarse level (``grown``), what the factorization saw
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
        lever = (centers - centroid[agg])[:, None, :] + nodes[None]                 # (F, 4, 3)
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

    def grown(self, k, dblk) -> "_TwoLevel":
        """This preconditioner for a grown system whose first tetrahedra are this one's.

        ``k``, ``dblk``: the new free stiffness (BSR) and diagonal blocks. The
        coarse factorization is kept; the smoother is recomputed for the
        blocks that changed and the new ones; the tetrahedra past the
        factorized ones get their own exact coarse level (their rigid
        motions, coupled among themselves), applied before and after the
        factorized one (a symmetric block Gauss-Seidel step on the coarse
        level). LinAlgError or RuntimeError if a new block is singular.
        """
        new = copy.copy(self)
        n_old, n = len(self.dblk), len(dblk)
        changed = np.flatnonzero((dblk[:n_old] != self.dblk).any(axis=(1, 2)))
        todo = np.concatenate([changed, np.arange(n_old, n)])
        new.k, new.dblk = k, dblk
        new.dinv = np.concatenate([self.dinv, np.empty((n - n_old, 12, 12))])
        if len(todo):
            linv = np.linalg.inv(np.linalg.cholesky(dblk[todo]))
            new.dinv[todo] = linv.transpose(0, 2, 1) @ linv
        # the local coarse level: the later tetrahedra and the factorized ones whose blocks changed since
        base = self.dblk_lu
        loc = np.concatenate([np.flatnonzero((dblk[:self.n_lu] != base).any(axis=(1, 2))), np.arange(self.n_lu, n)])
        for _ in range(LOCAL_RINGS if len(loc) else 0):    # and their neighbours, LOCAL_RINGS deep
            loc = np.union1d(loc, k.indices[np.concatenate([np.arange(a, b) for a, b in
                                                            zip(k.indptr[loc], k.indptr[loc + 1])])])
        if len(loc):
            dofs = (12 * loc[:, None] + np.arange(12)).ravel()
            new.loc, new.k_loc = dofs, _block_rows(k, loc)          # its rows (K is symmetric: and columns)
            new.k_loc_t = new.k_loc.T.tocsr()
            rig = bsr_matrix((np.broadcast_to(self.rigid, (len(loc), 12, 6)), np.arange(len(loc)),
                              np.arange(len(loc) + 1)), shape=(len(dofs), 6 * len(loc))).tocsr()
            new.p_loc, new.pt_loc = rig, rig.T.tocsr()
            new.lu_loc = splu((new.pt_loc @ new.k_loc[:, dofs] @ rig).tocsc(), permc_spec="MMD_AT_PLUS_A",
                              diag_pivot_thresh=0.0, options={"SymmetricMode": True})
        return new

    def _smooth(self, r):
        return self.omega * (self.dinv @ r.reshape(-1, 12, 1)).ravel()

    def _local(self, r_loc):
        return self.p_loc @ self.lu_loc.solve(self.pt_loc @ r_loc)

    def _coarse(self, r):
        m = 12 * self.n_lu
        if self.lu_loc is None:
            return self.p @ self.lu.solve(self.pt @ r)
        loc = self.loc
        z = np.zeros_like(r)
        z_loc = self._local(r[loc])
        z[loc] = z_loc
        z[:m] += self.p @ self.lu.solve(self.pt @ (r - self.k_loc_t @ z_loc)[:m])
        z[loc] += self._local(r[loc] - self.k_loc @ z)
        return z

    def __call__(self, r):
        z = self._smooth(r)
        z += self._coarse(r - self.k @ z)
        z += self._smooth(r - self.k @ z)
        return z

def _block_rows(k, rows) -> csr_matrix:
    """Block rows ``rows`` of the BSR matrix ``k``, as a CSR matrix (12 len(rows), k.shape[1])."""
    start, stop = k.indptr[rows], k.indptr[rows + 1]
    count = stop - start
    pick = np.repeat(start - np.cumsum(count) + count, count) + np.arange(int(count.sum()))
    sub = bsr_matrix((k.data[pick], k.indices[pick], np.concatenate([[0], np.cumsum(count)])),
                     shape=(12 * len(rows), k.shape[1]))
    return sub.tocsr()


def _rigid_basis(nodes: np.ndarray) -> np.ndarray:
    """(12, 6) rigid motions of one tetrahedron about its center: translations, then rotations."""
    basis = np.zeros((4, 3, 6))
    basis[..., :3] = np.eye(3)
    for a in range(3):
        basis[..., 3 + a] = np.cross(np.eye(3)[a], nodes)
    return basis.reshape(12, 6)


class Reuse:
    """What an iterative solve leaves for the next one: its preconditioner and how well it did.

    Attributes:
        pre: the preconditioner (``_TwoLevel``).
        tets: (F,) the free tetrahedra it is for, in the caller's numbering.
        centers: (F, 3) their centers (a grown structure keeps its old ones).
        first_iterations: CG iterations of its first solve.
        iterations: of its last solve.
        solves: solves it has served.
        excess: the iterations its solves needed beyond ``first_iterations``, summed.
        excess_limit: the ``excess`` at which it is rebuilt (``REUSE_EXCESS_PER_ROOT_FILL``).
    """

    def __init__(self, pre, tets, centers, first_iterations: int, solves: int = 1, excess: int = 0):
        self.pre, self.tets, self.centers = pre, tets, centers
        self.first_iterations = self.iterations = first_iterations
        self.solves, self.excess = solves, excess
        lu = pre.lu
        self.excess_limit = REUSE_EXCESS_PER_ROOT_FILL * math.sqrt((lu.L.nnz + lu.U.nnz) / max(lu.shape[0], 1))

    def fits(self, tets, centers) -> bool:
        """Whether it can serve a system on ``tets``: its tetrahedra first, unmoved, and still effective."""
        n = len(self.tets)
        return (len(tets) >= n and self.solves < REUSE_SOLVES and self.excess < self.excess_limit
                and self.iterations <= REUSE_GROWTH * self.first_iterations + REUSE_SLACK
                and np.array_equal(tets[:n], self.tets) and np.array_equal(centers[:n], self.centers))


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


def solve_free(k, dblk, off, rows, cols, n_arms, centers, nodes, f, method, x0, tets=None, reuse=None):
    """Displacements of the free dofs, the CG iterations (None for a direct solve) and what the next reuses.

    ``k``, ``dblk``: the free stiffness and its diagonal blocks (``assemble``);
    ``off``, ``rows``, ``cols``: its off-diagonal blocks, the first ``n_arms``
    arms; ``centers`` (F, 3) the free tetrahedra's centers; ``nodes`` (4, 3) a
    tetrahedron's node offsets; ``f`` the load; ``method`` ``"auto"`` or
    ``"direct"``; ``x0`` where CG starts (or None); ``tets`` (F,) the free
    tetrahedra's numbers in the caller's numbering; ``reuse`` what the last
    solve left (a ``Reuse``, grown if it ``fits``; anything else is not used),
    and what is returned: None after a direct solve and for one not
    warm-started or under ``REUSE_FROM`` tetrahedra.
    """
    n_free = len(dblk)
    if method == "auto" and n_free >= DIRECT_BELOW:
        tets = np.arange(n_free) if tets is None else tets
        grows = n_free >= REUSE_FROM and x0 is not None     # warm-started: a growing structure, reuse pays
        x0 = np.zeros_like(f) if x0 is None else x0
        tries = []
        if grows and isinstance(reuse, Reuse) and reuse.fits(tets, centers):
            tries.append(reuse)
        tries.append(None)                          # a fresh preconditioner
        for old in tries:
            try:
                if old is None:
                    pairs = n_free >= (PAIRS_FROM_REUSED if grows else PAIRS_FROM)
                    agg = _aggregates(n_free, rows, cols, n_arms, pairs=pairs)
                    pre = _TwoLevel(k, dblk, off, rows, cols, centers, agg, nodes)
                else:
                    pre = old.pre.grown(k, dblk)
            except (np.linalg.LinAlgError, RuntimeError):
                continue                            # singular blocks: let the direct solve say why
            u, iterations = _pcg(k, f, pre, x0, CG_RTOL, CG_MAXITER)
            if u is None:
                continue
            try:
                _check_backward_error(k, f, u)
            except StructureError:
                continue                            # let a fresh one, or the direct solve, decide
            if not grows:
                return u, iterations, None
            if old is None:
                return u, iterations, Reuse(pre, tets, centers, iterations)
            reused = Reuse(pre, tets, centers, old.first_iterations, old.solves + 1,
                           old.excess + max(0, iterations - old.first_iterations))
            reused.iterations = iterations
            return u, iterations, reused
    return _factor_solve(k, f), None, None
