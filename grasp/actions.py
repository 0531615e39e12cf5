"""Basis actions: the controllers among which the learner chooses.

Why the controllers are split this way. Drake's explicit `PidController` was unstable on the
distal phalanges (inertia about 2e-6 kg·m²) at 1–2 ms steps, while the plant's own joint PD,
solved implicitly inside SAP, is stable at any gain. So every basis action is a controller
that acts at the control rate (20 ms by default): from the measured hand and object state and
the current command it computes the next command, a desired joint position and velocity for
each of the hand's 24 actuators. The `HandCommander` system runs the selected action and
feeds its command to the plant's implicit PD (the P and D terms, every plant step, in C++), and
adds the I term itself: it integrates the palm's position error and feeds it forward as
actuation, so the palm holds up the object's weight without sagging. No Python runs at plant
steps: the commander's outputs are its discrete state.

The actions are controllers the commander holds, not systems of their own: every system that
reads the plant's state is notified at every plant step that its inputs changed, and fifteen
action systems made the plant step about a tenth slower for nothing (only the selected action
is asked, once per control period).
"""

import math

import numpy as np
from pydrake.math import RotationMatrix
from pydrake.systems.framework import BasicVector, LeafSystem

from grasp import hand
from grasp.state import FREE_BODY_STATE_SIZE, least_width_axes, object_motion, object_reach

N_ACTUATORS = len(hand.HAND_JOINTS)
PALM = slice(0, 3)
PALM_Z = 2  # the palm's height
WRIST = 3


class UnknownActionError(ValueError):
    """An action name that is not a basis action."""


# The basis actions, in the order of the `action` input's integer values.
FINGER_ACTIONS = ("open", "close", "adduct", "abduct", "pinch")
# The posture `close` drives a wide object toward, over its own (`controller.wide_close_width_m`).
WIDE_CLOSE = "close_wide"
# The posture `pinch` drives a thin upright toward, over its own (`controller.firm_pinch_width_m`).
FIRM_PINCH = "pinch_firm"
# Palm moves in the palm's heading: forward is toward the fingertips, left toward the thumb
# (a right hand, palm down), all horizontal.
PALM_MOVES = {
    "lift": (0.0, 0.0, 1.0),
    "lower": (0.0, 0.0, -1.0),
    "forward": (1.0, 0.0, 0.0),
    "back": (-1.0, 0.0, 0.0),
    "left": (0.0, 1.0, 0.0),
    "right": (0.0, -1.0, 0.0),
}
WRIST_TURNS = {"turn_ccw": 1.0, "turn_cw": -1.0}
ACTION_NAMES = ("hold",) + FINGER_ACTIONS + ("approach",) + tuple(PALM_MOVES) + tuple(WRIST_TURNS)


def action_index(name: str) -> int:
    try:
        return ACTION_NAMES.index(name)
    except ValueError:
        raise UnknownActionError(f"unknown action {name!r}: expected one of "
                                 f"{', '.join(ACTION_NAMES)}") from None


def _step_toward(current, goal, max_step):
    """Moves `current` toward `goal` by at most `max_step` per element."""
    return current + np.clip(goal - current, -max_step, max_step)


class BasisAction:
    """One basis action: its control law, bounded by the joint limits and the palm's lead.

    `next_command(command, hand_state, object_state)` gives the command one control period
    later under this action, from the current command (desired positions and velocities,
    2 x 24), the measured hand q, v, and a function returning the object's q, v (read only by
    the laws that need it).
    """

    def __init__(self, name, law, period_s, q_lower, q_upper, max_palm_lead_m):
        self.name = name
        self._law = law
        self._dt = period_s
        self._q_lower, self._q_upper = q_lower, q_upper
        self._max_lead = max_palm_lead_m

    def next_command(self, command, hand_state, object_state):
        q_d = command[:N_ACTUATORS].copy()
        q_next = self._law(q_d, hand_state, object_state, self._dt)
        q_next = np.clip(q_next, self._q_lower, self._q_upper)
        # The palm's target may lead the palm by a bounded distance, so that pushing against
        # the table or an object cannot build up an unbounded force.
        q_meas = hand_state[:N_ACTUATORS]
        q_next[PALM] = np.clip(q_next[PALM], q_meas[PALM] - self._max_lead,
                               q_meas[PALM] + self._max_lead)
        v_next = (q_next - q_d) / self._dt
        return np.concatenate([q_next, v_next])


def hold_law(q_d, hand_state, object_state, dt):
    return q_d


def posture_law(posture_indices, posture_goals, speeds_rad_per_s):
    """Moves each named joint toward its goal at its own speed (one per index)."""
    speeds = np.asarray(speeds_rad_per_s, dtype=float)

    def law(q_d, hand_state, object_state, dt):
        q = q_d.copy()
        q[posture_indices] = _step_toward(q[posture_indices], posture_goals, speeds * dt)
        return q
    return law


def palm_move_law(direction_H, speed_m_per_s):
    """Moves the palm target along a direction given in the hand's heading frame H."""
    direction_H = np.asarray(direction_H, dtype=float)

    def law(q_d, hand_state, object_state, dt):
        q = q_d.copy()
        R_WH = RotationMatrix.MakeZRotation(q_d[WRIST])
        q[PALM] += R_WH.multiply(direction_H) * speed_m_per_s * dt
        return q
    return law


def _object_in_world(object_state, corners_B, p_BoBcm_B, *more_corners_B):
    """(corners_W, p_WOcm, *more_W): the object's collision corners and centre of mass in the
    world, from one read of `object_state()` (its q, v as the plant gives them), and any other
    sets of its corners with them."""
    x = object_state()
    R_WO, p_WOcm, _ = object_motion(x, p_BoBcm_B)
    R = R_WO.matrix().T
    return (corners_B @ R + x[4:7], p_WOcm, *(c @ R + x[4:7] for c in more_corners_B))


def wrist_turn_law(sign, speed_rad_per_s, corners_B=None, p_BoBcm_B=None, clearance_m=0.0,
                   climb_m_per_s=0.0):
    """Turns the wrist target; with a `clearance_m`, while the object's centre of mass lies
    beside the palm (outside its face, where the open thumb sweeps), the palm's target also
    climbs until the palm's face is that far above the object's top (its collision corners
    `corners_B`). An object under the palm is turned over as before."""
    corners_B = None if corners_B is None else np.asarray(corners_B)
    p_BoBcm_B = np.zeros(3) if p_BoBcm_B is None else np.asarray(p_BoBcm_B, dtype=float)

    def law(q_d, hand_state, object_state, dt):
        q = q_d.copy()
        q[WRIST] += sign * speed_rad_per_s * dt
        if clearance_m > 0:
            corners_W, p_WOcm = _object_in_world(object_state, corners_B, p_BoBcm_B)
            p_PO = hand.palm_pose(hand_state[:4]).inverse().multiply(p_WOcm)
            if np.abs(p_PO[:2]).max() > hand.PALM_HALF_SIDE_M:
                top_z = corners_W[:, 2].max()
                safe_z = top_z + clearance_m + hand.PALM_HALF_THICKNESS_M
                q[PALM_Z] = min(max(q_d[PALM_Z], safe_z), q_d[PALM_Z] + climb_m_per_s * dt)
        return q
    return law


# A thin object lying across the fingers (a rod) is pinched while its long axis lies within
# this of the palm's y axis: the turn strategies stop within 0.2 rad of it.
THIN_ACROSS_RAD = 0.35

# Directions across a footprint, a half turn in 32 steps: any direction lies within
# _SAMPLED_WITHIN_RAD of one of them or of its opposite (`_surely_wide`).
_SAMPLED = np.pi * np.arange(32) / 32
_SAMPLED_DIRECTIONS = np.vstack([np.cos(_SAMPLED), np.sin(_SAMPLED)])
_SAMPLED_WITHIN_RAD = np.pi / 64


def _surely_wide(xy, reach_m) -> bool:
    """Whether the footprint `xy` (2-D points about the centre of mass) reaches at least
    `reach_m` from it along every direction, without its hull: along a direction within α of a
    sampled one n it reaches at least its reach along n less α times its farthest point's
    distance (|x·m − x·n| ≤ |x| |m − n| ≤ |x| α). Where that bound is not clear of `reach_m`,
    False: the least width decides."""
    reach = np.abs(xy @ _SAMPLED_DIRECTIONS).max(axis=0).min()
    farthest = np.sqrt(np.einsum("ij,ij->i", xy, xy).max())
    return reach - farthest * _SAMPLED_WITHIN_RAD > reach_m + 1e-9


def under_the_pinch(R_WP, corners_W, p_WOcm, narrow_reach_m, across=True) -> bool:
    """Whether the approach brings the object under the pinch point: it reaches less than
    `narrow_reach_m` from its centre of mass along both of the palm's axes (e_PO_x and e_PO_y:
    a pen standing), or, if `across`, its footprint (the collision corners `corners_W` seen
    from above) reaches less than that across its least width, with its long axis across the
    fingers, along the palm's y (a rod lying: the pinch opposes thumb and index along x)."""
    corners_W = np.asarray(corners_W)
    if (object_reach(R_WP.inverse(), corners_W, p_WOcm) < narrow_reach_m).all():
        return True
    if not across:
        return False
    xy = corners_W[:, :2] - p_WOcm[:2]
    if _surely_wide(xy, narrow_reach_m):  # the test below, at a tenth of its cost
        return False
    axes = least_width_axes(xy)
    if axes is None or np.abs(xy @ axes[1]).max() >= narrow_reach_m:
        return False
    u = axes[0]
    y_P = R_WP.matrix()[:2, 1]
    return abs(u @ y_P) / np.linalg.norm(y_P) >= math.cos(THIN_ACROSS_RAD)


def approach_law(corners_B, p_BoBcm_B, p_PG, clearance_m, align_tolerance_m, safe_height_m,
                 speed_m_per_s, narrow_reach_m=0.0, p_PN=None, low_pinch_depth_m=0.0,
                 reach_corners_B=None, rim_radius_m=0.0, rim_height_m=0.0):
    """Brings the grasp centre over the object's centre of mass and the palm face onto its top
    (`clearance_m` above it; where negative, below it: pressed on it); for a narrow object
    (`under_the_pinch`), the pinch point `p_PN` (in P) in place of the grasp centre. With a
    `low_pinch_depth_m`, a thin object lying across the fingers goes under the pinch point too,
    and the palm stops no lower than that above its centre of mass, so that a low one (a rod
    lying) is pinched across its middle rather than the fingertips meeting the table (0:
    neither). Narrow is read from `reach_corners_B` (by default `corners_B`): the part of the
    object the state's e_PO_x, e_PO_y read (a bottle's neck). With a `rim_radius_m` (a flat
    ring's, `objects.flat_ring_radius`), the ring's rim goes under the pinch point instead,
    its centre `rim_radius_m` from it toward the wrist, and the palm's face stops
    `rim_height_m` above its centre of mass.

    While the grasp centre is more than `align_tolerance_m` away horizontally, the palm does not
    descend (and climbs to `safe_height_m` above the landing height), so an approach from beside
    the object goes over it rather than through it.
    """
    corners_B = np.asarray(corners_B)
    reach_corners_B = corners_B if reach_corners_B is None else np.asarray(reach_corners_B)
    p_BoBcm_B = np.asarray(p_BoBcm_B, dtype=float)
    p_PN = p_PG if p_PN is None else np.asarray(p_PN, dtype=float)

    def law(q_d, hand_state, object_state, dt):
        corners_W, p_WOcm, reach_W = _object_in_world(object_state, corners_B, p_BoBcm_B,
                                                      reach_corners_B)
        centre_xy = p_WOcm[:2]
        top_z = corners_W[:, 2].max()
        X_WP = hand.palm_pose(q_d[:4])
        if rim_radius_m > 0:
            landing_z = p_WOcm[2] + rim_height_m + hand.PALM_HALF_THICKNESS_M
            p_WG = X_WP.multiply(p_PN - [rim_radius_m, 0.0, 0.0])
        else:
            landing_z = top_z + clearance_m + hand.PALM_HALF_THICKNESS_M
            narrow = under_the_pinch(X_WP.rotation(), reach_W, p_WOcm, narrow_reach_m,
                                     across=low_pinch_depth_m > 0)
            if narrow:
                landing_z = max(landing_z, p_WOcm[2] + low_pinch_depth_m)
            p_WG = X_WP.multiply(p_PN if narrow else p_PG)
        goal = q_d[PALM].copy()
        goal[:2] += centre_xy - p_WG[:2]
        if np.linalg.norm(goal[:2] - q_d[:2]) > align_tolerance_m:
            goal[2] = max(q_d[2], landing_z + safe_height_m)
        else:
            goal[2] = landing_z
        error = goal - q_d[PALM]
        distance = np.linalg.norm(error)
        step = min(distance, speed_m_per_s * dt)
        q = q_d.copy()
        if distance > 0:
            q[PALM] += error / distance * step
        return q
    return law


def is_tall(controller_config, height_m) -> bool:
    """Whether an object `height_m` tall at rest is tall (`controller.tall_height_m`)."""
    return 0 < controller_config.tall_height_m <= height_m


def object_grasp_centre_m(controller_config, height_m) -> list:
    """Where along the palm's face (x, y in P) the approach brings an object `height_m` tall
    at rest: `controller.tall_grasp_centre_m` for a tall one (`controller.tall_height_m`),
    else `controller.grasp_centre_m`."""
    c = controller_config
    return list(c.tall_grasp_centre_m if is_tall(c, height_m) else c.grasp_centre_m)


def close_finger_speed(controller_config, height_m, greatest_width_m=math.inf) -> float:
    """How fast `close` drives the four fingers on an object `height_m` tall at rest, its
    footprint's corners `greatest_width_m` apart at the most: on a tall one with a rim for
    the thumb to hook, `controller.tall_finger_speed_rad_per_s` where it is set; else
    `controller.finger_speed_rad_per_s`. The thumb keeps its own speed. A narrow upright,
    whose footprint fits in a square 2 `controller.narrow_reach_m` on a side (corners under
    2√2 of it apart: a pen, a bottle read by its neck, brought under the pinch point), has
    no such rim: closed on slowly, the scripted grasp let made ones slip (README, "The test
    set")."""
    c = controller_config
    if c.tall_finger_speed_rad_per_s > 0 and is_tall(c, height_m) and \
            greatest_width_m >= 2 * math.sqrt(2) * c.narrow_reach_m:
        return c.tall_finger_speed_rad_per_s
    return c.finger_speed_rad_per_s


def make_action_laws(controller_config, corners_B, p_BoBcm_B, least_width_m=0.0, height_m=0.0,
                     greatest_width_m=math.inf, reach_corners_B=None, ring_radius_m=0.0):
    """The control law of each basis action, by name. `least_width_m`: the object's footprint
    at rest across its least width (`state.footprint_least_width`), which decides whether
    `close` drives the thumb of the wide posture (`controller.wide_close_width_m`) and
    `approach` lands `controller.wide_press_m` lower; `height_m`, its height at rest, where
    along the palm `approach` brings it (`object_grasp_centre_m`) and how fast `close` drives
    the fingers (`close_finger_speed`); `greatest_width_m`, its footprint's greatest width
    (`state.footprint_greatest_width`), whether `pinch` drives the firm pinch's joints
    (`controller.firm_pinch_width_m`) and `close` the fingers at their own speed whatever its
    height (`close_finger_speed`); `reach_corners_B`, the part of the
    object whose reach tells `approach` a narrow one (by default `corners_B`);
    `ring_radius_m`, a flat ring's (`objects.flat_ring_radius`; 0: none), whether `approach`
    brings its rim under the pinch point and `pinch` drives the firm pinch's joints
    (`controller.rim_pinch_height_m`)."""
    c = controller_config
    laws = {"hold": hold_law}
    joint_index = {name: i for i, name in enumerate(hand.HAND_JOINTS)}

    def drive_to(posture, finger_speed=c.finger_speed_rad_per_s):
        indices = np.array([joint_index[j] for j in posture], dtype=int)
        goals = np.array([posture[j] for j in posture])
        speeds = [c.thumb_speed_rad_per_s if j.startswith("thumb") else finger_speed
                  for j in posture]
        return posture_law(indices, goals, speeds)
    for name in FINGER_ACTIONS:
        laws[name] = drive_to(c.postures[name])  # config.validate checks that each has one
    wide = 0 < c.wide_close_width_m <= least_width_m
    # A wide object: the wide posture's joints over close's; a tall one: its own finger speed.
    laws["close"] = drive_to({**c.postures["close"], **(c.postures[WIDE_CLOSE] if wide else {})},
                             close_finger_speed(c, height_m, greatest_width_m))
    rim_radius = ring_radius_m if c.rim_pinch_height_m > 0 else 0.0
    if 0 < c.firm_pinch_width_m and greatest_width_m <= c.firm_pinch_width_m or rim_radius > 0:
        # A thin upright (a pen), a ring's rim: the firm pinch's joints over pinch's.
        laws["pinch"] = drive_to({**c.postures["pinch"], **c.postures[FIRM_PINCH]})
    # A wide object's top is landed on lower, pressed (`controller.wide_press_m`).
    clearance_m = c.approach_clearance_m - (c.wide_press_m if wide else 0.0)
    centre = hand.grasp_centre(object_grasp_centre_m(c, height_m))
    laws["approach"] = approach_law(corners_B, p_BoBcm_B, centre,
                                    clearance_m, c.approach_align_tolerance_m,
                                    c.approach_safe_height_m,
                                    c.approach_speed_m_per_s, c.narrow_reach_m,
                                    np.array([*c.pinch_point_m, hand.PINCH_DEPTH_M]),
                                    c.low_pinch_depth_m, reach_corners_B,
                                    rim_radius, c.rim_pinch_height_m)
    for name, direction in PALM_MOVES.items():
        laws[name] = palm_move_law(direction, c.palm_speed_m_per_s)
    for name, sign in WRIST_TURNS.items():
        laws[name] = wrist_turn_law(sign, c.wrist_speed_rad_per_s, corners_B, p_BoBcm_B,
                                    c.turn_clearance_m, c.palm_speed_m_per_s)
    assert tuple(laws) == ACTION_NAMES
    return laws


class HandCommander(LeafSystem):
    """Selects the basis action named by the `action` input and holds its command.

    Every control period it asks the selected action for the next command, stores it, and
    integrates the palm joints' position error into a feed-forward actuation (the PID's I term;
    the plant solves P and D implicitly). Outputs are state, so the plant reads them at every
    step without calling Python.

    `basis_actions`: one BasisAction per name of ACTION_NAMES, in that order. Inputs: `action`
    (one integer, an index into ACTION_NAMES), `hand_state` (q, v), `object_state` (the
    object's q, v as the plant gives them). Outputs: `desired_state` (q_d, v_d for the plant's
    PD), `feedforward` (actuation, N or N·m), `active_action`.
    """

    def __init__(self, basis_actions, period_s, q_start, palm_ki_gain, effort_limits,
                 offset_s=0.0):
        super().__init__()
        self.set_name("hand_commander")
        if tuple(a.name for a in basis_actions) != ACTION_NAMES:
            raise ValueError(f"basis actions must be {', '.join(ACTION_NAMES)}, in that order")
        self._actions = tuple(basis_actions)
        self._dt = period_s
        self._ki = np.asarray(palm_ki_gain, dtype=float)  # N/(m·s) or N·m/(rad·s), palm joints
        effort = np.asarray(effort_limits, dtype=float)
        # Anti-windup: the I term never asks for more than the actuator can give.
        self._integral_limit = np.divide(effort[:4], self._ki, out=np.full(4, np.inf),
                                         where=self._ki > 0)
        self._action_port = self.DeclareVectorInputPort(name="action", size=1)
        self._hand_port = self.DeclareVectorInputPort(name="hand_state", size=2 * N_ACTUATORS)
        self._object_port = self.DeclareVectorInputPort(name="object_state",
                                                          size=FREE_BODY_STATE_SIZE)
        start = np.concatenate([np.asarray(q_start, dtype=float), np.zeros(N_ACTUATORS)])
        self._command_index = self.DeclareDiscreteState(BasicVector(start))
        self._feedforward_index = self.DeclareDiscreteState(N_ACTUATORS)
        self._integral_index = self.DeclareDiscreteState(4)
        self._active_index = self.DeclareDiscreteState(BasicVector([-1.0]))
        self.DeclareStateOutputPort("desired_state", self._command_index)
        self.DeclareStateOutputPort("feedforward", self._feedforward_index)
        self.DeclareStateOutputPort("active_action", self._active_index)
        self.DeclarePeriodicDiscreteUpdateEvent(period_s, offset_s, self._update)

    def set_command(self, context, q_desired):
        """Holds the hand at `q_desired` (24 joint positions) from this context on."""
        state = context.get_mutable_discrete_state()
        state.get_mutable_vector(self._command_index).SetFromVector(
            np.concatenate([q_desired, np.zeros(N_ACTUATORS)]))
        state.get_mutable_vector(self._feedforward_index).SetZero()
        state.get_mutable_vector(self._integral_index).SetZero()

    def selected_action(self, context) -> int:
        value = float(self._action_port.Eval(context)[0])
        index = int(round(value))
        if not (math.isfinite(value) and abs(value - index) < 1e-9
                and 0 <= index < len(ACTION_NAMES)):
            raise ValueError(f"action input must be an integer in [0, {len(ACTION_NAMES)}), "
                             f"got {value}")
        return index

    def _update(self, context, discrete_state):
        index = self.selected_action(context)
        hand_state = self._hand_port.Eval(context)
        command = self._actions[index].next_command(
            context.get_discrete_state(self._command_index).get_value(), hand_state,
            lambda: self._object_port.Eval(context))
        discrete_state.set_value(self._command_index, command)
        q_palm = hand_state[:4]
        integral = context.get_discrete_state(self._integral_index).get_value().copy()
        integral += (command[:4] - q_palm) * self._dt
        integral = np.clip(integral, -self._integral_limit, self._integral_limit)
        discrete_state.set_value(self._integral_index, integral)
        feedforward = np.zeros(N_ACTUATORS)
        feedforward[:4] = self._ki * integral
        discrete_state.set_value(self._feedforward_index, feedforward)
        discrete_state.set_value(self._active_index, [float(index)])
