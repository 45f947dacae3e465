"""Write ``imitation_presets.json``: every environment × preset of TRPO (``trpo_preset``) and GAIL/SPaCIL
(``gail_preset``) resolved to its config, each leaf field as ``[type name, JSON value]`` (so a tuple stays a
tuple and 1e-3 a float). Run once, from main at afa586b (the dict-merge presets), before the presets became
named frozen instances; the test (``test_imitation_presets.py``) holds the new code to it. Deliberate
changes since, edited by hand: the quick Hopper SPaCIL λ1 300 → 1000 (docs/TUNING.md, issue 12) → 3000
(issue 17's Hopper screening at 200 iterations); the quick HalfCheetah SPaCIL λ1, λ2 0.01, 0.001 → 300, 1 →
500, 1 (docs/TUNING.md, issue 17's HalfCheetah screenings) and its quick GAIL/SPaCIL iterations 100 → 200
(docs/TUNING.md, "HalfCheetah's quick budget"); the quick Walker2d SPaCIL λ1, λ2 0.001, 0.001 → 3000, 1
(docs/TUNING.md, "SPaCIL λ on Walker2d at the quick budget"); the TRPO field ``normalize_reward`` (default
``False``, so no row's behaviour changed) in every row, and ``zoo`` in the TRPO error sentence's list (issue
17: the expert-only ``zoo`` preset, not in this oracle's ``PRESETS``).

    PYTHONPATH=src python tests/algorithms/oracles/make_imitation_presets.py
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

# the five SPaCIL environments, their other versions, the test environments and a few outside the paper
ENVS = (
    "Reacher-v5", "Hopper-v5", "Walker2d-v5", "HalfCheetah-v5", "Ant-v5",
    "Reacher-v4", "Hopper-v4", "Walker2d-v4",
    "InvertedPendulum-v5", "InvertedDoublePendulum-v5", "Swimmer-v5", "Humanoid-v5", "Pendulum-v1",
)  # fmt: skip
PRESETS = ("quick", "paper")


def leaves(config, prefix: str = "") -> dict[str, list]:
    """``{dotted field: [type name, JSON value]}`` of a (nested) config dataclass."""
    out: dict[str, list] = {}
    for f in dataclasses.fields(config):
        value = getattr(config, f.name)
        if dataclasses.is_dataclass(value):
            out |= leaves(value, f"{prefix}{f.name}.")
        else:
            out[prefix + f.name] = [type(value).__name__, json.loads(json.dumps(value))]
    return out


def resolved() -> dict[str, dict]:
    from smoothpolicy.algorithms.gail import gail_preset
    from smoothpolicy.algorithms.trpo import trpo_preset
    from smoothpolicy.runio import UsageError

    out: dict[str, dict] = {}
    for preset in PRESETS:
        out[f"trpo/{preset}/default"] = leaves(trpo_preset(preset))
        out[f"trpo/{preset}/Hopper-v5/seed3"] = leaves(trpo_preset(preset, "Hopper-v5", seed=3))
        for env in ENVS:
            out[f"trpo/{preset}/{env}"] = leaves(trpo_preset(preset, env))
            for smooth in (False, True):
                algo = "spacil" if smooth else "gail"
                out[f"{algo}/{preset}/{env}"] = leaves(gail_preset(preset, env, smooth=smooth))
            out[f"spacil/{preset}/{env}/seed3-demos"] = leaves(
                gail_preset(preset, env, smooth=True, demos="d.npz", seed=3)
            )
    for name in ("medium", "Quick", ""):
        for key, make in (
            (f"trpo/{name}/error", lambda n=name: trpo_preset(n, "Hopper-v5")),
            (f"gail/{name}/error", lambda n=name: gail_preset(n, "Hopper-v5", smooth=False)),
        ):
            try:
                make()
            except UsageError as exc:
                out[key] = {"error": str(exc)}
    return out


if __name__ == "__main__":
    path = Path(__file__).with_name("imitation_presets.json")
    path.write_text(json.dumps(resolved(), indent=1, sort_keys=True) + "\n")
    print(f"{path}: {len(resolved())} entries")
