"""Bootstrap intervals for the scorecard's other claims: shapes, trends in B and J, the cantilever's stall N, Table 1.

The same machinery as the laws' (``intervals.bootstrap``: the structures
resampled with replacement within each cell, the 2.5th to 97.5th percentile
of the resampled figure), on the figures the scorecard's rules judge
(``experiments.claims``):

- the shape claims: the exponent of the profile summed over a cell's k
  structures at common heights (k = the cell's runs: 100 at the paper's
  sample), at each F, its median over F, and the mean R^2 over F;
- the trends in B and J: the exponent in B at each F (the paper's ~1/B:
  -1), and the share of steps between neighbouring cells that go the
  paper's way (the paper's words: every step, 1);
- the tower "skinnier as F rises": the share of steps in F whose mean
  width falls (``analysis.width``), and each F's mean width;
- the cantilever's stall N: the median over runs at each F (the paper's 5,
  17, 20 at F = 1, 2.5, 5; "still lengthening", the last 20% of the run, at
  F = 10 and 25); its support structure: the median height stacked behind
  the edge at each F (the rule's "grown": at least ``claims.SUPPORT_GROWN``);
- Table 1: each cell's Weibull median (right-censored at the run's cap) and
  success rate, and how many cells reproduce; the bridge's trends, the share
  of steps between cells whose success rates go the paper's way.

Reads records only.
"""
from __future__ import annotations

import math

import numpy as np

from . import analysis as an
from . import claims
from . import table1 as t1
from .claims import fam, steps_holding
from .intervals import bootstrap, inside

#: The shape claims as the scorecard names them; the paper's mean R^2 of both.
SHAPE_CLAIMS = {"tower": "spheres near a height ~ (distance from top)^2", "chain": "shape ~ (distance from tip)^1.75"}
SHAPE_R2 = 0.992
#: The trends: (structure, swept key, its values in order, the F they were swept at, field, direction, the
#: paper's exponent in the key or None, the pair the paper calls close or None, the claim as the scorecard names it).
TRENDS = tuple(
    [("tower", "B", (1.5, 3.0, 6.0, 10.0), (2.5, 5.0), f, -1, -1.0, None, f"{w} falls with B (~1/B)")
     for f, w in (("peak_stress", "stress"), ("value", "height"))]
    + [("tower", "J", (1000, 5, 2, 1), (2.5, 5.0), "value", +1, None, (1000, 5),
        "smaller J taller (J=5 close to J=1000)"),
       ("tower", "J", (1000, 5, 2, 1), (2.5, 5.0), "peak_stress", +1, None, (1000, 5),
        "smaller J more stressed (J=5 close to J=1000)")]
    + [("chain", "B", (1.5, 3.0, 6.0, 10.0), (2.5, 5.0), f, -1, -1.0, None, f"{w} falls with B (as the tower, ~1/B)")
       for f, w in (("peak_stress", "stress"), ("value", "length"))]
    + [("chain", "J", (1000, 5, 2, 1), (2.5, 5.0), "value", +1, None, (1000, 5),
        "smaller J longer (as the tower, J=5 close to J=1000)"),
       ("chain", "J", (1000, 5, 2, 1), (2.5, 5.0), "peak_stress", +1, None, (1000, 5),
        "smaller J more stressed (as the tower, J=5 close to J=1000)"),
       ("cantilever", "B", (1.5, 3.0, 6.0, 10.0), (2.5, 5.0), "value", -1, -1.0, None,
        "reach falls with B (as the tower, ~1/B)"),
       ("cantilever", "J", (1000, 5, 2, 1), (2.5, 5.0), "value", +1, None, (1000, 5),
        "smaller J reaches further (as the tower, J=5 close to J=1000)")])
SKINNIER_CLAIM = "skinnier as F rises"
SUPPORT_CLAIM = "a support structure grows behind the edge"
TABLE1_CLAIM = "Table 1 cells (median, variance, SR)"
STALL_PAPER = {1.0: 5, 2.5: 17, 5.0: 20}
STALL_CLAIM = "lengthening stops after about N = 5, 17, 20 for F = 1, 2.5, 5"
KEEPS_CLAIM = "F = 10 and 25 keep lengthening to the end of the run"


def _objects(items) -> np.ndarray:
    """A 1-d object array of ``items`` (arrays of unequal length, records), for the bootstrap to index."""
    a = np.empty(len(items), dtype=object)
    for i, x in enumerate(items):
        a[i] = x
    return a


def _row(structure, claim, what, fig, lo, hi, paper, runs, verdict=None, fmt=None) -> dict:
    """One row of the intervals' table (``intervals.markdown``; ``fmt``: how its figures are written)."""
    row = {"structure": structure, "claim": claim, "kind": None, "what": what, "figure": float(fig),
           "lo": float(lo), "hi": float(hi), "paper": paper, "inside": inside(paper, lo, hi), "runs": runs}
    row.update({k: v for k, v in (("verdict", verdict), ("fmt", fmt)) if v})
    return row


def shape_statistic(cells: dict, structure: str, align: str = "common") -> np.ndarray:
    """``[median exponent over F, mean R^2 over F, exponent at each F...]`` of the summed profiles.

    Args:
        cells: {F: the structures' sphere heights (``analysis.heights``), one array per structure}.
        structure: ``tower`` or ``chain`` (``analysis.SHAPES``); align: ``analysis.PROFILE_ALIGNS``.
    """
    from_top = an.SHAPES[structure]["profile"]["from_top"]
    fits = [an.profile_fit(*an.profile_of_heights(list(zs), from_top, align=align)) for zs in cells.values()]
    p = np.array([f["p"] for f in fits])
    r2 = np.array([f["r2"] for f in fits])
    ok = np.isfinite(p)
    head = [float(np.median(p[ok])), float(np.mean(r2[ok]))] if ok.any() else [math.nan, math.nan]
    return np.concatenate([head, p])


def shape_intervals(recs: list[dict], draws: int = 1000, seed: int = 0) -> list[dict]:
    """The shape claims' exponents (each F, their median) and mean R^2, with intervals."""
    out = []
    for structure, text in SHAPE_CLAIMS.items():
        f = fam(recs, structure)
        if not f:
            continue
        cells = {F: _objects(an.heights(rs, **an.SHAPES[structure]["profile"])) for F, rs in f.items()}
        fig, lo, hi = bootstrap(cells, lambda c, s=structure: shape_statistic(c, s, claims.PROFILE_ALIGN),
                                draws, seed)
        ks = sorted({len(v) for v in cells.values()})
        k = f"{ks[0]}" if len(ks) == 1 else f"{ks[0]}-{ks[-1]}"
        target, runs = an.SHAPES[structure]["paper"], sum(len(v) for v in f.values())
        out.append(_row(structure, text, f"median exponent over F, summed over k = {k}", fig[0], lo[0], hi[0],
                        target, runs))
        out.append(_row(structure, text, "mean R^2 over F", fig[1], lo[1], hi[1], SHAPE_R2, runs))
        for i, F in enumerate(cells):
            out.append(_row(structure, text, f"exponent at F={F:g}, summed over k = {len(cells[F])}",
                            fig[2 + i], lo[2 + i], hi[2 + i], target, len(cells[F])))
    return out


def trend_statistic(cells: dict, Fs, values, sign: int, close=None, exponent: bool = False) -> np.ndarray:
    """``[share of steps the paper's way, exponent in the key at each F (with exponent)...]``.

    Args:
        cells: {(F, value of the key): final values of the cell's runs}.
        Fs, values: the F and the key's values, in order; sign, close: as ``claims.steps_holding``.
    """
    holds = pairs = 0
    ps = []
    for F in Fs:
        means = [float(np.mean(cells[(F, v)])) for v in values]
        h, n = steps_holding(values, means, sign, close)
        holds, pairs = holds + h, pairs + n
        if exponent:
            ps.append(an.power_fit(values, means)["p"])
    return np.array([holds / pairs if pairs else math.nan] + ps)


def trend_intervals(recs: list[dict], draws: int = 1000, seed: int = 0) -> list[dict]:
    """The B and J trends' figures with intervals: the share of steps the paper's way, the exponent in B."""
    out = []
    for structure, key, values, F_values, field, sign, exponent, close, text in TRENDS:
        cells, Fs = {}, []
        for F in F_values:
            row = {}
            for v in values:
                kw = {"B": 3.0, "J": 5, key: v}
                rs = an.select(recs, structure=structure, F=F, **kw)
                if rs:
                    row[(F, v)] = np.array([r[field] for r in rs], float)
            if len(row) == len(values):
                cells.update(row)
                Fs.append(F)
        if not Fs:
            continue
        fig, lo, hi = bootstrap(cells, lambda c, a=(Fs, values, sign, close, exponent is not None):
                                trend_statistic(c, *a), draws, seed)
        runs = sum(len(v) for v in cells.values())
        out.append(_row(structure, text, "share of steps the paper's way", fig[0], lo[0], hi[0], 1.0, runs))
        if exponent is not None:
            for i, F in enumerate(Fs):
                out.append(_row(structure, text, f"exponent in {key} at F={F:g}", fig[1 + i], lo[1 + i], hi[1 + i],
                                exponent, sum(len(cells[(F, v)]) for v in values)))
    return out


def skinnier_intervals(recs: list[dict], draws: int = 1000, seed: int = 0) -> list[dict]:
    """The tower's "skinnier as F rises": the share of steps in F whose mean width falls, and each F's width."""
    f = claims.towers_with_spheres(recs)
    if len(f) < 2:
        return []
    cells = {F: np.array([an.width(r) for r in rs]) for F, rs in f.items()}
    Fs = list(cells)

    def stat(c):
        means = [float(np.mean(c[F])) for F in Fs]
        h, n = steps_holding(Fs, means, -1)
        return np.array([h / n] + means)

    fig, lo, hi = bootstrap(cells, stat, draws, seed)
    runs = sum(len(v) for v in cells.values())
    out = [_row("tower", SKINNIER_CLAIM, "share of steps in F the paper's way", fig[0], lo[0], hi[0], 1.0, runs)]
    out += [_row("tower", SKINNIER_CLAIM, f"mean rms width at F={F:g}", fig[1 + i], lo[1 + i], hi[1 + i], None,
                 len(cells[F])) for i, F in enumerate(Fs)]
    return out


def stall_intervals(recs: list[dict], draws: int = 1000, seed: int = 0) -> list[dict]:
    """The cantilever's median stall N at each F with intervals, against the paper's N or "still lengthening"."""
    f = fam(recs, "cantilever")
    if not f:
        return []
    cells = {F: np.array([an.stall_n(r["growth"]["value"]) for r in rs], float) for F, rs in f.items()}
    fig, lo, hi = bootstrap(cells, lambda c: np.array([np.median(v) for v in c.values()]), draws, seed)
    out = []
    for i, (F, rs) in enumerate(f.items()):
        budget = rs[0]["robots"]
        paper, text = ((STALL_PAPER[F], STALL_CLAIM) if F in STALL_PAPER else
                       ((0.8 * budget, float(budget)), KEEPS_CLAIM))
        out.append(_row("cantilever", text, f"median stall N at F={F:g} (of {budget} robots)", fig[i], lo[i], hi[i],
                        paper, len(rs), fmt="{:.0f}"))
    return out


def weibull_median(crossed_at, censored_at) -> float:
    """The median of the Weibull (loc 0) maximum-likelihood fit to right-censored counts; +inf if none crossed.

    The fit ``table1.weibull_fit`` makes, solved from the likelihood's own
    equation for the shape c (with y every count, crossed or censored, and
    x the crossed ones): sum(y^c ln y) / sum(y^c) - 1/c = mean(ln x), then
    scale^c = sum(y^c) / len(x). It agrees with scipy's fit to about 1e-6
    and takes a hundredth of its time, which a thousand resamples of 21
    cells need. Counts in robots.
    """
    x = np.asarray(crossed_at, float)
    if not len(x):
        return math.inf
    y = np.concatenate([x, np.asarray(censored_at, float)])
    if len(y) == len(x) and np.ptp(x) == 0:
        return float(x[0])
    ly = np.log(y)
    top, mean_lx = float(ly.max()), float(np.log(x).mean())

    def g(c):
        w = np.exp(c * (ly - top))  # y^c / max(y)^c: no overflow
        return float((w * ly).sum() / w.sum()) - 1.0 / c - mean_lx

    if g(1e3) <= 0:  # no finite root (the fit's shape runs away): scipy's answer
        return t1.weibull_fit(x, y[len(x):])["median"]
    from scipy.optimize import brentq

    c = brentq(g, 1e-3, 1e3, xtol=1e-12)  # g rises with c
    ln_scale = top + math.log(float(np.exp(c * (ly - top)).sum()) / len(x)) / c
    return math.exp(ln_scale) * math.log(2.0) ** (1.0 / c)


def table1_statistic(cells: dict) -> np.ndarray:
    """``[median, success rate]`` of each Table 1 cell, in order.

    Args:
        cells: {cell: array (runs, 3) of crossed (0 or 1), robots to cross (NaN if not), robots used}.
    """
    out = []
    for a in cells.values():
        crossed = a[:, 0] > 0
        out += [weibull_median(a[crossed, 1], a[~crossed, 2]), success_rate(a)]
    return np.array(out)


def table1_cells(recs: list[dict], paper_rows=None) -> tuple[dict, dict]:
    """({(F, B, J, gap): rows as ``table1_statistic`` takes them}, {the same key: ``table1.table``'s row})."""
    paper_rows = t1.read_paper() if paper_rows is None else paper_rows
    bridges = [r for r in recs if r.get("scenario") == "bridge"]
    cells, rows = {}, {}
    for row in t1.table(bridges, paper_rows):
        if not row["ours"]:
            continue
        p = row["paper"]
        rs = [r for r in an.select(bridges, F=p["F"], B=p["B"], J=p["J"], gap=p["gap"])
              if r["robots"] == row["budget"]]
        key = (p["F"], p["B"], p["J"], p["gap"])
        cells[key] = np.array([(1.0 if r.get("crossed") else 0.0,
                                r["robots_to_cross"] if r.get("crossed") else math.nan, r["n_robots"]) for r in rs])
        rows[key] = row
    return cells, rows


def table1_intervals(recs: list[dict], draws: int = 1000, seed: int = 0, paper_rows=None) -> list[dict]:
    """Each Table 1 cell run: its Weibull median and success rate with intervals, and the cell's verdict."""
    cells, rows = table1_cells(recs, paper_rows)
    if not cells:
        return []
    fig, lo, hi = bootstrap(cells, table1_statistic, draws, seed)
    out = []
    for i, (key, row) in enumerate(rows.items()):
        p, o = row["paper"], row["ours"]
        verdict = ("reproduces" if claims.cell_reproduces(row) else
                   "partly" if abs(o["success_rate"] - p["success_rate"]) <= 0.30 else "does not")
        text = f"Table 1, F={key[0]:g} B={key[1]:g} J={key[2]} gap {key[3]:g}"
        paper_med = math.inf if p["median"] is None else p["median"]
        out.append(_row("bridge", text, f"Weibull median (robots; cap {row['budget']})", fig[2 * i], lo[2 * i],
                        hi[2 * i], paper_med, o["runs"], verdict, "{:.1f}"))
        out.append(_row("bridge", text, "success rate (crossed with < 100 robots)", fig[2 * i + 1], lo[2 * i + 1],
                        hi[2 * i + 1], p["success_rate"], o["runs"], verdict, "{:.2f}"))
    return out


def table1_count_intervals(recs: list[dict], draws: int = 1000, seed: int = 0, paper_rows=None) -> list[dict]:
    """How many Table 1 cells reproduce (``claims.cell_reproduces``), with its interval over resampled bridges."""
    cells, rows = table1_cells(recs, paper_rows)
    if not cells:
        return []
    papers = [row["paper"] for row in rows.values()]

    def count(c):
        v = table1_statistic(c)
        return np.array([sum(claims.cell_reproduces({"paper": p, "ours": {
            "median": None if np.isinf(v[2 * i]) else v[2 * i], "success_rate": v[2 * i + 1]}})
            for i, p in enumerate(papers))], float)

    fig, lo, hi = bootstrap(cells, count, draws, seed)
    runs = sum(len(a) for a in cells.values())
    return [_row("bridge", TABLE1_CLAIM, f"cells reproducing (of {len(cells)} run)", fig[0], lo[0], hi[0],
                 None, runs, fmt="{:g}")]


def support_intervals(recs: list[dict], draws: int = 1000, seed: int = 0) -> list[dict]:
    """The cantilever's support structure: the median height stacked behind the edge at each F, with intervals.

    The paper says only that it grows; the scorecard's rule counts it grown from a median of 2 sphere radii.
    """
    f = fam(recs, "cantilever")
    if not f:
        return []
    cells = {F: np.array([an.support_height(r) for r in rs], float) for F, rs in f.items()}
    fig, lo, hi = bootstrap(cells, lambda c: np.array([np.median(v) for v in c.values()]), draws, seed)
    return [_row("cantilever", SUPPORT_CLAIM, f"median height stacked behind the edge at F={F:g}", fig[i], lo[i],
                 hi[i], (claims.SUPPORT_GROWN, math.inf), len(cells[F]), fmt="{:.1f}") for i, F in enumerate(cells)]


def success_rate(a: np.ndarray) -> float:
    """A Table 1 cell's success rate (rows as ``table1_statistic`` takes them)."""
    return float(np.mean((a[:, 0] > 0) & (a[:, 1] < t1.SUCCESS_BELOW)))


#: The bridge's trends as the scorecard names them: (better, worse) cells (F, B, J, gap) whose success
#: rates the paper orders, at the gaps 25 and 30 (higher F, lower B, lower J more reliable).
BRIDGE_TRENDS = {
    "higher F more reliable over wider gaps (SR at gaps 25, 30)":
        [((b, 3.0, 5, g), (a, 3.0, 5, g)) for g in (25.0, 30.0) for a, b in ((5.0, 10.0), (10.0, 25.0))],
    "lower B more reliable over wider gaps (SR at gaps 25, 30, F=10)":
        [((10.0, a, 5, g), (10.0, b, 5, g)) for g in (25.0, 30.0) for a, b in ((1.5, 3.0), (3.0, 6.0))],
    "lower J more reliable over wider gaps (SR at gaps 25, 30, F=10)":
        [((10.0, 3.0, a, g), (10.0, 3.0, b, g)) for g in (25.0, 30.0) for a, b in ((2, 5), (5, 10))]}


def bridge_trend_intervals(recs: list[dict], draws: int = 1000, seed: int = 0) -> list[dict]:
    """The bridge's trends: the share of steps whose success rates go the paper's way (ties count), with intervals.

    The resamples are Table 1's (the same cells, the same seed).
    """
    cells = table1_cells(recs)[0]
    out = []
    for text, steps in BRIDGE_TRENDS.items():
        steps = [(b, w) for b, w in steps if b in cells and w in cells]
        if not steps:
            continue
        fig, lo, hi = bootstrap(
            cells, lambda c, s=steps: float(np.mean([success_rate(c[b]) >= success_rate(c[w]) for b, w in s])),
            draws, seed)
        keys = {k for st in steps for k in st}
        out.append(_row("bridge", text, f"share of {len(steps)} steps the paper's way", fig, lo, hi, 1.0,
                        sum(len(cells[k]) for k in keys)))
    return out


def claim_intervals(recs: list[dict], draws: int = 1000, seed: int = 0) -> list[dict]:
    """Every claim's interval that ``intervals.law_intervals`` does not give, by structure."""
    return (shape_intervals(recs, draws, seed) + skinnier_intervals(recs, draws, seed)
            + trend_intervals(recs, draws, seed) + stall_intervals(recs, draws, seed)
            + support_intervals(recs, draws, seed) + table1_count_intervals(recs, draws, seed)
            + table1_intervals(recs, draws, seed) + bridge_trend_intervals(recs, draws, seed))
