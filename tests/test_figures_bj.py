"""The B and J figure (experiments.figures.bj_axes): the swept family drawn, a family not swept said so."""
from __future__ import annotations

import pytest

pytest.importorskip("matplotlib")

from rb_bullet.experiments import figures  # noqa: E402


def _rec(F, B, J, seed, value):
    return {"structure": "chain", "metric": "depth", "F": F, "B": B, "J": J, "seed": seed, "robots": 100,
            "value": value, "peak_stress": 10.0 * value}


def test_only_b_cells_draw_the_b_column_and_say_the_j_cells_are_missing():
    import matplotlib.pyplot as plt

    recs = [_rec(F, B, 5, s, 20.0 / B + s) for F in figures.BJ_F for B in figures.BJ_VALUES["B"] for s in (0, 1)]
    fig = figures.bj_axes(figures._bj_cells(recs, "chain"), "chain")
    try:
        axes = fig.axes
        assert [ax.has_data() for ax in axes] == [True, False, True, False]
        for ax in (axes[1], axes[3]):
            assert [t.get_text() for t in ax.texts] == ["no J cells in these records"]
        # the B column: one line per F, at the mean of its cells (B = 1.5: 20/1.5 + 0.5)
        line = axes[0].lines[0]
        assert tuple(line.get_xdata()) == figures.BJ_VALUES["B"]
        assert line.get_ydata()[0] == pytest.approx(20.0 / 1.5 + 0.5)
        assert len(axes[0].texts) == 0
    finally:
        plt.close(fig)
