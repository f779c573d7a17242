"""Analysis of sweep records: cells, growth statistics, power-law fits, profiles, stalls.

Pure numpy on the records that ``experiments.sweep`` writes (no simulation, no
plotting): the figures (``tools/figures.py``) and the scorecard
(``tools/results.py``) share these definitions so that a plotted fit and a
scored fit are the same number. Lengths in sphere radii, forces and stresses
in sphere weights.
"""
from __future__ import annotations

from collections import defaultdict

import numpy as np

CELL_KEYS = ("scenario", "robots", "F", "B", "J", "gap")
STALL_TOL = 2.0        # sphere radii: "stalled" = reach grows by less than one sphere diameter from then on


def ok(records: list[dict]) -> list[dict]:
    """The records whose run finished (``error`` is None)."""
    return [r for r in records if not r.get("error")]


def cells(records: list[dict], keys=CELL_KEYS) -> dict[tuple, list[dict]]:
    """Records grouped by ``keys`` (default: everything but the seed), keys sorted, seeds sorted."""
    out = defaultdict(list)
    for r in records:
        out[tuple(r.get(k) for k in keys)].append(r)
    def order(kv):  # numbers by value, None first, strings as strings
        return tuple((0, 0.0, "") if x is None else (1, float(x), "") if isinstance(x, (int, float))
                     else (2, 0.0, str(x)) for x in kv[0])
    return {k: sorted(v, key=lambda r: r["seed"]) for k, v in sorted(out.items(), key=order)}


def select(records: list[dict], **want) -> list[dict]:
    """Records whose fields equal ``want`` (floats compared to 1e-9 relative)."""
    def match(r):
        for k, v in want.items():
            x = r.get(k)
            if isinstance(v, float) or isinstance(x, float):
                if x is None or v is None or not np.isclose(float(x), float(v), rtol=1e-9, atol=0):
                    return False
            elif x != v:
                return False
        return True
    return [r for r in records if match(r)]


def growth(records: list[dict], field: str = "value", length: int | None = None) -> np.ndarray:
    """Per-n values of runs, (runs, length); a run that ended early keeps its last value.

    A bridge stops when it crosses, so its structure then stays as it was.
    """
    series = [np.asarray(r["growth"][field], dtype=float) for r in records]
    length = length or max((len(s) for s in series), default=0)
    out = np.full((len(series), length), np.nan)
    for i, s in enumerate(series):
        if len(s):
            out[i, :len(s)] = s[:length]
            out[i, len(s):] = s[-1]
    return out


def mean_sd(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean and sample standard deviation over runs (axis 0); sd 0 for a single run."""
    m = np.nanmean(a, axis=0)
    sd = np.nanstd(a, axis=0, ddof=1) if a.shape[0] > 1 else np.zeros_like(m)
    return m, sd


def r_squared(y: np.ndarray, fit: np.ndarray) -> float:
    """Coefficient of determination of ``fit`` to ``y`` (NaN when ``y`` is constant)."""
    ss_res = float(np.sum((y - fit) ** 2))
    ss_tot = float(np.sum((y - np.mean(y)) ** 2))
    return 1.0 - ss_res / ss_tot if ss_tot > 0 else float("nan")


def power_fit(x, y) -> dict:
    """Y = a x^p by least squares on (log x, log y); R^2 in log space. Needs x, y > 0.

    Returns {"a", "p", "r2", "n"}; NaN where fewer than 2 usable points.
    """
    x, y = np.asarray(x, float), np.asarray(y, float)
    keep = (x > 0) & (y > 0) & np.isfinite(x) & np.isfinite(y)
    x, y = np.log(x[keep]), np.log(y[keep])
    if len(x) < 2 or np.ptp(x) == 0:
        return {"a": float("nan"), "p": float("nan"), "r2": float("nan"), "n": int(len(x))}
    p, c = np.polyfit(x, y, 1)
    return {"a": float(np.exp(c)), "p": float(p), "r2": r_squared(y, p * x + c), "n": int(len(x))}


def fixed_power_r2(x, y, p: float) -> float:
    """R^2 (log space) of y = a x^p with the exponent fixed at ``p`` and ``a`` fitted."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    keep = (x > 0) & (y > 0)
    lx, ly = np.log(x[keep]), np.log(y[keep])
    if len(lx) < 2:
        return float("nan")
    c = float(np.mean(ly - p * lx))
    return r_squared(ly, p * lx + c)


def linear_fit(x, y) -> dict:
    """Y = m x + c by least squares; {"m", "c", "r2", "n"}."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    keep = np.isfinite(x) & np.isfinite(y)
    x, y = x[keep], y[keep]
    if len(x) < 2 or np.ptp(x) == 0:
        return {"m": float("nan"), "c": float("nan"), "r2": float("nan"), "n": int(len(x))}
    m, c = np.polyfit(x, y, 1)
    return {"m": float(m), "c": float(c), "r2": r_squared(y, m * x + c), "n": int(len(x))}


PROFILE_ALIGNS = ("common", "own")


def profile(records: list[dict], from_top: bool = True, band: float = 1.0, step: float = 1.0,
            z_limit: float | None = None, align: str = "common") -> tuple[np.ndarray, np.ndarray, float]:
    """The paper's cross-section: spheres within ``band`` of a height, summed over final structures.

    Heights are taken every ``step`` from an extreme sphere center (the top
    for a tower, ``from_top``; the tip, the lowest center, for a chain)
    toward the base; ``d`` is the distance from that extreme. Spheres beyond
    ``z_limit`` (a chain's part above the edge) are ignored.

    ``align`` is how the structures are put together, a choice the paper
    leaves to its words ("summing the number of spheres within distance 1
    of a given height across all final towers ... proportional to the
    square of the distance from the top"):

    - ``common`` (the default, the words read literally): a given height is
      the same height in every structure, and the top is the summed
      profile's top, the most extreme center of them all. Fits then use
      1 <= d <= the distance from that top to the base (the least extreme
      center), so the taller structures' tops, which the shorter ones do
      not reach, are part of the profile.
    - ``own``: each structure is measured from its own extreme, and fits
      use 1 <= d <= the shortest structure's length, where every structure
      contributes to every point.

    Returns ``(d, count, d_fit)``: the count summed over structures at each
    d, and the largest d a fit should use.
    """
    return profile_of_heights(heights(records, from_top, z_limit), from_top, band, step, align)


def heights(records: list[dict], from_top: bool = True, z_limit: float | None = None) -> list[np.ndarray]:
    """The sphere centers' heights of each final structure that ``profile`` counts (empty ones left out)."""
    zs = []
    for r in records:
        z = np.array([p[2] for p in r["spheres"]], float)
        if z_limit is not None:
            z = z[z <= z_limit] if not from_top else z[z >= z_limit]
        if len(z):
            zs.append(z)
    return zs


def profile_of_heights(zs: list[np.ndarray], from_top: bool = True, band: float = 1.0, step: float = 1.0,
                       align: str = "common") -> tuple[np.ndarray, np.ndarray, float]:
    """``profile`` of structures given by their spheres' heights (``heights``): ``(d, count, d_fit)``."""
    if align not in PROFILE_ALIGNS:
        raise ValueError(f"align must be one of {', '.join(PROFILE_ALIGNS)}, not {align!r}")
    if not len(zs):
        return np.zeros(0), np.zeros(0), 0.0
    sign = 1.0 if from_top else -1.0  # a height d from the extreme is ext - sign * d
    if align == "common":
        tops, bottoms = [z.max() for z in zs], [z.min() for z in zs]
        ext, base = (max(tops), min(bottoms)) if from_top else (min(bottoms), max(tops))
        length = abs(ext - base)
        d = np.arange(0.0, length + 1e-9, step)
        h = ext - sign * d
        tot = sum(np.sum(np.abs(z[None, :] - h[:, None]) <= band, axis=1) for z in zs)
        return d, np.asarray(tot, float), float(length)
    per, reach = [], []
    for z in zs:
        ext = z.max() if from_top else z.min()
        base = z.min() if from_top else z.max()
        length = abs(ext - base)
        d = np.arange(0.0, length + 1e-9, step)
        h = ext - sign * d
        per.append(np.sum(np.abs(z[None, :] - h[:, None]) <= band, axis=1))
        reach.append(length)
    m = max(len(c) for c in per)
    tot = np.zeros(m)
    for c in per:
        tot[:len(c)] += c
    return np.arange(m) * step, tot, float(min(reach))


#: The structures with a shape claim (ReactiveBuild, sections 4.1, 4.2): the ``profile`` arguments that
#: measure them (a tower from its top; a chain from its tip, the part near the edge, above z = -3, left
#: out), what d is measured from, and the paper's exponent (towers d^2, chains d^1.75, mean R^2 0.992).
SHAPES = {"tower": {"profile": {"from_top": True}, "from": "top", "paper": 2.0},
          "chain": {"profile": {"from_top": False, "z_limit": -3.0}, "from": "tip", "paper": 1.75}}


def shape_profile(records: list[dict], structure: str, align: str = "common") -> tuple[np.ndarray, np.ndarray, float]:
    """``profile`` of a tower's or a chain's final structures, measured as ``SHAPES`` says."""
    return profile(records, align=align, **SHAPES[structure]["profile"])


def profile_fit(d: np.ndarray, count: np.ndarray, d_common: float) -> dict:
    """Power law of count against distance over 1 <= d <= d_common (NaN with fewer than 4 points)."""
    keep = (d >= 1.0) & (d <= d_common) & (count > 0)
    if keep.sum() < 4:
        return {"a": float("nan"), "p": float("nan"), "r2": float("nan"), "n": int(keep.sum())}
    return power_fit(d[keep], count[keep])


def stall_n(values, tol: float = STALL_TOL) -> int:
    """The first n after which the metric grows by less than ``tol`` over the rest of the run.

    ``values[k]`` is the metric after robot k+1; the result is the smallest n
    with ``max(values[n-1:]) - values[n-1] < tol``. A run still lengthening
    at its end gives n close to its length.
    """
    v = np.asarray(values, float)
    if len(v) == 0:
        return 0
    future_max = np.maximum.accumulate(v[::-1])[::-1]
    ok_ = np.nonzero(future_max - v < tol)[0]
    return int(ok_[0]) + 1


def support_height(rec: dict, ledge_top: float = 0.0) -> float:
    """Height above the ledge's top of the highest sphere center behind the edge (x < 0), less one radius.

    0 for a single layer of robots lying on the ledge; a support structure
    (robots stacked behind the edge) makes it grow.
    """
    pts = np.asarray(rec["spheres"], float).reshape(-1, 3)
    behind = pts[pts[:, 0] < 0.0]
    if len(behind) == 0:
        return 0.0
    return float(max(0.0, behind[:, 2].max() - ledge_top - 1.0))


def width(rec: dict) -> float:
    """A structure's horizontal spread: the rms distance of its spheres from their vertical centroid axis.

    The paper's towers "become taller, skinnier" as F rises; with the number of
    robots fixed this is how far, on average, the spheres sit from the tower's axis.
    """
    xy = np.asarray(rec["spheres"], float)[:, :2]
    return float(np.sqrt(((xy - xy.mean(axis=0)) ** 2).sum(axis=1).mean()))
