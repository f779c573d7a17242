"""The second flip of the look-ahead, batched: many (pose, pivot) pairs at once.

For each pair, the best distance to the goal that any feasible flip about
that pivot reaches, with the same feasibility rules as ``planner.find_flips``
(resting spheres must lift off, landings must come in, a path that touches
nothing may end hanging) but without refining the contact angle: the
contact is interpolated between samples, which is all a score needs. One
vectorized pass replaces a Python loop over pairs, which is what the look-ahead
spends its time on otherwise. Engine-free.
"""
from __future__ import annotations

import numpy as np

from . import robot
from .kinematics import OFFSETS, THETA, path_points

_FAR = 1e6  # padding sphere, far from everything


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
    from .planner import DIAM, LIFT_TOL, MIN_RATE, REACH, distance

    B = len(pairs)
    if B == 0:
        return np.zeros(0)
    dirs = params.joint_dirs()
    h = params.sample_angle
    s = np.arange(1, int(np.ceil(params.max_angle / h)) + 1) * h
    ks = np.array([k for _, k in pairs])
    RS = np.stack([p.sphere_rotation(k) for p, k in pairs])                  # (B, 3, 3)
    P = np.stack([p.p + p.R @ OFFSETS[k] for p, k in pairs])                 # (B, 3) pivots
    a0 = np.array([p.q[2 * k] for p, k in pairs])
    b0 = np.array([p.q[2 * k + 1] for p, k in pairs])
    others = np.array([[j for j in range(3) if j != k] for k in ks])         # (B, 2)
    rel = OFFSETS[others] - OFFSETS[ks][:, None, :]                          # (B, 2, 3)
    start = np.stack([p.spheres() for p, _ in pairs])                        # (B, 3, 3)
    # neighbours per pair, padded to a common count with far-away spheres
    near = [obs.near(P[b], REACH + DIAM + params.contact_tol) for b in range(B)]
    nb = max([len(x) for x in near] + [1])
    nbr = np.full((B, nb, 3), _FAR)
    for b, idx in enumerate(near):
        nbr[b, :len(idx)] = obs.spheres[idx]

    nbr2 = (nbr * nbr).sum(-1)                                               # (B, nb)
    nbrT = np.ascontiguousarray(nbr.transpose(0, 2, 1))                     # (B, 3, nb)

    def clearance(c):  # c (B, ..., 3) -> (B, ...)
        g = obs.env.sdf(c) - robot.SPHERE_RADIUS
        flat = c.reshape(B, -1, 3)
        # |a - b|^2 = |a|^2 + |b|^2 - 2 a.b, the cross term as one batched matrix product
        d2 = (flat * flat).sum(-1)[..., None] + nbr2[:, None, :] - 2.0 * (flat @ nbrT)
        d = np.sqrt(np.maximum(d2.min(-1), 0.0)) - DIAM
        return np.minimum(g, d.reshape(c.shape[:-1]))

    roll = a0[:, None, None] + dirs[None, :, 0, None] * s[None, None, :]        # (B, m, ns)
    hinge = b0[:, None, None] + dirs[None, :, 1, None] * s[None, None, :]
    th = THETA[ks]
    pts = path_points(RS, P, roll, hinge, th, np.concatenate([rel, -OFFSETS[ks][:, None, :]], axis=1))
    free, zc = pts[..., :2, :], pts[..., 2, 2]                                  # (B, m, ns, 2, 3), (B, m, ns)
    gj = clearance(free)                                                        # (B, m, ns, 2)
    g0 = clearance(np.take_along_axis(start, others[:, :, None], axis=1))       # (B, 2)
    gmin = gj.min(-1)
    touch = gmin <= params.contact_tol
    resting = g0 <= LIFT_TOL
    lifts = np.all(~resting[:, None, :] | (gj[:, :, 0, :] - g0[:, None, :] >= MIN_RATE * h), axis=-1)
    first = np.argmax(touch, axis=-1)                                          # (B, m)
    i = np.maximum(first, 1)
    g_hi = np.take_along_axis(gmin, i[..., None], -1)[..., 0]
    g_lo = np.take_along_axis(gmin, (i - 1)[..., None], -1)[..., 0]
    land = lifts & ~touch[:, :, 0] & touch.any(-1) & (g_lo - g_hi >= MIN_RATE * h)
    # contact angle interpolated between the samples either side of it
    sc = s[i] - h * (params.contact_tol - g_hi) / np.maximum(g_lo - g_hi, 1e-12)
    sc = np.clip(sc, s[0] * 0.0, s[-1])
    allrel = np.broadcast_to(OFFSETS[None] - OFFSETS[ks][:, None, :], (B, 3, 3))
    sph = path_points(RS, P, a0[:, None] + dirs[None, :, 0] * sc, b0[:, None] + dirs[None, :, 1] * sc, th, allrel)
    d = np.where(land, distance(sph, goal, params.measure), np.inf)
    if params.hang:
        interior = np.zeros_like(zc, dtype=bool)
        interior[..., 1:-1] = (zc[..., 1:-1] <= zc[..., :-2]) & (zc[..., 1:-1] <= zc[..., 2:])
        has = interior.any(-1)
        im = np.argmax(interior, -1)                                            # first interior minimum
        idx = np.arange(zc.shape[-1])
        clear_before = ~np.any(touch & (idx[None, None, :] <= im[..., None] + 1), axis=-1)
        zmin = np.take_along_axis(zc, im[..., None], -1)[..., 0]
        z0 = np.array([p.p[2] for p, _ in pairs])[:, None]
        hang = lifts & ~touch[:, :, 0] & has & clear_before & (zmin <= z0 - 0.1)
        sa = s[im]
        sh = path_points(RS, P, a0[:, None] + dirs[None, :, 0] * sa, b0[:, None] + dirs[None, :, 1] * sa, th, allrel)
        d = np.minimum(d, np.where(hang, distance(sh, goal, params.measure), np.inf))
    return d.min(axis=1)
