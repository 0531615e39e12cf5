"""Judging a grasp: lift the object clear of the table, then push it along ±x, ±y, ±z.

After a policy's episode the hand keeps its last finger targets and the palm lifts; the pose
of the object in the palm at the end of the lift is the reference. The lift succeeds when the
object is then clear of the table and held by the thumb and at least one other digit. The
shake succeeds when, through a push of (10 m/s² × its mass) along +x, −x, +y, −y, +z, −z in
turn, the object stays within 2 cm and 15° of that reference and the thumb and another digit
keep touching it.
"""

import math
from dataclasses import dataclass

import numpy as np
from pydrake.common.eigen_geometry import Quaternion
from pydrake.math import RotationMatrix
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce

from grasp import actions, hand
from grasp.simulate import GraspProbe


def wilson_interval(successes: int, trials: int, z: float = 1.96):
    """The Wilson score interval of a success rate (95% for z = 1.96)."""
    if trials <= 0:
        return (0.0, 1.0)
    p = successes / trials
    denominator = 1 + z * z / trials
    centre = (p + z * z / (2 * trials)) / denominator
    half = z * math.sqrt(p * (1 - p) / trials + z * z / (4 * trials * trials)) / denominator
    return (max(0.0, centre - half), min(1.0, centre + half))


@dataclass
class JudgeSettings:
    lift_time_s: float = 1.0
    settle_time_s: float = 0.3
    push_accel_m_per_s2: float = 10.0
    push_time_s: float = 0.5
    max_shift_m: float = 0.02
    max_turn_rad: float = math.radians(15)
    min_clearance_m: float = 0.03
    sample_period_s: float = 0.02


@dataclass
class Judgement:
    lift_success: bool
    shake_success: bool
    clearance_after_lift_m: float
    worst_shift_m: float
    worst_turn_rad: float
    digits_after_lift: list


PUSH_DIRECTIONS = ((1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1))


def _object_in_palm(grasp, context):
    """p_PO and R_PO of the object's body frame."""
    q = grasp.diagram.GetOutputPort("hand_state").Eval(context)[:4]
    x = grasp.diagram.GetOutputPort("object_state").Eval(context)
    X_WP = hand.palm_pose(q)
    R_WO = RotationMatrix(Quaternion(x[:4] / np.linalg.norm(x[:4])))
    R_PW = X_WP.rotation().inverse()
    return R_PW.multiply(x[4:7] - X_WP.translation()), R_PW @ R_WO


def _held(digits):
    return "thumb" in digits and len(digits) >= 2


def judge_grasp(grasp, simulator, settings: JudgeSettings = JudgeSettings()) -> Judgement:
    """Runs the lift and the pushes from the simulator's current context."""
    context = simulator.get_mutable_context()
    diagram = grasp.diagram
    action_port = diagram.GetInputPort("action")
    force_port = diagram.GetInputPort("external_forces")
    probe = GraspProbe(grasp)
    force_port.FixValue(context, [])
    action_port.FixValue(context, [float(actions.action_index("lift"))])
    simulator.AdvanceTo(context.get_time() + settings.lift_time_s)
    action_port.FixValue(context, [float(actions.action_index("hold"))])
    simulator.AdvanceTo(context.get_time() + settings.settle_time_s)
    sample = probe.sample(context, 0, "hold")
    clearance, digits = sample.object_clearance_m, sorted(sample.object_digits)
    lift_success = clearance >= settings.min_clearance_m and _held(sample.object_digits)
    p_ref, R_ref = _object_in_palm(grasp, context)
    mass = grasp.object_body.get_mass(grasp.plant.GetMyContextFromRoot(context))
    worst_shift, worst_turn, shake_success = 0.0, 0.0, lift_success
    for direction in PUSH_DIRECTIONS:
        push = ExternallyAppliedSpatialForce()
        push.body_index = grasp.object_body.index()
        push.p_BoBq_B = grasp.object_body.default_com()
        push.F_Bq_W = SpatialForce(tau=[0, 0, 0], f=settings.push_accel_m_per_s2 * mass
                                   * np.array(direction, dtype=float))
        force_port.FixValue(context, [push])
        end = context.get_time() + settings.push_time_s
        while context.get_time() < end - 1e-9:
            simulator.AdvanceTo(min(end, context.get_time() + settings.sample_period_s))
            p, R = _object_in_palm(grasp, context)
            shift = float(np.linalg.norm(p - p_ref))
            turn = float(RotationMatrix(R_ref.inverse() @ R).ToAngleAxis().angle())
            worst_shift, worst_turn = max(worst_shift, shift), max(worst_turn, turn)
            touching = probe.sample(context, 0, "hold").object_digits
            if shift > settings.max_shift_m or turn > settings.max_turn_rad \
                    or not _held(touching):
                shake_success = False
    force_port.FixValue(context, [])
    return Judgement(lift_success=lift_success, shake_success=shake_success,
                     clearance_after_lift_m=clearance, worst_shift_m=worst_shift,
                     worst_turn_rad=worst_turn, digits_after_lift=digits)
