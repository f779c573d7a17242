"""Figures from sweep records (never runs the simulation): PNGs into an output folder.

    python tools/figures.py --records runs/sweeps --out docs/figures

Per structure found (tower, chain, cantilever; B=3, J=5):
  growth_<structure>.png   metric and peak stress against n, mean +/- 1 sd, one curve per F (Figs. 5, 7, 9)
  final_vs_F_<structure>.png  final metric and peak stress against F, log-log, fitted power laws with R^2
  bj_<structure>.png       final metric and peak stress against B (J=5) and against J (B=3), mean +/- 1 sd,
                           one curve per F (where the B and J cells were swept)
and for the tower:
  tower_profile.png        spheres within 1 of a height, summed over final towers, against distance from the top
                           (at common heights, the scorecard's, and each tower from its own top)
and for the chain:
  chain_profile.png        the same from the chain's tip, below z = -3
and for Table 1's bridges (where two or more of its cells were run):
  table1_bridge.png        success rate (95% bootstrap interval over bridges) and Weibull median against the gap,
                           ours solid beside the paper's dashed; its F rows and its B and J rows at F = 10
Bad input: one line on stderr, exit status 2.
"""
from __future__ import annotations

import os
import re
from pathlib import Path

from ..cli import Parser, die
from . import analysis as an

os.environ.setdefault("MPLBACKEND", "Agg")  # before matplotlib is imported (in the figure functions)

#: The names (without ``.png``) of the figures drawn from a scorecard's records: ``make_figures``'s and the shape
#: against k (``experiments.shapes``). The scorecard links these only, not a folder's other figures.
RECORD_FIGURES = re.compile(r"(growth|final_vs_F|bj)_(tower|chain|cantilever)|(tower|chain)_profile|shape_vs_k"
                            r"|table1_bridge")

LABEL = {"height": "height (sphere radii)", "depth": "depth below the edge (sphere radii)",
         "reach": "reach beyond the edge (sphere radii)"}


def _plain_log(ax) -> None:
    """Log axes labelled with plain numbers (2, 5, 10, 20) rather than 2 x 10^0."""
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

    for axis in (ax.xaxis, ax.yaxis):
        axis.set_major_locator(LogLocator(base=10, subs=(1.0, 2.0, 5.0)))
        axis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
        axis.set_minor_formatter(NullFormatter())


def _family(records: list[dict], structure: str) -> dict[float, list[dict]]:
    """The F family of one structure at B=3, J=5 (the largest robot budget), by F."""
    recs = [r for r in records if r.get("structure") == structure and r["B"] == 3.0 and r["J"] == 5]
    if not recs:
        return {}
    budget = max(r["robots"] for r in recs)
    fam = {}
    for r in recs:
        if r["robots"] == budget:
            fam.setdefault(r["F"], []).append(r)
    return dict(sorted(fam.items()))


def growth_figure(fam: dict, structure: str, path: Path) -> None:
    """Growth curves: the metric and peak stress against robots added, mean and +-1 sd per F."""
    import matplotlib.pyplot as plt
    import numpy as np

    metric = next(iter(fam.values()))[0]["metric"]
    fig, axes = plt.subplots(1, 2, figsize=(10, 4), constrained_layout=True)
    for F, recs in fam.items():
        for ax, field in zip(axes, ("value", "peak_stress")):
            m, sd = an.mean_sd(an.growth(recs, field))
            n = np.arange(1, len(m) + 1)
            line, = ax.plot(n, m, label=f"F={F:g} ({len(recs)} runs)")
            ax.fill_between(n, m - sd, m + sd, color=line.get_color(), alpha=0.2, lw=0)
    axes[0].set_ylabel(LABEL.get(metric, metric))
    axes[1].set_ylabel("peak connection stress")
    for ax in axes:
        ax.set_xlabel("robots added, N")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle(f"{structure} growth, B=3, J=5: mean +/- 1 sd")
    fig.savefig(path, dpi=110)
    plt.close(fig)


def final_figure(fam: dict, structure: str, path: Path) -> None:
    """Final metric and peak stress against F, on log axes, with the fitted power laws."""
    import matplotlib.pyplot as plt
    import numpy as np

    metric = next(iter(fam.values()))[0]["metric"]
    F = np.array(list(fam))
    fig, axes = plt.subplots(1, 2, figsize=(10, 4), constrained_layout=True)
    for ax, field, ylabel in ((axes[0], "value", LABEL.get(metric, metric)), (axes[1], "peak_stress", "peak stress")):
        vals = [np.array([r[field] for r in fam[f]], float) for f in F]
        m = np.array([v.mean() for v in vals])
        sd = np.array([v.std(ddof=1) if len(v) > 1 else 0.0 for v in vals])
        ax.errorbar(F, m, yerr=sd, fmt="o", capsize=3, label="mean +/- 1 sd")
        fit = an.power_fit(F, m)
        if np.isfinite(fit["p"]):
            xs = np.geomspace(F.min(), F.max(), 50)
            ax.plot(xs, fit["a"] * xs ** fit["p"], "-", label=f"{fit['a']:.3g} F^{fit['p']:.2f}, R^2={fit['r2']:.3f}")
        ax.set_xscale("log")
        ax.set_yscale("log")
        _plain_log(ax)
        ax.set_xlabel("threshold force F")
        ax.set_ylabel(f"final {ylabel}")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=8)
    fig.suptitle(f"{structure}: final values against F (B=3, J=5), log-log least squares")
    fig.savefig(path, dpi=110)
    plt.close(fig)


def profile_figure(fam: dict, path: Path, structure: str = "tower") -> None:
    """The cross-section profile, summed at common heights (left, the scorecard's) and from each own extreme."""
    import matplotlib.pyplot as plt
    import numpy as np

    where, target = an.SHAPES[structure]["from"], an.SHAPES[structure]["paper"]
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5), constrained_layout=True, sharey=True)
    titles = {"common": f"summed at common heights, d from the {where} of all",
              "own": f"each {structure} from its own {where}"}
    for ax, align in zip(axes, an.PROFILE_ALIGNS):
        for F, recs in fam.items():
            d, count, d_fit = an.shape_profile(recs, structure, align)
            keep = d >= 1
            fit = an.profile_fit(d, count, d_fit)
            line, = ax.plot(d[keep], count[keep], "o", ms=3,
                            label=None if np.isfinite(fit["p"]) else f"F={F:g}: too short to fit (d<={d_fit:.0f})")
            if np.isfinite(fit["p"]):
                xs = np.linspace(1, d_fit, 30)
                ax.plot(xs, fit["a"] * xs ** fit["p"], "-", color=line.get_color(),
                        label=f"F={F:g}: d^{fit['p']:.2f}, R^2={fit['r2']:.3f} (d<={d_fit:.0f})")
        ax.set_xscale("log")
        ax.set_yscale("log")
        _plain_log(ax)
        ax.set_xlabel(f"distance from the {where}, d (sphere radii)")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7)
        ax.set_title(titles[align], fontsize=10)
    n = len(next(iter(fam.values())))
    axes[0].set_ylabel(f"spheres within 1 of the height, summed over {structure}s")
    fig.suptitle(f"{structure} cross-section profile, {n} runs per F (paper: ~ d^{target:g})")
    fig.savefig(path, dpi=110)
    plt.close(fig)


BJ_F = (2.5, 5.0)
BJ_VALUES = {"B": (1.5, 3.0, 6.0, 10.0), "J": (1, 2, 5, 1000)}


def _bj_cells(records: list[dict], structure: str) -> dict:
    """{(key, F): [(value of key, records), ...]} for the B (J=5) and J (B=3) cells at BJ_F."""
    out = {}
    for key, values in BJ_VALUES.items():
        for F in BJ_F:
            row = []
            for v in values:
                kw = {"B": 3.0, "J": 5}
                kw[key] = v
                rs = [r for r in records if r.get("structure") == structure and r["F"] == F
                      and r["B"] == kw["B"] and r["J"] == kw["J"]]
                if rs:
                    budget = max(r["robots"] for r in rs)
                    row.append((v, [r for r in rs if r["robots"] == budget]))
            if len(row) >= 2:
                out[(key, F)] = row
    return out


def bj_figure(cells: dict, structure: str, path: Path) -> None:
    """Final metric against B and against J, at the F of those cells."""
    import matplotlib.pyplot as plt

    fig = bj_axes(cells, structure)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def bj_axes(cells: dict, structure: str):
    """The figure of ``bj_figure``, not saved: axes [0, :] the final metric, [1, :] the stress; columns B, J."""
    import matplotlib.pyplot as plt
    import numpy as np
    from matplotlib.ticker import FuncFormatter, NullFormatter

    metric = next(iter(cells.values()))[0][1][0]["metric"]
    fig, axes = plt.subplots(2, 2, figsize=(10, 7), constrained_layout=True)
    for col, key in enumerate(("B", "J")):
        for (k, F), row in cells.items():
            if k != key:
                continue
            x = np.array([v for v, _ in row], float)
            for ax, field in zip(axes[:, col], ("value", "peak_stress")):
                vals = [np.array([r[field] for r in rs], float) for _, rs in row]
                m = np.array([v.mean() for v in vals])
                sd = np.array([v.std(ddof=1) if len(v) > 1 else 0.0 for v in vals])
                ax.errorbar(x, m, yerr=sd, fmt="o-", capsize=3,
                            label=f"F={F:g} ({sum(len(v) for v in vals)} runs)")
        for ax, ylabel in zip(axes[:, col], (f"final {LABEL.get(metric, metric)}", "final peak stress")):
            ax.set_xscale("log")
            ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
            ax.xaxis.set_minor_formatter(NullFormatter())
            ax.set_xticks(BJ_VALUES[key])
            ax.set_xlabel(f"{key} ({'J=5' if key == 'B' else 'B=3'})")
            ax.set_ylabel(ylabel)
            ax.grid(alpha=0.3)
            if ax.has_data():
                ax.legend(fontsize=8)
            else:  # the family was not swept: say so rather than leave an empty frame
                ax.set_yticks([])
                ax.text(0.5, 0.5, f"no {key} cells in these records", transform=ax.transAxes,
                        ha="center", va="center", color="0.4")
    fig.suptitle(f"{structure}: final values against B and J, mean +/- 1 sd")
    return fig


#: Table 1's rows as the figure groups them: (title, {label: (F, B, J)}).
TABLE1_PANELS = (("its F rows (B=3, J=5)", {"F=5": (5.0, 3.0, 5), "F=10": (10.0, 3.0, 5), "F=25": (25.0, 3.0, 5)}),
                 ("its B and J rows (F=10)", {"B=1.5": (10.0, 1.5, 5), "B=3, J=5": (10.0, 3.0, 5),
                                             "B=6": (10.0, 6.0, 5), "J=2": (10.0, 3.0, 2), "J=10": (10.0, 3.0, 10)}))


def table1_figure(records: list[dict], path: Path) -> bool:
    """Table 1 as two rows of panels: success rate and Weibull median against the gap, ours beside the paper's.

    Returns False (and draws nothing) where fewer than two of Table 1's cells were run.
    """
    import matplotlib.pyplot as plt

    fig = table1_axes(records)
    if fig is None:
        return False
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return True


def table1_axes(records: list[dict]):
    """The figure of ``table1_figure``, not saved (None where fewer than two of Table 1's cells were run).

    Axes [0, :] the success rate, [1, :] the Weibull median; column 0 Table 1's F rows, column 1 its B and J
    rows. In each, per row of the table: ours (an errorbar line), then the paper's (a dashed line).
    """
    import matplotlib.pyplot as plt

    from .claim_intervals import success_rate, table1_cells
    from .intervals import bootstrap

    runs, rows = table1_cells(an.ok(records))  # only the cells run, keyed (F, B, J, gap)
    if len(rows) < 2:
        return None
    gaps = sorted({k[3] for k in rows})
    fig, axes = plt.subplots(2, len(TABLE1_PANELS), figsize=(11, 7.5), constrained_layout=True, sharey="row")
    for col, (title, lines) in enumerate(TABLE1_PANELS):
        for label, (F, B, J) in lines.items():
            cells = [(g, rows[(F, B, J, g)]) for g in gaps if (F, B, J, g) in rows]
            if not cells:
                continue
            xs = [g for g, _ in cells]
            # each cell's success rate and its 95% interval over that cell's bridges alone
            sr = [bootstrap({0: runs[(F, B, J, g)]}, lambda c: success_rate(c[0])) for g, _ in cells]
            m = [100 * s[0] for s in sr]
            err = [[100 * (s[0] - s[1]) for s in sr], [100 * (s[2] - s[0]) for s in sr]]
            n = cells[0][1]["ours"]["runs"]
            bar = axes[0, col].errorbar(xs, m, yerr=err, fmt="o-", capsize=3, label=f"{label} ({n} bridges a gap)")
            color = bar[0].get_color()
            axes[0, col].plot(xs, [100 * t["paper"]["success_rate"] for _, t in cells], "s--", mfc="none",
                              color=color, alpha=0.8)
            med = [(g, t["ours"]["median"], t["budget"]) for g, t in cells if t["ours"]["median"] is not None]
            within = [(g, v) for g, v, cap in med if v <= cap]
            beyond = [(g, cap) for g, v, cap in med if v > cap]  # beyond the run's robot cap: a marker at the cap
            axes[1, col].plot([g for g, _ in within], [v for _, v in within], "o-", color=color, label=label)
            if beyond:
                axes[1, col].plot([g for g, _ in beyond], [cap for _, cap in beyond], "^", color=color, ms=9)
            pm = [(g, t["paper"]["median"]) for g, t in cells if t["paper"]["median"] is not None]
            axes[1, col].plot([g for g, _ in pm], [v for _, v in pm], "s--", mfc="none", color=color, alpha=0.8)
        axes[0, col].set_title(f"Table 1, {title}", fontsize=10)
        axes[0, col].set_ylim(-5, 105)
        axes[0, col].set_ylabel("success rate, % (crossed with < 100 robots)")
        axes[1, col].set_yscale("log")
        axes[1, col].set_ylim(3, 1.5 * max(t["budget"] for t in rows.values()))
        _plain_log(axes[1, col])
        axes[1, col].set_ylabel("Weibull median, robots (^: beyond the cap)")
        for ax in axes[:, col]:
            ax.set_xticks(gaps)
            ax.set_xlabel("gap (sphere radii, between the edges' axes)")
            ax.grid(alpha=0.3, which="both")
        axes[0, col].legend(fontsize=8, loc="lower left", title="ours solid, 95% interval; the paper's dashed",
                            title_fontsize=8)
    fig.suptitle("bridges: Table 1, ours (solid) beside the paper's (dashed, open squares)")
    return fig


def make_figures(records: list[dict], out: Path) -> list[Path]:
    """Write every figure the records allow; returns the paths written."""
    written = []
    recs = an.ok(records)
    for structure in ("tower", "chain", "cantilever"):
        fam = _family(recs, structure)
        if not fam:
            continue
        p = out / f"growth_{structure}.png"
        growth_figure(fam, structure, p)
        written.append(p)
        if len(fam) >= 2:
            p = out / f"final_vs_F_{structure}.png"
            final_figure(fam, structure, p)
            written.append(p)
        cells = _bj_cells(recs, structure)
        if cells:
            p = out / f"bj_{structure}.png"
            bj_figure(cells, structure, p)
            written.append(p)
        if structure in an.SHAPES:
            p = out / f"{structure}_profile.png"
            profile_figure(fam, p, structure)
            written.append(p)
    p = out / "table1_bridge.png"
    if table1_figure(recs, p):
        written.append(p)
    return written


def main(argv=None) -> int:
    """The figures command; its exit status."""
    ap = Parser(prog="tools/figures.py", description="Figures from sweep records (PNG).")
    ap.add_argument("--records", nargs="+", required=True, metavar="DIR",
                    help="sweep folders (searched for records/) or packed records (.jsonl.gz)")
    ap.add_argument("--out", required=True, metavar="DIR", help="folder for the PNGs (created if its parent exists)")
    args = ap.parse_args(argv)
    from .archive import check_records, load_checked

    out = Path(args.out)
    if out.exists() and not out.is_dir():
        die(f"--out {out} exists and is not a folder")
    if not out.resolve().parent.is_dir():
        die(f"--out {out}: parent folder {out.resolve().parent} does not exist")
    try:
        records = load_checked(args.records, one_reading=True)
        check_records(records)
    except ValueError as e:
        die(str(e))
    if not an.ok(records):
        die(f"no finished records under {', '.join(args.records)}")
    out.mkdir(exist_ok=True)
    try:
        written = make_figures(records, out)
    except (KeyError, TypeError) as e:
        die(f"a record lacks what the figures need: {e}")
    if not written:
        die("no tower, chain or cantilever records at B=3, J=5, nor two of Table 1's cells, to plot")
    for p in written:
        print(p)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
