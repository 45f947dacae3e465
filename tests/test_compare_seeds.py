"""Which entry of a reproduce page's ``imitation.json`` ``experiments/spacil/compare_seeds.py`` scores against:
the only one of a one-environment page, the GAIL files' family of a page with several, none when absent."""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "experiments" / "spacil"))
from compare_seeds import pick_reference

REACHER = {"env": "Reacher", "expert_return": -5.25}
HOPPER = {"env": "Hopper", "expert_return": 3367.8}


def test_a_one_environment_page_gives_its_entry_whatever_the_id():
    assert pick_reference([HOPPER], "HalfCheetah-v5") is HOPPER


def test_a_two_environment_page_gives_the_entry_of_the_files_family():
    assert pick_reference([REACHER, HOPPER], "Hopper-v5") is HOPPER
    assert pick_reference([REACHER, HOPPER], "Reacher-v5") is REACHER


def test_no_entry_for_the_family_or_no_list_is_none():
    assert pick_reference([REACHER, HOPPER], "Walker2d-v5") is None
    assert pick_reference([REACHER, HOPPER], None) is None
    assert pick_reference({"env": "Hopper"}, "Hopper-v5") is None
    assert pick_reference([], "Hopper-v5") is None
