"""The truss kept factored across joins: a sparse direct factor of K, updated exactly.

A join adds a robot's four tetrahedra (48 unknowns) and its bonds; the old
part of the free stiffness K changes only in the diagonal blocks of the
few tetrahedra it bonds to. So a factorization of an earlier K (K0, sparse
LU, SuperLU in symmetric mode, minimum degree on K + K^T, as the direct
solve) stays valid for everything else, and the joins since it are applied
exactly, by a Schur complement over the update block: the old unknowns
whose blocks changed since (S, s of them) and the new ones (m).

With x the old unknowns and y the new ones, K = [[K0 + J E J^T, J B],
[B^T J^T, C]], where J picks S from the old unknowns, E (s x s, block
diagonal) is the change of S's diagonal blocks, B (s x m) the blocks
between S and the new unknowns and C (m x m, sparse) the new unknowns'
own. Writing x0 = K0^-1 f_old and G = J^T K0^-1 J (s x s), the solution
is x = x0 - K0^-1 J w with w = E z + B y, where z = J^T x solves the dense
(I + G (E - B C^-1 B^T)) z = J^T x0 - G B C^-1 f_new and y = C^-1 (f_new -
B^T z) (C factorized sparse at each join). G is kept between joins and
grown by the columns of the tetrahedra S gains: e_a^T K0^-1 e_b is
(L^-1 P e_a)^T D^-1 (L^-1 P e_b) (symmetric mode: U = D L^T), and L^-1 of
a unit vector is nonzero only on its reach in L's graph, so each column
is a sparse forward solve (``_forward_reach``, compiled with numba; full
solves with the factor without it). A join then costs those forward
solves, C's factorization and solves, the dense system, and one solve
with K0's factor (x0 is kept while the old load is unchanged).

K0 is refactorized (K becomes the new K0, S and the new unknowns empty)
when the free tetrahedra are not K0's followed by new ones or have moved
(a floating robot grounded, a fall), when a block between two of K0's
tetrahedra differs (a broken bond), when an updated answer fails the
backward-error check, and once the updates' counted work passes
``REFACTOR_WORK`` times the factorization's (or s + m ``UPDATE_MAX``).
Every answer passes the same check as the other solves
(``truss_solver.RESIDUAL_TOL``). The rule counts, never times, so a run
is the same each time.

Compact structures stay on conjugate gradients. The factor's fill grows
with how compact a structure is (a pile's L holds 264 nonzeros per unknown
at 1000 robots, a tower's 49), and with it the solve with K0's factor and
the forward solves' reach; past about 220 a join costs what CG's does, or
more. So before each factorization the fill is predicted from the
tetrahedra's graph (``predicted_fill``: minimum degree on the block
pattern, a few ms at 1000 robots, within 6% of the factor's own); past
``FILL_MAX`` the structure is solved by ``truss_solver.solve_free`` instead,
and the decision is carried across joins (``OnCG``, beside CG's own
reuse) and made again every ``RECHECK_SOLVES`` solves. It, too, counts.
"""
from __future__ import annotations

import copy

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.linalg import splu

from .truss_solver import Reuse, StructureError, _block_rows, _check_backward_error, _to_csc
from .truss_solver import solve_free as _solve_cg

#: From this many free tetrahedra (201 robots) on, a warm-started solve (a
#: structure growing a robot at a time) keeps a factorization across joins.
#: On seed 7's tower it pays from 101 robots, the fewest tried (101-150: 8
#: against 22 ms a join, docs/speed.md); from 201, every stored record (at most
#: 200 robots) and the 100-robot quickstart rerun byte for byte.
FACTOR_FROM = 804
#: Unknowns in the update block (s + m: the old ones whose blocks changed since
#: the factorization, and the new ones) past which K is refactorized.
UPDATE_MAX = 6000
#: ... or once the work of the updates since the factorization, counted as
#: s^3 / 3 (the dense system) + 24 m q (the solves with C, q the old unknowns
#: coupled to new ones) a join, passes this many times the factorization's,
#: counted as the sum of L's column counts squared (ski rental; a count, not a
#: timing, so runs repeat). Measured on the 1000-robot tower's joins 940-1000:
#: 0.5, 1.5 and 4 give 61-65, 59-60 and 64-66 ms a join (docs/speed.md).
REFACTOR_WORK = 1.5

#: Nonzeros of L per unknown, predicted (``predicted_fill``), past which a
#: structure is solved by conjugate gradients, not factored. On the
#: benchmark's growing pile (docs/speed.md): 123 at 250 robots, 180 at 500 (the
#: factor 2.2 times faster than CG), 226 at 750 (the same), 281 at 1000 (no
#: faster; mean 1.9 times slower); seed 7's tower at 1000 robots: about 50.
FILL_MAX = 200.0
#: Solves on conjugate gradients (``OnCG``) after which the fill is predicted again.
RECHECK_SOLVES = 50

_KEY = np.int64(1) << np.int64(32)


def _forward_reach(indptr, indices, data, starts, mark, pos):
    """X = L^-1 [e_starts], L unit lower triangular (CSC), on its nonzero rows only.

    ``mark``, ``pos``: (n,) work arrays, ``mark`` all False on entry and on
    return. Returns ``(reach, x)``: the rows (ascending) where some column
    of X is nonzero, and X on them (len(reach), len(starts)).
    """
    n = len(mark)
    stack, reach = np.empty(n, dtype=np.int64), np.empty(n, dtype=np.int64)
    top = count = 0
    for j in starts:
        mark[j] = True
        stack[top] = j
        top += 1
    while top:                                           # the reach of the starts in L's graph
        top -= 1
        j = stack[top]
        reach[count] = j
        count += 1
        for q in range(indptr[j], indptr[j + 1]):
            i = indices[q]
            if i > j and not mark[i]:
                mark[i] = True
                stack[top] = i
                top += 1
    rows = np.sort(reach[:count])                          # ascending: an order of elimination
    for a in range(len(rows)):
        pos[rows[a]] = a
        mark[rows[a]] = False
    r = len(starts)
    x = np.zeros((len(rows), r))
    for c in range(r):
        x[pos[starts[c]], c] = 1.0
    xa = np.empty(r)
    for a in range(len(rows)):
        j = rows[a]
        for c in range(r):
            xa[c] = x[a, c]
        for q in range(indptr[j], indptr[j + 1]):
            i = indices[q]
            if i > j:
                b, v = pos[i], data[q]
                for c in range(r):
                    x[b, c] -= v * xa[c]
    return rows, x


_KERNEL: list = []


def _kernel():
    """``_forward_reach`` compiled (numba, BSD; imported at the first factor, not with the module), or None."""
    if not _KERNEL:
        try:
            from numba import njit
            _KERNEL.append(njit(cache=True, nogil=True)(_forward_reach))
        except ImportError:                        # pragma: no cover - numba is a dependency
            _KERNEL.append(None)                   # then G's columns are full solves
    return _KERNEL[0]


def _old_pairs(off, rows, cols, n_old: int):
    """Sorted keys and blocks (rows the lower-numbered tetrahedron) of the blocks among the first ``n_old``."""
    old = (rows < n_old) & (cols < n_old)
    r, c, blk = rows[old], cols[old], off[old]
    swap = r > c
    blk = np.where(swap[:, None, None], blk.transpose(0, 2, 1), blk)
    key = np.minimum(r, c).astype(np.int64) * _KEY + np.maximum(r, c)
    order = np.argsort(key, kind="stable")
    return key[order], blk[order]


def predicted_fill(n_free: int, rows, cols) -> float:
    """Nonzeros of K's factor L per unknown, as the factorization would give, from the tetrahedra's graph.

    The block pattern (one node per free tetrahedron, an edge per block
    ``rows[i]``, ``cols[i]``; its diagonal made dominant, so it factors
    without pivoting) is factored as K is (SuperLU, minimum degree on A +
    A^T, symmetric mode). Its L's off-diagonal nonzeros are 12 x 12 blocks of
    K's L, its diagonal ones 12 x 12 lower triangles (78 nonzeros).

    Args:
        n_free: free tetrahedra (K has 12 ``n_free`` unknowns).
        rows, cols: (B,) the tetrahedra of each off-diagonal block (each pair once).

    Returns:
        The predicted nonzeros of L (unit diagonal included) per unknown.
    """
    if n_free == 0:
        return 0.0
    rows, cols = np.asarray(rows, dtype=np.int64), np.asarray(cols, dtype=np.int64)
    degree = np.bincount(rows, minlength=n_free) + np.bincount(cols, minlength=n_free)
    diag = np.arange(n_free)
    pattern = coo_matrix((np.concatenate([-np.ones(2 * len(rows)), degree + 1.0]),
                          (np.concatenate([rows, cols, diag]), np.concatenate([cols, rows, diag]))),
                         shape=(n_free, n_free)).tocsc()
    lower = splu(pattern, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                 options={"SymmetricMode": True}).L
    return (144 * (lower.nnz - n_free) + 78 * n_free) / (12 * n_free)


class OnCG:
    """What a solve left when the predicted fill kept the structure on conjugate gradients.

    Attributes:
        cg: ``truss_solver.solve_free``'s own reuse (a ``truss_solver.Reuse``, or None).
        fill: the fill predicted (``predicted_fill``) when the decision was made.
        solves: solves on CG since then (the first included); at ``RECHECK_SOLVES`` it is made again.
    """

    def __init__(self, cg, fill: float, solves: int = 1):
        self.cg, self.fill, self.solves = cg, fill, solves


def _dofs(tets: np.ndarray) -> np.ndarray:
    return (12 * tets[:, None] + np.arange(12)).ravel()


class Factored:
    """A factorization of K0 and what the joins since it have touched.

    Attributes:
        lu: SuperLU factor of K0 (12 F0 unknowns).
        tets, centers: (F0,) K0's free tetrahedra in the caller's numbering, (F0, 3) their centers.
        s_tets: (s / 12,) K0's tetrahedra in the update block, in the order they entered it.
        g: (s, s) G = J^T K0^-1 J on their unknowns.
        solves: solves since the factorization (the first included).
    """

    def __init__(self, k, dblk, off, rows, cols, tets, centers):
        self.lu = splu(_to_csc(k), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                       options={"SymmetricMode": True})        # RuntimeError if singular
        self.tets, self.centers, self.dblk0 = tets.copy(), centers.copy(), dblk.copy()
        self.keys, self.blocks = _old_pairs(off, rows, cols, len(dblk))
        self.s_tets, self.g, self.solves = np.zeros(0, dtype=np.int64), np.zeros((0, 0)), 1
        self.f0 = self.x0 = None                      # the last old load and K0^-1 of it
        counts = np.diff(self.lu.L.indptr).astype(float)
        self.factor_work, self.work = float(counts @ counts), 0.0     # sum of L's column counts squared
        self.reach = []                               # per tetrahedron of s_tets: (rows, L^-1 P e) on its rows
        if _kernel() is not None:                     # K0 = P^T L D L^T P (symmetric mode: U = D L^T)
            lower = self.lu.L.tocsc()
            self.lower, self.d = lower, self.lu.U.diagonal()
            self.mark, self.pos = np.zeros(lower.shape[0], dtype=np.bool_), np.empty(lower.shape[0], dtype=np.int64)

    def _g_grown(self, add: np.ndarray) -> tuple[np.ndarray, list]:
        """G grown by the tetrahedra ``add`` (``g`` extended), and their reaches, by sparse forward solves."""
        low, perm, d = self.lower, self.lu.perm_r, self.d
        n_old = len(self.reach)
        reach = list(self.reach)
        g = np.zeros((12 * (n_old + len(add)),) * 2)
        g[:12 * n_old, :12 * n_old] = self.g
        work = np.zeros((low.shape[0], 12))
        for t in add:
            rows, x = _kernel()(low.indptr, low.indices, low.data, perm[12 * t + np.arange(12)].astype(np.int64),
                                self.mark, self.pos)
            reach.append((rows, x))
            work[rows] = x / d[rows, None]
            a = len(reach) - 1
            for b, (rows_b, x_b) in enumerate(reach):
                blk = x_b.T @ work[rows_b]                  # G[b, a]
                g[12 * b:12 * b + 12, 12 * a:12 * a + 12] = blk
                g[12 * a:12 * a + 12, 12 * b:12 * b + 12] = blk.T
            work[rows] = 0.0
        return g, reach

    def fits(self, off, rows, cols, tets, centers) -> bool:
        """Whether K0's tetrahedra come first in ``tets``, unmoved, with the same blocks among them."""
        n = len(self.tets)
        if not (len(tets) >= n and np.array_equal(tets[:n], self.tets)
                and np.array_equal(centers[:n], self.centers)):
            return False
        keys, blocks = _old_pairs(off, rows, cols, n)
        return np.array_equal(keys, self.keys) and np.array_equal(blocks, self.blocks)

    def updated(self, k, dblk, rows, cols, f):
        """``(u, state)``: K u = f from K0's factor and the update block, or None when it is too large.

        ``state`` is a copy of this one with the update block's unknowns and
        G grown; this one is left as it was. The answer is not yet checked.
        """
        n0 = len(self.tets)
        d0 = 12 * n0
        changed = np.flatnonzero((dblk[:n0] != self.dblk0).any(axis=(1, 2)))
        link = np.concatenate([rows[(rows < n0) & (cols >= n0)], cols[(cols < n0) & (rows >= n0)]])
        add = np.setdiff1d(np.union1d(changed, link), self.s_tets)
        s_tets = np.concatenate([self.s_tets, add])
        new = np.arange(n0, len(dblk))
        s, m = 12 * len(s_tets), 12 * len(new)
        s_dofs, add_dofs, old_dofs = _dofs(s_tets), _dofs(add), _dofs(self.s_tets)
        if m:                                          # the new unknowns' block C and B^T (m x s), sparse
            new_rows = _block_rows(k, new)
            bt = new_rows[:, s_dofs].tocsc()
            nz = np.flatnonzero(np.diff(bt.indptr))    # the unknowns of S coupled to the new ones
        work = self.work + s ** 3 / 3 + (24 * m * len(nz) if m else 0)
        if s + m > UPDATE_MAX or work >= REFACTOR_WORK * self.factor_work:
            return None
        same_load = self.f0 is not None and np.array_equal(f[:d0], self.f0)
        if _kernel() is not None:                      # G's new columns by sparse forward solves
            g, reach = self._g_grown(add)
            x0 = self.x0 if same_load else self.lu.solve(f[:d0])
        else:                                          # ... or by full solves, in one call with the load
            reach = self.reach
            rhs = np.zeros((d0, 1 + len(add_dofs)))
            rhs[:, 0] = f[:d0]
            rhs[add_dofs, 1 + np.arange(len(add_dofs))] = 1.0
            sol = self.lu.solve(rhs)
            x0, cols_new = sol[:, 0], sol[:, 1:]
            upper = cols_new[old_dofs]                              # G between the old and the added unknowns
            g = np.block([[self.g, upper], [upper.T, cols_new[add_dofs]]])
        e = np.zeros((s, s))
        diff = dblk[s_tets] - self.dblk0[s_tets]
        for i in range(len(s_tets)):
            e[12 * i:12 * i + 12, 12 * i:12 * i + 12] = diff[i]
        # y = C^-1 (f_new - B^T z) eliminated: (I + G (E - B C^-1 B^T)) z = J^T x0 - G B C^-1 f_new
        rhs, y = x0[s_dofs].copy(), np.zeros(0)
        cap = (g.reshape(s, len(s_tets), 12).transpose(1, 0, 2) @ diff).transpose(1, 0, 2).reshape(s, s)  # G E
        cap[np.diag_indices(s)] += 1.0
        if m:
            lu_c = splu(new_rows[:, d0:].tocsc(), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                        options={"SymmetricMode": True})
            btn = bt[:, nz]
            sol = lu_c.solve(np.column_stack([btn.toarray(), f[d0:]]))
            cb, cf = sol[:, :-1], sol[:, -1]
            gn = g[:, nz]
            cap[:, nz] -= gn @ (btn.T @ cb)
            rhs -= gn @ (btn.T @ cf)
        z = np.linalg.solve(cap, rhs) if s else rhs
        x = x0
        if m:
            y = cf - cb @ z[nz]
        if s:
            corr = np.zeros(d0)
            corr[s_dofs] = e @ z + (bt.T @ y if m else 0.0)
            x = x0 - self.lu.solve(corr)
        state = copy.copy(self)
        state.s_tets, state.g, state.solves, state.reach, state.work = s_tets, g, self.solves + 1, reach, work
        state.f0, state.x0 = f[:d0].copy(), x0
        return np.concatenate([x, y]), state


def factored_solve(k, dblk, off, rows, cols, f, tets, centers, state):
    """``(u, None, state)`` for K u = f, from ``state``'s factor updated, or from a fresh factor of K.

    ``k``, ``dblk``, ``off``, ``rows``, ``cols``: the free stiffness, its
    diagonal and off-diagonal blocks (``truss_solver.assemble``); ``f`` the
    load; ``tets`` (F,) and ``centers`` (F, 3) the free tetrahedra's numbers
    in the caller's numbering and their centers; ``state`` what the last
    solve left (a ``Factored``, or anything else: then a fresh factor).
    None when K cannot be factored or the answer fails the backward-error
    check (the caller then solves another way); an ``OnCG`` (its ``cg``
    None), and no factor, when the fill predicted for a fresh one is past
    ``FILL_MAX``.
    """
    if isinstance(state, Factored) and state.fits(off, rows, cols, tets, centers):
        try:
            got = state.updated(k, dblk, rows, cols, f)
            if got is not None:
                _check_backward_error(k, f, got[0])
                return got[0], None, got[1]
        except (StructureError, RuntimeError, np.linalg.LinAlgError):
            pass                                            # inaccurate, or C or the dense system singular: refactorize
    fill = predicted_fill(len(dblk), rows, cols)
    if fill > FILL_MAX:
        return OnCG(None, fill)                             # too dense to pay: conjugate gradients
    try:
        state = Factored(k, dblk, off, rows, cols, tets, centers)
    except RuntimeError:
        return None
    u = state.lu.solve(f)
    try:
        _check_backward_error(k, f, u)
    except StructureError:
        return None
    state.f0, state.x0 = f.copy(), u                  # K0^-1 of the load: kept while the old load is unchanged
    return u, None, state


def solve_free(k, dblk, off, rows, cols, n_arms, centers, nodes, f, method, x0, tets=None, reuse=None):
    """``truss_solver.solve_free``, with the factor kept across joins first for a large growing structure.

    The same arguments and return. From ``FACTOR_FROM`` free tetrahedra, with
    ``method="auto"`` and a warm start (``x0``), ``factored_solve`` answers
    unless it cannot or the structure is too compact (its predicted fill past
    ``FILL_MAX``: then an ``OnCG`` is returned, holding CG's reuse, and the
    structure stays on CG for ``RECHECK_SOLVES`` solves before the fill is
    predicted again); then, and below, ``truss_solver.solve_free`` does, given
    ``reuse`` only if it is its own (a ``truss_solver.Reuse``, or the one an
    ``OnCG`` holds).
    """
    on_cg = None
    if method == "auto" and x0 is not None and len(dblk) >= FACTOR_FROM:
        if isinstance(reuse, OnCG) and reuse.solves < RECHECK_SOLVES:
            on_cg = OnCG(None, reuse.fill, reuse.solves + 1)
        else:
            tets = np.arange(len(dblk)) if tets is None else tets
            got = factored_solve(k, dblk, off, rows, cols, f, tets, centers, reuse)
            if isinstance(got, tuple):
                return got
            on_cg = got
    if isinstance(reuse, OnCG):
        reuse = reuse.cg
    u, iterations, cg = _solve_cg(k, dblk, off, rows, cols, n_arms, centers, nodes, f, method, x0, tets,
                                  reuse if isinstance(reuse, Reuse) else None)
    if on_cg is not None:
        on_cg.cg = cg
        return u, iterations, on_cg
    return u, iterations, cg

