"""Names and frames of the hand model (models/hand.sdf).

The palm frame P: origin at the palm's centre, x from the wrist toward the finger roots, y from
the thumb side toward the little finger, z out of the grasping face. With the wrist at yaw ψ
and the palm carriage at (x, y, z), X_WP = [Rz(ψ) Rx(π), (x, y, z)]: the palm faces down.
"""

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix

from grasp.model_generator import PALM_SIZE_M

DIGITS = ("thumb", "index", "middle", "ring", "little")
FINGERS = DIGITS[1:]
PALM_JOINTS = ("palm_x", "palm_y", "palm_z", "wrist_yaw")
# A digit's base is a universal joint (abd, flex1); flex2 and flex3 are hinges.
DIGIT_JOINT_SUFFIXES = ("abd", "flex1", "flex2", "flex3")
DIGIT_JOINTS = tuple(f"{d}_{s}" for d in DIGITS for s in DIGIT_JOINT_SUFFIXES)
# One actuator per joint, in the order of the SDF (and of the plant's actuation vector).
HAND_JOINTS = PALM_JOINTS + DIGIT_JOINTS
FINGER_SEGMENTS = tuple(f"{d}_{k}" for d in DIGITS for k in (1, 2, 3))
HAND_BODIES = ("palm",) + FINGER_SEGMENTS

PALM_HALF_THICKNESS_M = PALM_SIZE_M[2] / 2
PALM_HALF_SIDE_M = PALM_SIZE_M[0] / 2  # the palm's face is square
# The grasp centre lies 3 cm out of the palm's face; where along the face is
# `controller.grasp_centre_m` (x, y in P). With the centre 1.5 cm out (the first choice) the
# fingertips met a box's far face and swept it toward the wrist, out of reach of the thumb.
# The approach puts the object under it; the reward's Rp measures the distance to it.
GRASP_CENTRE_DEPTH_M = PALM_HALF_THICKNESS_M + 0.03


def grasp_centre(xy_m) -> np.ndarray:
    """p_PG: the grasp centre in the palm frame, from its place along the face (x, y)."""
    return np.array([xy_m[0], xy_m[1], GRASP_CENTRE_DEPTH_M])


# How far out of the palm's centre the thumb's and the index's tips meet in the pinch posture:
# the height of the pinch point (`controller.pinch_point_m` gives x and y; the approach aligns
# only those).
PINCH_DEPTH_M = PALM_HALF_THICKNESS_M + 0.053

_R_CP = RotationMatrix.MakeXRotation(np.pi)  # carriage (world-aligned) to palm


def palm_pose(palm_q) -> RigidTransform:
    """X_WP from the palm joints' positions (palm_x, palm_y, palm_z, wrist_yaw)."""
    x, y, z, yaw = palm_q[:4]
    return RigidTransform(RotationMatrix.MakeZRotation(yaw) @ _R_CP, [x, y, z])

