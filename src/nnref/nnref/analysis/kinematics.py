"""Tool position of the two-link planar arm from recorded joint angles."""

import numpy as np

from nnref.core.model import TwoLinkArm, TwoLinkParameters

LINK_LENGTHS = TwoLinkParameters().link_lengths


def tool_position(q, link_lengths=LINK_LENGTHS):
    """Return (x, y) arrays of the tool for joint angles q of shape (N, 2) [rad] -> [m].

    Uses the model's forward kinematics, ``TwoLinkArm.forward_kinematics``.
    """
    q = np.asarray(q, dtype=float).reshape(-1, 2)
    arm = TwoLinkArm(TwoLinkParameters(link_lengths=tuple(link_lengths)))
    xy = np.array([arm.forward_kinematics(row) for row in q]).reshape(-1, 2)
    return xy[:, 0], xy[:, 1]
