"""The hopper task: registry entry, foot-flat initial states and goals, schedule validation (numpy only
for the task; Pinocchio forward kinematics as the independent check of the closed-form stance)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from smoothpolicy.tasks import HOPPER_LEG, make_task
from smoothpolicy.trajopt import pinocchio_model
from smoothpolicy.trajopt.contact import frame_positions


def test_hopper_dimensions_schedule_and_actuation():
    task = make_task("hopper-hop")
    assert task.joint_names == ("rootx", "rootz", "rooty", "hip", "knee")
    assert (task.nq, task.nx, task.nu, task.obs_dim) == (5, 10, 2, 15)
    assert task.actuated_indices == (3, 4) and task.ee_frame == "torso"
    assert task.contact_frames == ("heel", "toe") and task.has_contacts
    assert [p for p, _ in task.contact_schedule] == ["stance", "flight", "stance"]
    assert sum(k for _, k in task.contact_schedule) == task.T == len(task.knot_phases)
    assert task.sim_substeps > 1
    assert not make_task("kuka3-reach").has_contacts and make_task("kuka3-reach").sim_substeps == 1


def test_initial_states_and_goals_are_foot_flat_on_the_ground_at_rest():
    task = make_task("hopper-hop")
    rng = np.random.default_rng(0)
    x0 = task.sample_initial_states(40, rng)
    goals = task.sample_goals(40, rng)
    for q in (x0[:, :5], goals):
        P = frame_positions(task, q)  # Pinocchio forward kinematics of the URDF
        np.testing.assert_allclose(P[:, :, 2], 0.0, atol=1e-12)  # heel and toe on the ground
        # foot flat: the shank's absolute pitch is the ankle pitch
        np.testing.assert_allclose(q[:, 2] + q[:, 3] + q[:, 4], HOPPER_LEG.ankle_pitch, atol=1e-12)
    assert np.all(x0[:, 5:] == 0)
    assert np.ptp(x0[:, 3]) > 0.1 and np.ptp(x0[:, 4]) > 0.1  # varied postures
    assert np.all((goals[:, 0] >= 0.1) & (goals[:, 0] <= 0.3))  # 0.1-0.3 m ahead
    # the closed form does not just zero the height: a pose with the foot off the ground is moved down
    model = pinocchio_model(task)
    assert model.nq == 5


def test_a_bent_pose_is_not_foot_flat_before_completion():
    q = np.array([[0.0, 1.5, 0.4, -0.8, 1.6]])
    task = make_task("hopper-hop")
    assert np.abs(frame_positions(task, q)[0, :, 2]).max() > 0.1
    np.testing.assert_allclose(frame_positions(task, HOPPER_LEG.standing(q))[0, :, 2], 0.0, atol=1e-12)


def test_bad_schedules_are_one_sentence_errors():
    task = make_task("hopper-hop")
    with pytest.raises(ValueError, match=r"contact_schedule covers 99 knots; expected T = 100\."):
        dataclasses.replace(task, contact_schedule=(("stance", 49), ("flight", 50)))
    with pytest.raises(ValueError, match=r"contact_schedule must hold \('stance' \| 'flight'"):
        dataclasses.replace(task, contact_schedule=(("hover", 100),))
    with pytest.raises(ValueError, match="sim_substeps must be >= 1"):
        dataclasses.replace(task, sim_substeps=0)
