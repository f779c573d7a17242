"""The scorecard's rule for direction claims (claims.steps_holding, claims.steps_verdict)."""
from __future__ import annotations

import pytest

from rb_bullet.experiments import claims


@pytest.mark.parametrize("holds,pairs,verdict", [
    (4, 4, "reproduces"), (3, 4, "partly"), (2, 4, "partly"), (1, 4, "does not"), (0, 4, "does not"),
    (1, 1, "reproduces"), (0, 1, "does not"), (1, 3, "does not"), (2, 3, "partly")])
def test_all_steps_reproduce_half_or_more_is_partly_fewer_does_not(holds, pairs, verdict):
    assert claims.steps_verdict(holds, pairs) == verdict


def test_steps_count_the_paper_direction_and_a_close_pair_within_ten_percent():
    assert claims.steps_holding([1, 2, 5], [10.0, 8.0, 9.0], -1) == (1, 2)
    assert claims.steps_holding([1, 2, 5], [10.0, 8.0, 9.0], +1) == (1, 2)
    # a tie is not a step the paper's way, unless it is the close pair
    assert claims.steps_holding([5, 1000], [3.0, 3.0], -1) == (0, 1)
    assert claims.steps_holding([5, 1000], [3.0, 3.2], -1, close=(5, 1000)) == (1, 1)
    assert claims.steps_holding([5, 1000], [3.0, 3.4], -1, close=(5, 1000)) == (0, 1)
