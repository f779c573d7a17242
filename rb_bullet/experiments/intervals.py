"""Bootstrap intervals for the scorecard's laws: how far a fitted figure moves when the structures are resampled.

The paper's figures are statistics over 100 structures a cell; ours over as
many as the records hold. A claim's figure is recomputed on resamples of the
structures (with replacement, within each cell, the cells kept as they are),
and the 2.5th and 97.5th percentiles of the resampled figures are its 95%
interval. The paper's value inside the interval says the sample cannot tell
ours from it.

Covered here: the final laws in F (the exponent p of the cell means and
its R^2) and the laws after N = 25 (the median over F of the exponent of
the mean growth curve and of its R^2, or of the R^2 of its straight line in
N or log N), for the towers and chains, as ``experiments.claims`` states
them; the other claims' figures (shapes, trends, the cantilever's stall N,
Table 1) are ``experiments.claim_intervals``, on the same machinery
(``bootstrap``). Reads records only.
"""
from __future__ import annotations

import numpy as np

from . import analysis as an
from .claims import fam

#: (structure, field, what is fitted, the paper's value or None, the claim as the scorecard names it)
LAWS = (
    ("tower", "value", "final", 0.5, "final height ~ sqrt(F)"),
    ("tower", "value", "final_r2", 1.0, "final height ~ sqrt(F)"),
    ("tower", "peak_stress", "final", 1.0, "final peak stress ~ F"),
    ("tower", "peak_stress", "final_r2", 0.999, "final peak stress ~ F"),
    ("tower", "peak_stress", "linear", 0.870, "after N=25, stress ~ N"),
    ("tower", "value", "power", 0.5, "after N=25, height ~ sqrt(N)"),
    ("tower", "value", "power_r2", 0.983, "after N=25, height ~ sqrt(N)"),
    ("chain", "peak_stress", "final", 1.0, "final stress ~ F"),
    ("chain", "peak_stress", "final_r2", 0.998, "final stress ~ F"),
    ("chain", "value", "final", 0.75, "length ~ F^0.75"),
    ("chain", "value", "final_r2", 0.999, "length ~ F^0.75"),
    ("chain", "peak_stress", "log", 0.970, "after N=25, stress ~ log N"),
    ("chain", "value", "log", 0.901, "after N=25, length ~ log N"),
)

#: What each kind of law's figure is, as the intervals' table names it.
WHAT = {"final": "exponent in F", "final_r2": "R^2 of the law in F", "power": "median exponent in N",
        "power_r2": "median R^2 of the power law in N", "linear": "median R^2, line in N",
        "log": "median R^2, line in log N"}


def percentiles(figs: np.ndarray, q=(2.5, 97.5)) -> np.ndarray:
    """Percentiles of resampled figures (NaN left out); a figure may be +inf (a median no fit reaches).

    Linear interpolation between order statistics; between a finite figure
    and +inf the percentile is +inf. NaN when no figure is left.
    """
    figs = np.asarray(figs, float)
    figs = figs[~np.isnan(figs)]
    if not len(figs):
        return np.full(len(q), np.nan)
    with np.errstate(invalid="ignore"):
        out = np.percentile(figs, q)
    out[np.isnan(out)] = np.inf
    return out


def bootstrap(cells: dict, statistic, draws: int = 1000, seed: int = 0):
    """A statistic of ``cells`` and its 95% bootstrap interval over resamples within each cell.

    Each draw resamples every cell's rows (structures) with replacement,
    as many as it holds, the cells in ``cells``' order; the interval is the
    2.5th to 97.5th percentile of the statistic over the draws
    (``percentiles``). The same seed gives the same draws.

    Args:
        cells: {key: array}, one row (axis 0) per structure; object arrays hold records.
        statistic: function of a dict like ``cells`` to a number or a 1-d array of numbers.
        draws: resamples; seed: their generator's seed.

    Returns:
        ``(figure, lo, hi)``: numbers for a scalar statistic, arrays for a vector one.
    """
    rng = np.random.default_rng(seed)
    figs = np.array([statistic({k: v[rng.integers(0, len(v), len(v))] for k, v in cells.items()})
                     for _ in range(draws)], dtype=float)
    fig = statistic(cells)
    if figs.ndim == 1:
        lo, hi = percentiles(figs)
        return fig, float(lo), float(hi)
    lo, hi = np.array([percentiles(figs[:, j]) for j in range(figs.shape[1])]).T
    return np.asarray(fig, float), lo, hi


def _figure(cells: dict, kind: str, n0: int = 25) -> float:
    """The law's figure on ``cells`` ({F: final values (runs,)} or {F: growth (runs, n)})."""
    Fs = sorted(cells)
    if kind in ("final", "final_r2"):
        return an.power_fit(Fs, [float(np.mean(cells[F])) for F in Fs])["p" if kind == "final" else "r2"]
    per = []
    for F in Fs:
        m = np.nanmean(cells[F], axis=0)
        n = np.arange(1, len(m) + 1)
        keep = n >= n0
        if keep.sum() < 3:
            continue
        if kind in ("power", "power_r2"):
            per.append(an.power_fit(n[keep], m[keep])["p" if kind == "power" else "r2"])
        else:
            per.append(an.linear_fit(n[keep] if kind == "linear" else np.log(n[keep]), m[keep])["r2"])
    return float(np.median(per)) if per else float("nan")


def interval(cells: dict, kind: str, draws: int = 1000, seed: int = 0) -> tuple[float, float, float]:
    """The figure on ``cells`` and its 95% bootstrap interval: ``(figure, lo, hi)``.

    Args:
        cells: {F: array}, one row per structure: final values (runs,) for ``final``, growth
            curves (runs, n) for ``power``, ``linear`` and ``log``.
        kind: ``final`` (the exponent in F), ``power`` (the median exponent in N after N = 25),
            ``linear`` or ``log`` (the median R^2 of the straight line in N or log N).
        draws: resamples; seed: their generator's seed (the same seed, the same interval).
    """
    cells = {F: np.asarray(v, dtype=float) for F, v in cells.items()}
    fig, lo, hi = bootstrap(cells, lambda c: _figure(c, kind), draws, seed)
    return fig, lo, hi


def inside(paper, lo: float, hi: float) -> bool | None:
    """Whether the paper's value lies in [lo, hi]; a range (a, b) of the paper's: whether the two overlap.

    None when the paper gives no value. +inf (a median no fit reaches: the paper's '-') is inside when
    ``hi`` is +inf. The ends are widened by 1e-9 of the value, so that a figure equal to the paper's but
    for rounding (an interval of no width at it) holds it.
    """
    if paper is None or np.isnan(lo) or np.isnan(hi):
        return None
    a, b = paper if isinstance(paper, tuple) else (paper, paper)
    if np.isinf(a) or np.isinf(b):
        return bool(lo <= b and a <= hi)
    tol = 1e-9 * max(1.0, abs(a), abs(b))
    return bool(lo - tol <= b and a <= hi + tol)


def law_intervals(recs: list[dict], draws: int = 1000, seed: int = 0) -> list[dict]:
    """Each law of ``LAWS`` with records behind it: its figure, interval, and whether the paper's value is inside."""
    out = []
    for structure, field, kind, paper, name in LAWS:
        f = fam(recs, structure)
        if len(f) < 2:
            continue
        if kind in ("final", "final_r2"):
            cells = {F: [r[field] for r in rs] for F, rs in f.items()}
        else:
            cells = {F: an.growth(rs, field) for F, rs in f.items()}
        fig, lo, hi = interval(cells, kind, draws, seed)
        out.append({"structure": structure, "claim": name, "kind": kind, "what": WHAT[kind], "figure": fig,
                    "lo": lo, "hi": hi, "paper": paper, "inside": inside(paper, lo, hi),
                    "runs": sum(len(v) for v in f.values())})
    return out


def by_structure(rows: list[dict]) -> list[dict]:
    """``rows`` in the scorecard's order of structures (tower, chain, cantilever, bridge), each's order kept."""
    order = ("tower", "chain", "cantilever", "bridge")
    return sorted(rows, key=lambda r: order.index(r["structure"]) if r["structure"] in order else len(order))


def _num(v, fmt: str | None = None) -> str:
    """A figure as the table shows it: ``fmt``, or 3 decimals below 10 and 1 above; +inf: no fit (nothing crossed)."""
    if v is None or np.isnan(v):
        return "-"
    if np.isinf(v):
        return "no fit"
    return fmt.format(v) if fmt else f"{v:.3f}" if abs(v) < 10 else f"{v:.1f}"


def markdown(rows: list[dict], draws: int, verdicts: dict | None = None) -> list[str]:
    """The intervals as a section of the scorecard's page, each beside its claim's verdict by today's rule.

    Args:
        rows: ``law_intervals`` and ``claim_intervals.claim_intervals`` rows.
        draws: the resamples behind them.
        verdicts: {(structure, claim): verdict} of the scorecard; a row's own ``verdict`` comes first.
    """
    verdicts = verdicts or {}
    L = ["## Intervals", "",
         f"95% intervals by the bootstrap over structures ({draws} resamples within each cell; "
         "`experiments.intervals`): how far each claim's figure moves with the sample. *Inside*: the "
         "paper's value lies in the interval (a range of the paper's: the two overlap); *verdict*: the "
         "claim's by the rules above, on the figure itself. 'no fit': nothing crossed (a median beyond any "
         "cap; the paper's '-'). A resample repeats some structures and leaves others out, so a figure that "
         "turns on one structure (an exponent summed at common heights: the tallest tower) or on a mean "
         "curve's smoothness (an R^2) can sit at an end of its interval, or past it: the interval is the "
         "figure's spread, not centred on it.", "",
         "| structure | claim | figure | ours | 95% interval | the paper's | inside | verdict |",
         "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        p = r["paper"]
        paper = (f"at least {p[0]:g}" if isinstance(p, tuple) and np.isinf(p[1]) else
                 f"{p[0]:g} to {p[1]:g}" if isinstance(p, tuple) else "-" if p is None
                 else "no fit" if np.isinf(p) else f"{p:g}")
        ins = "-" if r["inside"] is None else ("yes" if r["inside"] else "no")
        verdict = r.get("verdict") or verdicts.get((r["structure"], r["claim"]), "-")
        fmt = r.get("fmt")
        L.append(f"| {r['structure']} | {r['claim']} | {r.get('what') or WHAT[r['kind']]} | {_num(r['figure'], fmt)} | "
                 f"{_num(r['lo'], fmt)} to {_num(r['hi'], fmt)} | {paper} | {ins} | {verdict} |")
    return L + [""]
