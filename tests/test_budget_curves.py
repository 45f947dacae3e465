"""The budget read off a learning curve (``experiments/spacil/budget_curves.py``, issue 17 item 3) on hand-made
scores: the first step at 0.8, and the first step from which every later score stays at 0.8."""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "experiments" / "spacil"))
from budget_curves import first_crossing, stays_from

STEPS = [100, 200, 300, 400, 500]


def test_a_curve_that_crosses_falls_back_and_crosses_again():
    scores = [0.1, 0.85, 0.4, 0.8, 0.95]  # 0.8 itself counts as reached
    assert first_crossing(STEPS, scores) == 200
    assert stays_from(STEPS, scores) == 400


def test_a_curve_that_ends_below_the_target_has_not_stayed():
    scores = [0.1, 0.9, 0.9, 0.9, 0.79]
    assert first_crossing(STEPS, scores) == 200
    assert stays_from(STEPS, scores) is None


def test_a_curve_below_the_target_throughout_reaches_nothing_and_another_target_moves_both():
    scores = [0.1, 0.2, 0.5, 0.6, 0.7]
    assert first_crossing(STEPS, scores) is None and stays_from(STEPS, scores) is None
    assert first_crossing(STEPS, scores, 0.5) == 300 and stays_from(STEPS, scores, 0.5) == 300
