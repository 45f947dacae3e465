"""Fixtures shared by the algorithm tests (pytest runs with ``--import-mode=importlib``: a test module cannot
import a sibling, a conftest fixture reaches every test below this folder)."""

from __future__ import annotations

import pytest

from smoothpolicy.algorithms.trpo import TRPOConfig


@pytest.fixture(scope="session")
def tiny_trpo() -> TRPOConfig:
    """A TRPO run of seconds on InvertedPendulum-v5: 2 iterations of 400 steps over 2 environments, 16-16
    policy, 16 value network (one epoch), evaluated on 1 episode after every iteration. Frozen, so one
    instance serves every test; a test changes it with ``dataclasses.replace``."""
    return TRPOConfig(
        env_id="InvertedPendulum-v5",
        seed=3,
        iterations=2,
        batch_size=400,
        num_envs=2,
        policy_hidden=(16, 16),
        value_hidden=(16,),
        eval_every=1,
        eval_episodes=1,
        value_epochs=1,
    )
