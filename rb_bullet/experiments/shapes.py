r"""Regenerate ``docs/shapes.md``: how the measured shape exponent depends on how structures are summed.

    python tools/shapes.py --records docs/records/results-matrix.jsonl.gz docs/records/shapes-s10-29.jsonl.gz \
        --out docs/shapes.md --figure docs/figures/shape_vs_k.png

The paper's shape claims (towers ~ d^2 from the top, chains ~ d^1.75 from
the tip) sum "the number of spheres within distance 1 of a given height
across all final towers" (100 per cell). Summed at common heights
(``analysis.profile(align="common")``, the scorecard's default) the taller
structures' tops thin the profile's top, so the exponent depends on how many
structures are summed; measured from each structure's own extreme
(``align="own"``) it does not. For each F (B=3, J=5) this tool draws k of a
cell's runs at random (``--draws`` times, a fixed seed) and fits both
profiles, for k = 1, 3, 5, 10, ... up to the runs there are, and writes the
medians with their 10-90% spread, and a figure. Never runs the
simulation. Bad input: one line, exit status 2.
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

from ..cli import FIGURE_SUFFIXES, Parser, check_new_file, die, nonneg_int
from . import analysis as an
from .sweep import PAPER_F

KS = (1, 3, 5, 10, 20, 30, 50, 100)
#: Random draws of k structures per k, and their seed: the command's defaults (and ``rb-bullet results --draw``'s).
DRAWS, SEED = 40, 0


def exponent(rs: list[dict], structure: str, align: str) -> float:
    """The profile exponent of ``rs``' final structures summed (``align`` as ``analysis.shape_profile``)."""
    return an.profile_fit(*an.shape_profile(rs, structure, align))["p"]


def draws(rs: list[dict], structure: str, align: str, k: int, n: int, rng) -> np.ndarray:
    """Exponents of ``n`` random draws of ``k`` runs (every run once when k is all of them)."""
    if k >= len(rs):
        return np.array([exponent(rs, structure, align)])
    return np.array([exponent([rs[i] for i in rng.choice(len(rs), k, replace=False)], structure, align)
                     for _ in range(n)])


def table(records: list[dict], n_draws: int, seed: int) -> dict:
    """{structure: {F: {"runs": n, align: [(k, median, p10, p90), ...]}}}."""
    out = {}
    for structure in an.SHAPES:
        rng = np.random.default_rng(seed)
        cells = {}
        for F in PAPER_F:
            rs = an.select(records, structure=structure, F=F, B=3.0, J=5)
            if not rs:
                continue
            row = {"runs": len(rs)}
            for align in an.PROFILE_ALIGNS:
                pts = []
                for k in [k for k in KS if k < len(rs)] + [len(rs)]:
                    p = draws(rs, structure, align, k, n_draws, rng)
                    p = p[np.isfinite(p)]
                    if len(p):
                        pts.append((k, float(np.median(p)), float(np.percentile(p, 10)),
                                    float(np.percentile(p, 90))))
                row[align] = pts
            cells[F] = row
        if cells:
            out[structure] = cells
    return out


def tick_ks(ks, ratio: float = 1.25) -> list[int]:
    """The k to label on the log axis: each at least ``ratio`` times the one before, the largest always.

    Cells of unequal size end at nearby k (29 and 30 runs), whose labels
    would print over each other; of two such, the larger is kept.
    """
    out = []
    for k in sorted(ks):
        if out and k < ratio * out[-1]:
            out[-1] = k  # still at least ratio x the one before it, which out[-1] was
        else:
            out.append(k)
    return out


def figure(tab: dict, path: Path) -> None:
    """The exponent against the number of structures summed, per F."""
    import matplotlib
    import matplotlib.ticker
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(tab), figsize=(5.5 * len(tab), 5.4), constrained_layout=True, squeeze=False)
    color = {F: f"C{i}" for i, F in enumerate(PAPER_F)}
    for ax, (structure, cells) in zip(axes[0], tab.items()):
        target = an.SHAPES[structure]["paper"]
        for F, row in cells.items():
            if not row["common"]:
                continue
            k, m, lo, hi = (np.array(v) for v in zip(*row["common"]))
            ax.plot(k, m, "o-", ms=4, color=color[F], label=f"F={F:g}, common heights")
            ax.fill_between(k, lo, hi, color=color[F], alpha=0.15, lw=0)
            if row["own"]:
                k2, m2 = (np.array(v) for v in zip(*[(a, b) for a, b, _, _ in row["own"]]))
                ax.plot(k2, m2, "x--", ms=4, color=color[F], alpha=0.7,
                        label=f"F={F:g}, own {an.SHAPES[structure]['from']}")
        ax.axhline(target, color="k", lw=1, ls=":", label=f"paper: d^{target:g} (100 runs)")
        ax.set_xscale("log")
        ks = tick_ks({k for row in cells.values() for k, *_ in row["common"]})
        ax.set_xticks(ks, [str(k) for k in ks])
        ax.xaxis.set_minor_locator(matplotlib.ticker.NullLocator())
        ax.set_xlabel("structures summed, k")
        ax.set_ylabel("profile exponent")
        ax.set_title(f"{structure}: exponent against the number of {structure}s summed", fontsize=10)
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7, ncol=3, loc="upper center", bbox_to_anchor=(0.5, -0.14))
    fig.savefig(path, dpi=110)
    plt.close(fig)


def render(tab: dict, n_draws: int, command: str, figure_rel: str | None) -> str:
    """The page of the exponents against k (markdown)."""
    L = ["# Shapes: the profile exponent and the number of structures summed", "",
         f"Generated on {time.strftime('%Y-%m-%d')} by `{command}`. Never edit by hand.", "",
         "The paper: towers' spheres near a height ~ (distance from the top)^2, chains' ~ (distance from the "
         "tip)^1.75 (mean R^2 0.992), from \"the number of spheres within distance 1 of a given height across "
         "all final towers\", 100 per cell. Below, for each F (B=3, J=5), k of the cell's runs drawn at random "
         f"({n_draws} draws; all of them once at the largest k) and both profiles fitted "
         "(`rb_bullet.experiments.analysis.profile`): **common**, every structure at the same heights, d from "
         "the highest top (the lowest tip) of the k, fitted from d = 1 to the base (the scorecard's); **own**, "
         "each structure from its own extreme, fitted where every one contributes. Median exponent, "
         "10-90% of the draws in brackets.", ""]
    for structure, cells in tab.items():
        target = an.SHAPES[structure]["paper"]
        ks = sorted({k for row in cells.values() for a in an.PROFILE_ALIGNS for k, *_ in row[a]})
        L += [f"## {structure} (paper: d^{target:g})", "",
              "| F | runs | profile | " + " | ".join(f"k={k}" for k in ks) + " |",
              "|---|---|---|" + "---|" * len(ks)]
        for F, row in cells.items():
            for align in an.PROFILE_ALIGNS:
                got = {k: (m, lo, hi) for k, m, lo, hi in row[align]}
                cellv = [(f"{got[k][0]:.2f}" + (f" [{got[k][1]:.2f}, {got[k][2]:.2f}]" if got[k][1] != got[k][2]
                                                else "")) if k in got else "-" for k in ks]
                L.append(f"| {F:g} | {row['runs']} | {align} | " + " | ".join(cellv) + " |")
        L.append("")
    if figure_rel:
        L += [f"![exponent against structures summed]({figure_rel})", ""]
    return "\n".join(L) + "\n"


def main(argv=None) -> int:
    """The shapes command; its exit status."""
    ap = Parser(prog="tools/shapes.py", description="The profile exponent against the number of structures summed.")
    ap.add_argument("--records", nargs="+", required=True, metavar="PATH",
                    help="sweep folders or packed records (.jsonl.gz) of one reading")
    ap.add_argument("--out", default="docs/shapes.md", help="the Markdown file to write")
    ap.add_argument("--figure", metavar="PNG", help="also draw the exponents against k here")
    ap.add_argument("--draws", type=int, default=DRAWS, help=f"random draws per k (default {DRAWS})")
    ap.add_argument("--seed", type=nonneg_int, default=SEED, help=f"the draws' seed (default {SEED})")
    args = ap.parse_args(argv)
    from ..core.atomic import atomic_write
    from .archive import check_records, load_checked

    out = Path(args.out)
    fig = Path(args.figure) if args.figure else None
    try:
        if args.draws < 1:
            raise ValueError(f"--draws {args.draws}: give at least 1")
        check_new_file(args.out, "--out")
        check_new_file(args.figure, "--figure", FIGURE_SUFFIXES)
        records = load_checked(args.records, one_reading=True)
        check_records(records)
        records = an.ok(records)
    except (OSError, ValueError) as e:
        die(" ".join(str(e).split()))
    tab = table(records, args.draws, args.seed)
    if not tab:
        die(f"no tower or chain records at B=3, J=5 under {', '.join(args.records)}")
    command = "python tools/shapes.py " + " ".join(sys.argv[1:] if argv is None else argv)
    rel = None
    try:
        if fig is not None:
            figure(tab, fig)
            rel = str(fig.resolve().relative_to(out.resolve().parent)) \
                if fig.resolve().is_relative_to(out.resolve().parent) else str(fig)
        atomic_write(out, render(tab, args.draws, command, rel))
    except OSError as e:
        die(f"--out {out} or --figure {fig}: cannot write: {e.strerror or e}")
    print(f"wrote {out}" + (f" and {fig}" if fig else ""))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
