"""Table 1's figure (experiments.figures.table1_axes): ours beside the paper's, drawn from bridge records only."""
from __future__ import annotations

import pytest

pytest.importorskip("matplotlib")

from rb_bullet.experiments import figures  # noqa: E402
from rb_bullet.experiments.table1 import read_paper  # noqa: E402


def _bridge(F, gap, seed, crossed_at):
    """A bridge record of 100 robots at B=3, J=5 that crossed with ``crossed_at`` robots (None: it did not)."""
    return {"scenario": "bridge", "structure": "bridge", "F": F, "B": 3.0, "J": 5, "gap": gap, "seed": seed,
            "robots": 100, "n_robots": crossed_at or 100, "crossed": crossed_at is not None,
            "robots_to_cross": crossed_at, "value": 20.0, "peak_stress": 100.0}


def test_the_f_rows_show_our_success_rate_and_the_papers():
    import matplotlib.pyplot as plt

    # F = 10: every bridge of gap 20 crosses (with 6 to 9 robots), 6 of 10 of gap 25 (with 20 to 25), none of gap 30
    recs = [_bridge(10.0, 20.0, s, 6 + s % 4) for s in range(10)]
    recs += [_bridge(10.0, 25.0, s, 20 + s if s < 6 else None) for s in range(10)]
    recs += [_bridge(10.0, 30.0, s, None) for s in range(10)]
    fig = figures.table1_axes(recs)
    try:
        sr = fig.axes[0]
        ours, paper = sr.lines[0], sr.lines[-1]
        assert tuple(ours.get_xdata()) == (20.0, 25.0, 30.0)
        assert tuple(ours.get_ydata()) == pytest.approx((100.0, 60.0, 0.0))
        table = {(p["F"], p["B"], p["J"], p["gap"]): p for p in read_paper()}
        assert tuple(paper.get_ydata()) == pytest.approx(
            tuple(100 * table[(10.0, 3.0, 5, g)]["success_rate"] for g in (20.0, 25.0, 30.0)))
        # the right-hand panels draw the B and J rows at F = 10: the F = 10, B = 3, J = 5 row is one of them
        assert fig.axes[1].has_data()
        assert "F=10 (10 bridges a gap)" in [t.get_text() for t in sr.get_legend().get_texts()]
        # the median panel: nothing crossed at gap 30, so ours has the two gaps that crossed
        med = fig.axes[2].lines[0]
        assert tuple(med.get_xdata()) == (20.0, 25.0)
        assert 5 < med.get_ydata()[0] < 10 and 20 < med.get_ydata()[1] < 100
        # three of ten crossing with 90 robots: a median beyond the cap, drawn as a marker at the cap
    finally:
        plt.close(fig)
    recs[10:20] = [_bridge(10.0, 25.0, s, 90 if s < 3 else None) for s in range(10)]
    fig = figures.table1_axes(recs)
    try:
        marks = [ln for ln in fig.axes[2].lines if ln.get_marker() == "^"]
        assert len(marks) == 1 and tuple(marks[0].get_xdata()) == (25.0,) and tuple(marks[0].get_ydata()) == (100,)
    finally:
        plt.close(fig)


def test_one_cell_is_not_a_figure(tmp_path):
    recs = [_bridge(10.0, 20.0, s, 7) for s in range(5)]
    assert figures.table1_axes(recs) is None
    assert figures.table1_figure(recs, tmp_path / "t.png") is False and not (tmp_path / "t.png").exists()
    assert figures.table1_figure(recs + [_bridge(10.0, 25.0, 0, 20)], tmp_path / "t.png")
    assert (tmp_path / "t.png").stat().st_size > 10_000
    assert figures.RECORD_FIGURES.fullmatch("table1_bridge")
