"""The second flip of the look-ahead, batched: many (pose, pivot) pairs at once.

For each pair, the best distance to the goal that any feasible flip about
that pivot reaches, with the same feasibility rules as ``planner.find_flips``
(resting spheres must lift off, landings must come in, a path that touches
nothing may end hanging; both from one ``planner.Sweep``) but without
refining the contact angle: the contact is interpolated between samples,
which is all a score needs. Engine-free.
"""
from __future__ import annotations

import numpy as np

from .kinematics import OFFSETS


def best_distances(pairs, obs, goal: np.ndarray, params) -> np.ndarray:
    """Best reachable distance to ``goal`` after one flip, per pair.

    Args:
        pairs: list of ``(pose, k)``: a pose and the bonded sphere to pivot on.
        obs: ``planner.Obstacles``.
        goal: (3,) in sphere radii.
        params: ``planner.GaitParams``.

    Returns:
        (len(pairs),) distances (``inf`` where no flip is feasible).
    """
    from .planner import Sweep, distance

    B = len(pairs)
    if B == 0:
        return np.zeros(0)
    sw = Sweep(pairs, obs, params)
    s, h = sw.s, sw.h
    rows = np.repeat(np.arange(B), len(sw.dirs))
    dq = np.tile(sw.dirs, (B, 1))
    allrel = np.broadcast_to(OFFSETS[None] - OFFSETS[sw.ks][:, None, :], (B, 3, 3))[rows]
    # contact angle interpolated between the samples either side of it
    i = np.maximum(sw.first, 1)
    sc = s[i] - h * (params.contact_tol - sw.g_hi) / np.maximum(sw.g_lo - sw.g_hi, 1e-12)
    sc = np.clip(sc, 0.0, s[-1])
    ent = sw.entries(rows, dq)
    sph = ent.points(sc.ravel(), allrel).reshape(B, -1, 3, 3)
    d = np.where(sw.lands, distance(sph, goal, params.measure), np.inf)
    if params.hang:
        hang, sa = sw.hang_angles(refine=False)
        sh = ent.points(sa.ravel(), allrel).reshape(B, -1, 3, 3)
        d = np.minimum(d, np.where(hang, distance(sh, goal, params.measure), np.inf))
    return d.min(axis=1)
