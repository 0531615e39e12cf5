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
from pydrake.math import RollPitchYaw, RotationMatrix
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce

from grasp import actions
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
    """p_PO (the centre of mass) and R_PO, from the diagram's 29-D state."""
    state = grasp.diagram.GetOutputPort("state").Eval(context)
    return state[:3].copy(), RollPitchYaw(state[6:9]).ToRotationMatrix()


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


# --- evaluating a policy over seeded trials ---------------------------------------------
SCRIPTED_STEPS = (("approach", 1.5), ("close", 0.8))


class ScriptedPolicy:
    """Approach the object (it knows where it is), close, then hold; never turns the wrist."""

    name = "scripted"

    def reset(self, seed):
        pass

    def act(self, time_s, state):
        t = 0.0
        for name, duration in SCRIPTED_STEPS:
            t += duration
            if time_s < t - 1e-9:
                return actions.action_index(name)
        return actions.action_index("hold")


class RandomPolicy:
    """A uniformly random basis action at every decision."""

    name = "random"

    def reset(self, seed):
        from pydrake.common import RandomGenerator
        self._random = RandomGenerator(seed)

    def act(self, time_s, state):
        return int(self._random() % len(actions.ACTION_NAMES))


class GreedyPolicy:
    """A frozen Q-function: the greedy action at the nearest stored state."""

    def __init__(self, q, name="learned"):
        self.q, self.name = q, name

    def reset(self, seed):
        pass

    def act(self, time_s, state):
        return self.q.greedy(state)


def _uniform(generator, low, high):
    return low + (high - low) * generator() / 2.0**32  # mt19937 draws 32-bit integers


@dataclass
class TrialDraw:
    palm_offset_m: tuple
    yaw_rad: float
    mass_scale: float


def draw_trial(generator, ranges) -> TrialDraw:
    base = np.array(ranges.palm_start_offset_m, dtype=float)
    across, height = ranges.palm_across_m, ranges.palm_height_m
    offset = base + [_uniform(generator, -across, across), _uniform(generator, -across, across),
                     _uniform(generator, -height, height)]
    return TrialDraw(palm_offset_m=tuple(offset),
                     yaw_rad=_uniform(generator, -math.pi, math.pi),
                     mass_scale=_uniform(generator, *ranges.mass_scale))


def run_trial(grasp, simulator, policy, draw: TrialDraw, episode_time_s, seed,
              judge_settings=JudgeSettings()):
    """One trial: place the object and the hand, run the policy's episode, judge the grasp."""
    from pydrake.math import RigidTransform
    from pydrake.multibody.tree import SpatialInertia

    config = grasp.config
    context = grasp.diagram.CreateDefaultContext()
    plant_context = grasp.plant.GetMyMutableContextFromRoot(context)
    body = grasp.object_body
    X_WB = grasp.plant.GetFreeBodyPose(plant_context, body)
    X_turn = RigidTransform(RotationMatrix.MakeZRotation(draw.yaw_rad))
    grasp.plant.SetFreeBodyPose(plant_context, body, X_turn @ X_WB)
    M = body.CalcSpatialInertiaInBodyFrame(plant_context)
    body.SetSpatialInertiaInBodyFrame(plant_context, SpatialInertia(
        M.get_mass() * draw.mass_scale, M.get_com(), M.get_unit_inertia()))
    x, y = config.scene.object_xy_m
    grasp.set_hand_start(context, np.array([x, y, 0.0]) + draw.palm_offset_m, 0.0, "open")
    simulator.get_mutable_context().SetTimeStateAndParametersFrom(context)
    live = simulator.get_mutable_context()
    action_port = grasp.diagram.GetInputPort("action")
    grasp.diagram.GetInputPort("external_forces").FixValue(live, [])
    state_port = grasp.diagram.GetOutputPort("state")
    epsilon_port = grasp.diagram.GetOutputPort("epsilon")
    probe = GraspProbe(grasp)
    policy.reset(seed)
    dt = config.decision_period_s
    time_to_grasp, deepest = None, 0.0
    action_port.FixValue(live, [0.0])
    simulator.Initialize()
    for k in range(int(round(episode_time_s / dt))):
        if k > 0:
            simulator.AdvanceTo(k * dt)
            if time_to_grasp is None and epsilon_port.Eval(live)[0] > 0:
                time_to_grasp = k * dt
            sample = probe.sample(live, 0, "")
            deepest = max(deepest, sample.max_object_depth_m)
        action_port.FixValue(live, [float(policy.act(k * dt, state_port.Eval(live)))])
    simulator.AdvanceTo(episode_time_s)
    epsilon = float(epsilon_port.Eval(live)[0])
    segments = int(grasp.diagram.GetOutputPort("segments_in_contact").Eval(live)[0])
    verdict = judge_grasp(grasp, simulator, judge_settings)
    return {"lift_success": verdict.lift_success, "shake_success": verdict.shake_success,
            "epsilon_at_end": epsilon, "time_to_grasp_s": time_to_grasp,
            "segments_in_contact": segments, "deepest_penetration_m": deepest,
            "palm_offset_m": list(draw.palm_offset_m), "yaw_rad": draw.yaw_rad,
            "mass_scale": draw.mass_scale, "worst_shift_m": verdict.worst_shift_m,
            "worst_turn_rad": verdict.worst_turn_rad}


def evaluate(config, source, policy, trials, seed, ranges, out=print):
    """Success rates with Wilson intervals and the per-trial records."""
    from pydrake.common import RandomGenerator
    from pydrake.systems.analysis import Simulator

    from grasp.diagram import make_grasp_diagram

    grasp = make_grasp_diagram(config, source)
    simulator = Simulator(grasp.diagram)
    generator = RandomGenerator(seed)
    records = []
    for trial in range(trials):
        draw = draw_trial(generator, ranges)
        record = run_trial(grasp, simulator, policy, draw, ranges.episode_time_s,
                           seed * 100003 + trial)
        record["trial"] = trial
        records.append(record)
        out(f"trial {trial + 1}/{trials}: lift {'ok' if record['lift_success'] else 'no'}, "
            f"shake {'ok' if record['shake_success'] else 'no'}")
    lifts = sum(r["lift_success"] for r in records)
    shakes = sum(r["shake_success"] for r in records)
    return {"object": source.name, "policy": policy.name, "condition": "static",
            "trials": trials, "seed": seed,
            "lift_success_rate": lifts / trials if trials else 0.0,
            "shake_success_rate": shakes / trials if trials else 0.0,
            "lift_ci95": list(wilson_interval(lifts, trials)),
            "shake_ci95": list(wilson_interval(shakes, trials)),
            "ranges": {"palm_start_offset_m": list(ranges.palm_start_offset_m),
                       "palm_across_m": ranges.palm_across_m,
                       "palm_height_m": ranges.palm_height_m, "yaw_rad": [-math.pi, math.pi],
                       "mass_scale": list(ranges.mass_scale),
                       "episode_time_s": ranges.episode_time_s},
            "per_trial": records}
