"""Table 1 of the paper: robots needed to bridge a gap, from censored data.

A bridge run ends when a robot crosses or at its robot budget (200 in the
paper); runs that did not cross are right-censored at the budget. The median
and variance come from a two-parameter Weibull fit (location fixed at 0) to
the censored sample, ``scipy.stats.weibull_min.fit(CensoredData(...), floc=0)``;
the success rate is the share of runs that crossed with fewer than 100
robots. The paper's values are read from ``paper_table1.csv``, which ships in
this package (``PAPER_CSV``).

    python -m rb_bullet.experiments.table1 --records runs/sweeps/table1 [--scale S]
"""
from __future__ import annotations

import csv
import math
from importlib import resources
from pathlib import Path

import numpy as np

#: The paper's Table 1 (F, B, J, gap, median, variance, success_rate), a file of this package.
PAPER_CSV = Path(str(resources.files(__package__).joinpath("paper_table1.csv")))
SUCCESS_BELOW = 100


def weibull_fit(crossed_at, censored_at) -> dict | None:
    """Weibull (shape c, scale s, loc 0) fit to robots-to-cross with right-censoring.

    Args:
        crossed_at: robots used by the runs that crossed.
        censored_at: robots used by the runs that did not (their budget).

    Returns:
        {"shape", "scale", "median", "variance", "sd"} or None when nothing crossed
        (no fit: the paper's "-"). A sample of identical crossings and no
        censoring has no spread; its median is that value and its variance 0.
    """
    from scipy import stats
    from scipy.special import gamma

    x = np.asarray(crossed_at, float)
    cens = np.asarray(censored_at, float)
    if len(x) == 0:
        return None
    if len(cens) == 0 and np.ptp(x) == 0:
        return {"shape": math.inf, "scale": float(x[0]), "median": float(x[0]), "variance": 0.0, "sd": 0.0}
    data = stats.CensoredData(uncensored=x, right=cens)
    c, _, s = stats.weibull_min.fit(data, floc=0)
    median = s * math.log(2.0) ** (1.0 / c)
    var = s * s * (gamma(1 + 2 / c) - gamma(1 + 1 / c) ** 2)
    return {"shape": float(c), "scale": float(s), "median": float(median), "variance": float(var),
            "sd": float(math.sqrt(max(var, 0.0)))}


def cell_stats(records: list[dict]) -> dict:
    """Crossings, censoring, Weibull median/variance and success rate of one cell's bridge records."""
    crossed = [r["robots_to_cross"] for r in records if r.get("crossed")]
    censored = [r["n_robots"] for r in records if not r.get("crossed")]
    fit = weibull_fit(crossed, censored)
    n = len(records)
    success = sum(1 for r in records if r.get("crossed") and r["robots_to_cross"] < SUCCESS_BELOW)
    return {"runs": n, "crossed": len(crossed), "censored_at": sorted(set(censored)),
            "median": fit["median"] if fit else None, "variance": fit["variance"] if fit else None,
            "sd": fit["sd"] if fit else None, "success_rate": success / n if n else None,
            "raw_median": float(np.median(crossed)) if crossed else None}


def read_paper(path: str | Path = PAPER_CSV) -> list[dict]:
    """The paper's Table 1 rows: F, B, J, gap, median, variance (None for '-'), success_rate."""
    with open(path, newline="") as f:
        lines = [ln for ln in f if not ln.startswith("#")]
    rows = []
    for r in csv.DictReader(lines):
        rows.append({"F": float(r["F"]), "B": float(r["B"]), "J": int(r["J"]), "gap": float(r["gap"]),
                     "median": float(r["median"]) if r["median"] else None,
                     "variance": float(r["variance"]) if r["variance"] else None,
                     "success_rate": float(r["success_rate"])})
    return rows


def table(records: list[dict], paper: list[dict] | None = None, scale: float = 1.0) -> list[dict]:
    """Our cell beside the paper's for every Table 1 row: ours at F = scale x the paper's F."""
    from .analysis import ok, select

    paper = read_paper() if paper is None else paper
    recs = [r for r in ok(records) if r.get("scenario") == "bridge"]
    out = []
    for p in paper:
        mine = select(recs, F=p["F"] * scale, B=p["B"], J=p["J"], gap=p["gap"])
        budgets = sorted({r["robots"] for r in mine})
        if len(budgets) > 1:  # one cell must not mix budgets: keep the largest
            mine = [r for r in mine if r["robots"] == budgets[-1]]
        out.append({"paper": p, "ours": cell_stats(mine) if mine else None, "F_ours": p["F"] * scale,
                    "budget": budgets[-1] if budgets else None})
    return out


def _fmt(v, pct=False, digits=1) -> str:
    if v is None:
        return "-"
    return f"{100 * v:.0f}%" if pct else f"{v:.{digits}f}"


def markdown(rows: list[dict]) -> str:
    """Side by side: per row and gap, ours (runs, budget) and the paper's median / variance / SR."""
    gaps = sorted({r["paper"]["gap"] for r in rows})
    head = "| F | B | J | " + " | ".join(f"gap {g:g}: ours med / var / SR | paper" for g in gaps) + " |"
    sep = "|---|---|---|" + "---|---|" * len(gaps)
    lines = [head, sep]
    keys = []
    for r in rows:
        k = (r["paper"]["F"], r["paper"]["B"], r["paper"]["J"])
        if k not in keys:
            keys.append(k)
    for k in keys:
        cells_ = []
        for g in gaps:
            r = next((x for x in rows if (x["paper"]["F"], x["paper"]["B"], x["paper"]["J"]) == k
                      and x["paper"]["gap"] == g), None)
            p = r["paper"] if r else None
            o = r["ours"] if r else None
            beyond = o is not None and o["median"] is not None and o["median"] > r["budget"]
            mine = (f"{_fmt(o['median'])}{'*' if beyond else ''} / {_fmt(o['variance'])} / "
                    f"{_fmt(o['success_rate'], True)} "
                    f"({o['crossed']} of {o['runs']} crossed, cap {r['budget']})") if o else "not run"
            theirs = f"{_fmt(p['median'])} / {_fmt(p['variance'])} / {_fmt(p['success_rate'], True)}" if p else "-"
            cells_ += [mine, theirs]
        lines.append(f"| {k[0]:g} | {k[1]:g} | {k[2]} | " + " | ".join(cells_) + " |")
    lines += ["", "\\* median beyond the run's robot cap: the fit's extrapolation past the censoring point."]
    return "\n".join(lines)


def main(argv=None) -> int:
    """``python -m rb_bullet.experiments.table1``: Table 1, ours beside the paper's, as markdown."""
    from ..cli import Parser, die, pos_float
    from .sweep import collect

    ap = Parser(prog="python -m rb_bullet.experiments.table1", description="Table 1 from bridge sweep records.")
    ap.add_argument("--records", nargs="+", required=True, help="sweep folders")
    ap.add_argument("--scale", type=pos_float, default=1.0, help="our F = scale x the paper's F")
    ap.add_argument("--paper", default=str(PAPER_CSV), help="the paper's table (CSV)")
    args = ap.parse_args(argv)
    for d in args.records:
        if not Path(d).is_dir():
            die(f"--records {d}: not a folder")
    try:
        paper = read_paper(args.paper)
    except (OSError, KeyError, ValueError) as e:
        die(f"--paper {args.paper}: cannot read the table: {e}")
    print(markdown(table(collect(*args.records), paper, args.scale)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
