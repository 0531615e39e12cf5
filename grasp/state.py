"""The paper's 29-D state and three more variables, in the palm frame P (see grasp/hand.py).

Order (STATE_NAMES): the object's centre of mass p_PO (3, m) and its velocity relative to the
palm, expressed in P (3, m/s); the object's orientation as roll-pitch-yaw angles (3, rad) in the
palm's heading frame H = Rz(wrist yaw), which is P turned face up: an object standing upright
reads roll = pitch = 0 whatever the wrist does, and yaw_HO is its turn relative to the hand.
The orientation is read in a frame S fixed in the object (`reading_frame`): its model frame as
it lies at rest (upright, whatever the pose of its link), and for an elongated object (its
footprint at least `scene.elongated_ratio` times as long as it is wide) that frame turned about
its z so that its y axis lies along the footprint's long axis (`shape_turn`): yaw_HO = 0 lays
it across the fingers whichever way its author drew its axes (the shipped banana's frame is
that one already, and the shipped objects' links carry no pose of their own); with
`scene.elongated_half_turn`, such an object whose footprint is the same turned a half turn
about its centre of mass has its turn read modulo a half turn (yaw_HO within ±π/2): it has no
head or tail (`reads_modulo_half_turn`); with `scene.symmetric_half_turn`, so has any object
whose footprint is the same turned a half turn (the square box, a can, a ball); with
`scene.symmetric_quarter_turn` too, one the same turned a quarter turn (the square box, a can,
a ball) reads modulo a quarter turn (yaw_HO within ±π/4; `reads_modulo_quarter_turn`).
(Angles taken in P itself would sit at roll = ±π, where a hair of tilt flips the sign and puts
two nearly equal states 2π apart for the nearest-neighbour Q-function.)
the three flexion angles q_<digit>_<1..3> of each digit, thumb first (15, rad); the abduction
angle f_<digit> of each digit (5, rad). Then three variables the paper does not have, from
the bounding boxes of the object's collision geometry at its pose: gap_PO_z (m), how far the
object's nearest point lies from the palm along the palm's normal (P's z, pointing out of the
palm face), the palm's height above the object's top when it is above it; and e_PO_x, e_PO_y
(m), how far the object reaches from its centre of mass along P's x (toward the fingertips)
and y (across the fingers). p_PO_z alone cannot tell "the palm has landed on the top" on
objects of different heights (a rule written for the 10 cm box never fires above an 11 cm
can), nor a long thin object (pinched) from a small compact one (wrapped). The strategy rules
read them for that; the nearest-neighbour look-up compares them only when
`learner.scale_gap_m` and `learner.scale_extent_m` ask it to.
"""

import math

import numpy as np
from pydrake.math import RollPitchYaw, RotationMatrix
from pydrake.common.eigen_geometry import Quaternion
from pydrake.systems.framework import LeafSystem
from scipy.spatial import ConvexHull, QhullError

from grasp import hand

STATE_NAMES = (
    ("p_PO_x", "p_PO_y", "p_PO_z", "v_PO_x", "v_PO_y", "v_PO_z", "roll_HO", "pitch_HO", "yaw_HO")
    + tuple(f"q_{d}_{k}" for d in hand.DIGITS for k in (1, 2, 3))
    + tuple(f"f_{d}" for d in hand.DIGITS)
    + ("gap_PO_z", "e_PO_x", "e_PO_y")
)
STATE_SIZE = len(STATE_NAMES)
# A free body's state as the plant outputs it: quaternion, position, angular and linear velocity.
FREE_BODY_STATE_SIZE = 13
assert STATE_SIZE == 32

_JOINT_INDEX = {name: i for i, name in enumerate(hand.HAND_JOINTS)}
_FLEXION = np.array([_JOINT_INDEX[f"{d}_flex{k}"] for d in hand.DIGITS for k in (1, 2, 3)])
_ABDUCTION = np.array([_JOINT_INDEX[f"{d}_abd"] for d in hand.DIGITS])
N = len(hand.HAND_JOINTS)


def object_motion(object_state, p_BoBcm_B):
    """(R_WO, p_WOcm, v_WOcm): the object's orientation, and its centre of mass's position and
    velocity in the world, from its (q, v) as the plant orders them:
    [qw qx qy qz, x y z, wx wy wz, vx vy vz] of the body frame B in W."""
    x = np.asarray(object_state, dtype=float)
    R_WO = RotationMatrix(Quaternion(x[:4] / np.linalg.norm(x[:4])))
    p_BoBcm_W = R_WO.multiply(p_BoBcm_B)
    # ω × r written out: np.cross costs about 20 times as much on two 3-vectors, and the
    # commander, the reward and the quality each ask for this at their rates.
    (wx, wy, wz), (rx, ry, rz) = x[7:10], p_BoBcm_W
    return R_WO, x[4:7] + p_BoBcm_W, x[10:13] + np.array([wy * rz - wz * ry,
                                                          wz * rx - wx * rz,
                                                          wx * ry - wy * rx])


def object_reach(R_PW, corners_W, p_WO) -> np.ndarray:
    """How far the object reaches from its centre of mass `p_WO` along P's x and y, from the
    corners of its collision bounding boxes in the world (e_PO_x, e_PO_y)."""
    return np.abs(R_PW.matrix()[:2] @ (np.asarray(corners_W) - p_WO).T).max(axis=1)


# A long axis found within this of one of the frame's axes is that axis: authors draw objects
# along their axes, and the footprint's corners carry rounding.
_AXIS_SNAP_RAD = math.radians(1.0)


def least_width_axes(xy):
    """(u, n, width) of a footprint (2-D points): unit vectors along and across its least
    width, and that width; None for a footprint that is a line or a point. The least width of
    a convex polygon lies across one of its edges: that edge's direction is u."""
    xy = np.asarray(xy, dtype=float)
    try:
        vertices = xy[ConvexHull(xy).vertices]
    except QhullError:
        return None
    edges = np.roll(vertices, -1, axis=0) - vertices
    lengths = np.linalg.norm(edges, axis=1)
    directions = edges[lengths > 0] / lengths[lengths > 0, None]
    normals = np.stack([-directions[:, 1], directions[:, 0]], axis=1)
    widths = np.ptp(vertices @ normals.T, axis=0)
    k = int(np.argmin(widths))
    return directions[k], normals[k], float(widths[k])


def footprint_least_width(R_WB, corners_B) -> float:
    """The width across the least width of the footprint (seen from above) of the collision
    corners `corners_B` of a body turned by R_WB; 0 for a line or a point."""
    found = least_width_axes((np.asarray(corners_B) @ R_WB.matrix().T)[:, :2])
    return 0.0 if found is None else float(found[2])


def footprint_greatest_width(R_WB, corners_B) -> float:
    """The greatest width of that footprint: the farthest two of its corners lie apart."""
    return _widest_span((np.asarray(corners_B) @ R_WB.matrix().T)[:, :2])


def long_axis_angle(points, elongated_ratio):
    """The angle (rad) from the x axis to the long axis of the footprint of `points` (their
    projection on the xy plane of the frame they are given in), for a footprint at least
    `elongated_ratio` times as long as its least width; None for a shorter one, and for a
    ratio of 0 (never). The long axis runs across the least width (`least_width_axes`)."""
    if not elongated_ratio:
        return None
    xy = np.asarray(points, dtype=float)[:, :2]
    axes = least_width_axes(xy)
    if axes is None:
        return None  # the footprint is a line or a point: no width to compare
    u, _, width = axes
    if np.ptp(xy @ u) < elongated_ratio * width:
        return None
    return math.atan2(u[1], u[0])


def shape_turn(points, elongated_ratio) -> float:
    """The turn (rad, in (−π/2, π/2]) about z from the y axis to the footprint's long axis
    (`long_axis_angle`); 0 for a footprint that is not elongated."""
    angle = long_axis_angle(points, elongated_ratio)
    if angle is None:
        return 0.0
    quarter = round(angle / (math.pi / 2))
    if abs(angle - quarter * (math.pi / 2)) < _AXIS_SNAP_RAD:
        angle = quarter * (math.pi / 2)
    turn = angle - math.pi / 2
    while turn <= -math.pi / 2:
        turn += math.pi
    while turn > math.pi / 2:
        turn -= math.pi
    return turn


# A footprint whose half turn about the centre of mass lies within this share of its length
# of itself is the same either way round.
_HALF_TURN_TOLERANCE = 0.02


def reads_modulo_half_turn(R_MB: RotationMatrix, points_B, p_BoBcm_B, elongated_ratio,
                           any_footprint=False) -> bool:
    """Whether the object's turn can be read modulo a half turn: its footprint (the collision
    points `points_B`, seen in the model frame M, where B lies at R_MB at rest) turned a half
    turn about the centre of mass `p_BoBcm_B` is itself (a rod, a pen, a bar: no head or
    tail), and it is elongated, or `any_footprint` (a square box, a can, a ball: held turned a
    half turn, the same grasp). A curved one is not: a banana held the other way round is
    held with its curve the other way; nor is a mug, its handle on the other side."""
    R = R_MB.matrix()
    points_M = np.asarray(points_B, dtype=float) @ R.T
    angle = long_axis_angle(points_M, elongated_ratio)
    if angle is None and not any_footprint:
        return False
    outline = _outline(points_M, R @ np.asarray(p_BoBcm_B, dtype=float))
    if outline is None:
        return False  # a footprint that is a line or a point: nothing to compare
    # The tolerance is a share of the footprint's length along its long axis, or of its
    # widest span where it has none.
    length = (np.ptp(outline @ np.array([math.cos(angle), math.sin(angle)])) if angle is not None
              else _widest_span(outline))
    return _same_turned(outline, math.pi, length)


def reads_modulo_quarter_turn(R_MB: RotationMatrix, points_B, p_BoBcm_B) -> bool:
    """Whether the object's footprint (as in `reads_modulo_half_turn`) is the same turned a
    quarter turn about the centre of mass: a square box, a can, a ball, whose turn then reads
    modulo a quarter turn (`scene.symmetric_quarter_turn`). Not a rectangle, a mug or a rod."""
    R = R_MB.matrix()
    outline = _outline(np.asarray(points_B, dtype=float) @ R.T,
                       R @ np.asarray(p_BoBcm_B, dtype=float))
    return outline is not None and _same_turned(outline, math.pi / 2, _widest_span(outline))


def _outline(points_M, p_MBcm):
    """The convex outline of the footprint of `points_M` about the centre of mass, or None
    for a footprint that is a line or a point."""
    xy = points_M[:, :2] - p_MBcm[:2]
    try:
        return xy[ConvexHull(xy).vertices]
    except QhullError:
        return None


def _widest_span(outline) -> float:
    return float(np.linalg.norm(outline[:, None, :] - outline[None, :, :], axis=2).max())


def _same_turned(outline, angle, length) -> bool:
    """Whether the outline turned by `angle` about the origin lies on itself, every corner
    within _HALF_TURN_TOLERANCE of `length` of a corner of the other."""
    c, s = math.cos(angle), math.sin(angle)
    turned = outline @ np.array([[c, s], [-s, c]])
    apart = np.linalg.norm(outline[:, None, :] - turned[None, :, :], axis=2)
    return max(apart.min(axis=1).max(), apart.min(axis=0).max()) <= _HALF_TURN_TOLERANCE * length


def reading_frame(R_MB: RotationMatrix, points_B, elongated_ratio):
    """R_BS, the orientation in the body frame B of the frame S the state reads the object's
    turn in: the model frame M (B's pose in it at rest is R_MB) turned by `shape_turn` of the
    collision points `points_B`, seen in M. None where S is B itself (no pose on the link, not
    elongated), so that the state is computed as before, bit for bit."""
    points_M = np.asarray(points_B, dtype=float) @ R_MB.matrix().T
    turn = shape_turn(points_M, elongated_ratio)
    if turn == 0.0 and R_MB.IsExactlyIdentity():
        return None
    return R_MB.inverse() @ RotationMatrix.MakeZRotation(turn)


# The turns about z that leave a footprint read modulo a half (or a quarter) turn the same:
# the state folds its reading with them, the judge undoes the fold with them.
HALF_TURN = RotationMatrix.MakeZRotation(math.pi)
QUARTER_TURNS = (RotationMatrix.MakeZRotation(-math.pi / 2),
                 RotationMatrix.MakeZRotation(math.pi / 2))


def grasp_state(hand_state, object_state, p_BoBcm_B, corners_B, R_BS=None,
                half_turn=False, quarter_turn=False, reach_corners_B=None) -> np.ndarray:
    """The state (STATE_NAMES) from the hand's (q, v) and the object's (q, v) as the plant
    orders them; `corners_B` are the corners of the object's collision bounding boxes in its
    body frame (`reach_corners_B`, those its reach e_PO_x, e_PO_y is read from: by default
    the same; `objects.top_part_corners`), and `R_BS` the frame its orientation is read in
    (`reading_frame`; None: the body frame). With `half_turn` (`reads_modulo_half_turn`), the
    orientation is read in S or in S turned a half turn about its z, whichever puts yaw_HO
    within ±π/2: lying across the fingers either way round is the same grasp, and the hand
    turns at most a quarter turn to it where it turned up to a half. With `quarter_turn` as
    well (`reads_modulo_quarter_turn`), S is also turned a quarter turn where that puts yaw_HO
    within ±π/4: a square footprint turned a quarter turn is the same grasp, and the hand turns
    at most an eighth."""
    q, v = hand_state[:N], hand_state[N:]
    X_WP = hand.palm_pose(q[:4])
    R_WP = X_WP.rotation()
    R_PW = R_WP.inverse()
    R_WO, p_WO, v_WO = object_motion(object_state, p_BoBcm_B)
    # The palm's own motion: translation rates of the carriage, turn rate of the wrist about z.
    p_WP = X_WP.translation()
    v_WP = v[:3]
    # (0, 0, ω) × r, written out as np.cross computes it, zero products included (the same
    # value to the bit, at a twentieth of its cost)
    w, (rx, ry, rz) = v[3], p_WO - p_WP
    v_rel_W = v_WO - (v_WP + np.array([0.0 * rz - w * ry, w * rx - 0.0 * rz,
                                       0.0 * ry - 0.0 * rx]))
    def in_world(points_B):
        return np.asarray(points_B) @ R_WO.matrix().T + np.asarray(object_state[4:7])

    corners_W = in_world(corners_B)
    gap = (R_PW.matrix()[2] @ (corners_W - p_WP).T).min()
    extent = object_reach(R_PW, corners_W if reach_corners_B is None else
                          in_world(reach_corners_B), p_WO)
    R_WS = R_WO if R_BS is None else R_WO @ R_BS
    R_HS = RotationMatrix.MakeZRotation(-q[3]) @ R_WS
    angles = RollPitchYaw(R_HS).vector()
    if half_turn and abs(angles[2]) > math.pi / 2:
        R_HS = R_HS @ HALF_TURN
        angles = RollPitchYaw(R_HS).vector()
    if quarter_turn and abs(angles[2]) > math.pi / 4:
        # A turn beyond +π/4 is read a quarter turn back, one beyond −π/4 a quarter on.
        angles = RollPitchYaw(R_HS @ QUARTER_TURNS[0 if angles[2] > 0 else 1]).vector()
    return np.concatenate([
        R_PW.multiply(p_WO - p_WP),
        R_PW.multiply(v_rel_W),
        angles,
        q[_FLEXION],
        q[_ABDUCTION],
        [gap],
        extent,
    ])


class GraspStateObserver(LeafSystem):
    """Outputs `state` (STATE_NAMES) from `hand_state` and `object_state`.

    Its output is computed only when something evaluates it (the learner, at its decision rate),
    never at every plant step.
    """

    def __init__(self, p_BoBcm_B, corners_B, R_BS=None, half_turn=False, quarter_turn=False,
                 reach_corners_B=None):
        super().__init__()
        self._half_turn, self._quarter_turn = half_turn, quarter_turn
        self.set_name("grasp_state")
        self._p_BoBcm_B = np.asarray(p_BoBcm_B, dtype=float)
        self._corners_B = np.asarray(corners_B, dtype=float)
        self._reach_corners_B = None if reach_corners_B is None else \
            np.asarray(reach_corners_B, dtype=float)
        self._R_BS = R_BS
        self._hand_port = self.DeclareVectorInputPort(name="hand_state", size=2 * N)
        self._object_port = self.DeclareVectorInputPort(name="object_state",
                                                          size=FREE_BODY_STATE_SIZE)
        self.DeclareVectorOutputPort("state", STATE_SIZE, self._calc)

    def _calc(self, context, output):
        output.SetFromVector(grasp_state(self._hand_port.Eval(context),
                                         self._object_port.Eval(context), self._p_BoBcm_B,
                                         self._corners_B, self._R_BS, self._half_turn,
                                         self._quarter_turn, self._reach_corners_B))
