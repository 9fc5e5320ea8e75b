"""Task-space input for the planner: poses checked and solved by the robot's IK, and the
motion between waypoints checked against its joint limits."""

from __future__ import annotations

import numpy as np

from .._checks import as_float_array
from ..errors import InvalidInputError
from ..robots import robot as get_robot

__all__ = ["as_pose", "as_poses", "joints_for_poses", "no_branch"]


def as_pose(value, name: str) -> np.ndarray:
    """One pose, a flat list of coordinates (mm, and ° for a SCARA's rotation)."""
    arr = as_float_array(value, name, unit="mm")
    if arr.ndim != 1:
        raise InvalidInputError(f"{name} must be one pose (a flat list of coordinates), got shape {arr.shape}.")
    return arr


def as_poses(value, name: str) -> np.ndarray:
    """Several poses, shape (points, coordinates), at least two."""
    arr = as_float_array(value, name, unit="mm")
    if arr.ndim != 2 or arr.shape[0] < 2:
        raise InvalidInputError(
            f"{name} must have shape (points, coordinates) with at least two poses, got shape {arr.shape}."
        )
    return arr


def no_branch(branch) -> None:
    """``branch`` picks an IK solution, so without a robot it must be left out."""
    if branch is not None:
        raise InvalidInputError("branch chooses an IK solution, so it needs robot=...: give the robot, or drop branch.")


def joints_for_poses(poses: np.ndarray, robot, branch) -> tuple[object, np.ndarray]:
    """The robot and the joint angles of each pose, each point's solution the one nearest the
    previous point's (so a turning joint never goes the long way round)."""
    r = get_robot(robot)
    q = np.empty((poses.shape[0], r.joints))
    prev = None
    for i, pose in enumerate(r.as_poses(poses, "poses")):
        q[i] = r.ik(pose, branch=branch, near=prev)
        prev = q[i]
    return r, q
