"""The reference sweep agrees with Pinocchio to 1e-10 (issue: kinematics core).

Pinocchio is the independent reference: its model is built from our nominal geometry by
test/pinocchio_reference.py (its own joint types and placements, not our code). Only the
reference sweep (``method="reference"``) is compared with Pinocchio; every other path (the
generated evaluator with numba and in plain Python, one state and batches) is compared with
the reference sweep, to 1e-12, in test_fast_path.py and test_fast_batch.py.
"""

from __future__ import annotations

import numpy as np
import pytest
from kinematics_cases import BUILTIN_ROBOTS, builtin, random_chain, random_states
from pinocchio_reference import (
    joint_frame_id,
    pinocchio_kinematics,
    pinocchio_model_from_robot,
)

from coop_kinematics.kinematics.reference import frame_kinematics
from coop_kinematics.kinematics.state import KINEMATIC_FIELDS

TOL = 1e-10


def assert_matches_pinocchio(robot, states, frame=None) -> None:
    model, tip_id = pinocchio_model_from_robot(robot)
    data = model.createData()
    index = robot.frame_index(frame)
    frame_id = (
        tip_id
        if index == robot.n_joints + 1
        else joint_frame_id(model, robot.joint_names[index - 1])
    )
    for q, qd, qdd in zip(*states, strict=True):
        ours = frame_kinematics(robot.model, q, qd, qdd, frame)
        ref = pinocchio_kinematics(model, frame_id, q, qd, qdd, data)
        for field in KINEMATIC_FIELDS:
            value = getattr(ours, field)
            # eigenpy hands a 6x1 Jacobian back as a (6,) array
            expected = np.reshape(ref[field], value.shape)
            np.testing.assert_allclose(
                value, expected, rtol=0, atol=TOL, err_msg=f"{robot} {field}"
            )


@pytest.mark.parametrize("name", BUILTIN_ROBOTS)
def test_builtin_robot_tip_matches_pinocchio(name: str) -> None:
    robot = builtin(name)
    rng = np.random.default_rng(7)
    assert_matches_pinocchio(robot, random_states(rng, robot.n_joints, 200))


@pytest.mark.parametrize("name", BUILTIN_ROBOTS)
def test_builtin_robot_joint_frames_match_pinocchio(name: str) -> None:
    robot = builtin(name)
    rng = np.random.default_rng(11)
    for frame in range(1, robot.n_joints + 1):
        assert_matches_pinocchio(robot, random_states(rng, robot.n_joints, 30), frame=frame)


@pytest.mark.parametrize("n_joints", range(1, 8))
def test_random_chain_matches_pinocchio(n_joints: int) -> None:
    rng = np.random.default_rng(100 + n_joints)
    for chain in range(6):
        robot = random_chain(rng, n_joints, name=f"random{n_joints}_{chain}")
        assert_matches_pinocchio(robot, random_states(rng, n_joints, 40))
        frame = int(rng.integers(1, n_joints + 1))
        assert_matches_pinocchio(robot, random_states(rng, n_joints, 10), frame=frame)
