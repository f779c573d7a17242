"""The shape-versus-k figure's axis labels (experiments.shapes.tick_ks): nearby k do not print over each other."""
from __future__ import annotations

from rb_bullet.experiments.shapes import KS, tick_ks


def test_the_k_of_the_design_are_all_labelled():
    assert tick_ks(KS) == list(KS)  # 1, 3, 5, ..., 100: each at least 1.25 times the one before


def test_cells_of_29_and_30_runs_label_30_only():
    assert tick_ks({1, 3, 5, 10, 20, 29, 30}) == [1, 3, 5, 10, 20, 30]
    assert tick_ks({1, 2, 3}) == [1, 2, 3]  # 2 x, then 1.5 x: apart enough
    assert tick_ks({5, 10, 11, 12}) == [5, 12]  # 11 and 12 within 1.25 x of 10: the cluster's largest
