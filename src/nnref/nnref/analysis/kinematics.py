"""Tool position of the two-link planar arm from joint angles (no dependency on nnref.core).

x = l1 cos q1 + l2 cos(q1 + q2), y = l1 sin q1 + l2 sin(q1 + q2); the same formula as
nnref.core.model.TwoLinkArm.forward_kinematics, kept here so analysis stands alone.
"""

import numpy as np

LINK_LENGTHS = (0.4, 0.4)


def tool_position(q, link_lengths=LINK_LENGTHS):
    """Return (x, y) arrays of the tool for joint angles q of shape (N, 2) [rad] -> [m]."""
    q = np.asarray(q, dtype=float).reshape(-1, 2)
    l1, l2 = link_lengths
    q12 = q[:, 0] + q[:, 1]
    x = l1 * np.cos(q[:, 0]) + l2 * np.cos(q12)
    y = l1 * np.sin(q[:, 0]) + l2 * np.sin(q12)
    return x, y
