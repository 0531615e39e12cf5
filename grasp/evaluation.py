"""Judging a grasp: lift the object clear of the table, then push it along ±x, ±y, ±z.

After a policy's episode the hand keeps its last finger targets and the palm lifts; the pose
of the object in the palm at the end of the lift is the reference. The lift succeeds when the
object is then clear of the table and held by the thumb and at least one other digit. The
shake succeeds when, through a push of (10 m/s² × its mass) along +x, −x, +y, −y, +z, −z in
turn, the object stays within 2 cm and 15° of that reference and the thumb and another digit
keep touching it.

Beside it, the field's standard test, in the style of DexGraspBench's simulation test: from
the same lifted grasp (the context saved at the reference, restored before each direction),
with gravity off on the object, a force of (10 m/s² × its mass) along each of the six
directions as six separate trials of 2 s; it succeeds when at the end of every one the object
has moved less than 5 cm and turned less than 15° from the reference (DexGraspBench's current
thresholds; its first version allowed 10 cm and any turn). DexGraspBench's hand is fixed in
space; this one is held by its servos, so the motion is measured in the palm's frame.
"""

import collections
import copy
import dataclasses
import functools
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pydrake.math import RollPitchYaw, RotationMatrix
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce
from pydrake.systems.analysis import InitializeParams

from grasp import actions
from grasp.contacts import MIN_CLEARANCE_M, holds
from grasp.episode import DecisionLoop, TableDrive, error_line
from grasp.objects import top_centre_W
from grasp.reward import RQ
from grasp.significance import wilson_interval
from grasp.simulate import GraspProbe
from grasp.state import HALF_TURN, QUARTER_TURNS


@dataclass
class JudgeSettings:
    lift_time_s: float = 1.0
    settle_time_s: float = 0.3
    push_accel_m_per_s2: float = 10.0
    push_time_s: float = 0.5
    max_shift_m: float = 0.02
    max_turn_rad: float = math.radians(15)
    min_clearance_m: float = MIN_CLEARANCE_M
    sample_period_s: float = 0.02
    # The standard test (0 s: not run, as in training's grasp tests).
    standard_push_time_s: float = 2.0
    standard_max_shift_m: float = 0.05
    standard_max_turn_rad: float = math.radians(15)


@dataclass
class Judgement:
    lift_success: bool
    shake_success: bool
    clearance_after_lift_m: float
    worst_shift_m: float  # the largest through the pushes, which stop at a failure
    worst_turn_rad: float
    digits_after_lift: list
    # The standard test: None when it was not run (a failed lift fails it unrun).
    standard_shake_success: bool | None = None
    standard_shake: list | None = None  # per direction: direction, shift_m, turn_rad, success
    error: str | None = None  # why the simulation failed in the pushes (the shake failed)


PUSH_DIRECTIONS = ((1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1))


def _object_in_palm(grasp, context):
    """p_PO (the centre of mass) and R_PO, from the diagram's state."""
    state = grasp.diagram.GetOutputPort("state").Eval(context)
    return state[:3].copy(), RollPitchYaw(state[6:9]).ToRotationMatrix()


def _pose_change(grasp, context, p_ref, R_ref):
    """How far the object has moved (m) and turned (rad) in the palm from a reference. An
    object whose turn the state reads modulo a half turn (or a quarter) may read a half turn
    (or a quarter) apart at the two times: the smallest turn is the one it made."""
    p, R = _object_in_palm(grasp, context)
    turned = R_ref.inverse() @ R
    turn = RotationMatrix(turned).ToAngleAxis().angle()
    if grasp.object_half_turn:
        turn = min(turn, RotationMatrix(turned @ HALF_TURN).ToAngleAxis().angle())
    if grasp.object_quarter_turn:
        turn = min([turn] + [RotationMatrix(turned @ q).ToAngleAxis().angle()
                             for q in QUARTER_TURNS])
    return float(np.linalg.norm(p - p_ref)), float(turn)


def _push_on_object(grasp, force_W):
    push = ExternallyAppliedSpatialForce()
    push.body_index = grasp.object_body.index()
    push.p_BoBq_B = grasp.object_body.default_com()
    push.F_Bq_W = SpatialForce(tau=[0, 0, 0], f=np.asarray(force_W, dtype=float))
    return push


def standard_shake(grasp, simulator, saved, settings: JudgeSettings) -> list:
    """The field's standard test from the lifted grasp `saved` (a context): per direction,
    restored, gravity cancelled on the object, pushed for `standard_push_time_s`; returns
    one record per direction."""
    context = simulator.get_mutable_context()
    force_port = grasp.diagram.GetInputPort("external_forces")
    plant_context = grasp.plant.GetMyContextFromRoot(saved)
    mass = grasp.object_body.get_mass(plant_context)
    weight_W = mass * grasp.plant.gravity_field().gravity_vector()
    p_ref, R_ref = _object_in_palm(grasp, saved)
    quiet = InitializeParams(suppress_initialization_events=True)
    results = []
    for direction in PUSH_DIRECTIONS:
        context.SetTimeStateAndParametersFrom(saved)
        push = settings.push_accel_m_per_s2 * mass * np.array(direction, dtype=float)
        force_port.FixValue(context, [_push_on_object(grasp, push - weight_W)])
        simulator.Initialize(quiet)
        simulator.AdvanceTo(context.get_time() + settings.standard_push_time_s)
        shift, turn = _pose_change(grasp, context, p_ref, R_ref)
        results.append({"direction": list(direction), "shift_m": shift, "turn_rad": turn,
                        "success": shift < settings.standard_max_shift_m
                        and turn < settings.standard_max_turn_rad})
    force_port.FixValue(context, [])
    return results


def fix_action(grasp):
    """How the judge drives a diagram whose `action` is an input: it fixes the input."""
    port = grasp.diagram.GetInputPort("action")
    return lambda context, action: port.FixValue(context, [float(action)])


def judge_grasp(grasp, simulator, settings: JudgeSettings = JudgeSettings(),
                set_action=None) -> Judgement:
    """Runs the lift and the pushes from the simulator's current context. `set_action(context,
    index)` drives the hand (by default through the diagram's `action` input)."""
    context = simulator.get_mutable_context()
    diagram = grasp.diagram
    set_action = set_action or fix_action(grasp)
    force_port = diagram.GetInputPort("external_forces")
    probe = GraspProbe(grasp)
    force_port.FixValue(context, [])
    set_action(context, actions.action_index("lift"))
    simulator.AdvanceTo(context.get_time() + settings.lift_time_s)
    set_action(context, actions.action_index("hold"))
    simulator.AdvanceTo(context.get_time() + settings.settle_time_s)
    sample = probe.sample(context, 0, "hold")
    clearance, digits = sample.object_clearance_m, sorted(sample.object_digits)
    lift_success = clearance >= settings.min_clearance_m and holds(sample.object_digits)
    p_ref, R_ref = _object_in_palm(grasp, context)
    lifted = context.Clone() if lift_success and settings.standard_push_time_s > 0 else None
    mass = grasp.object_body.get_mass(grasp.plant.GetMyContextFromRoot(context))
    worst_shift, worst_turn, shake_success, error = 0.0, 0.0, lift_success, None
    # The pushes stop at the shake's first failure, which no later push can undo: a failed
    # lift runs none (a quarter the time), and a dropped object is not simulated on (a thin
    # one, spinning free, diverged under the discrete step: the thin cylinder pinched).
    try:
        for direction in PUSH_DIRECTIONS if lift_success else ():
            force_port.FixValue(context, [_push_on_object(
                grasp, settings.push_accel_m_per_s2 * mass * np.array(direction, dtype=float))])
            end = context.get_time() + settings.push_time_s
            while shake_success and context.get_time() < end - 1e-9:
                simulator.AdvanceTo(min(end, context.get_time() + settings.sample_period_s))
                shift, turn = _pose_change(grasp, context, p_ref, R_ref)
                worst_shift, worst_turn = max(worst_shift, shift), max(worst_turn, turn)
                touching = probe.sample(context, 0, "hold").object_digits
                shake_success = (shift <= settings.max_shift_m and turn <= settings.max_turn_rad
                                 and holds(touching))
            if not shake_success:
                break
    except RuntimeError as e:  # a simulation that fails in the pushes fails the shake alone
        shake_success, error = False, error_line(e)
    force_port.FixValue(context, [])
    standard = None
    if settings.standard_push_time_s > 0:
        standard = standard_shake(grasp, simulator, lifted, settings) if lifted else []
    return Judgement(lift_success=lift_success, shake_success=shake_success,
                     clearance_after_lift_m=clearance, worst_shift_m=worst_shift,
                     worst_turn_rad=worst_turn, digits_after_lift=digits,
                     standard_shake_success=None if standard is None
                     else bool(standard) and all(d["success"] for d in standard),
                     standard_shake=standard, error=error)


# --- evaluating a policy over seeded trials ---------------------------------------------
SCRIPTED_STEPS = (("approach", 1.5), ("close", 0.8))


class ScriptedPolicy:
    """Approach the object (it knows where it is), close, then hold; never turns the wrist."""

    name = "scripted"

    def reset(self, seed):
        pass

    def act(self, time_s, state, grasped=False):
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

    def act(self, time_s, state, grasped=False):
        return int(self._random() % len(actions.ACTION_NAMES))


class KeepsItsGrasp:
    """A learned policy (its `choose(state)`) whose episode ends at its grasp, as a training
    episode does: from the first decision that earns Rq (epsilon > 0, the object not leaving
    the palm) it keeps the action that made the grasp."""

    def __init__(self):
        self._last = self._kept = None

    def reset(self, seed):
        self._last = self._kept = None

    def act(self, time_s, state, grasped=False):
        if grasped and self._last is not None and self._kept is None:
            self._kept = self._last
        if self._kept is not None:
            return self._kept
        self._last = self.choose(state)
        return self._last


class GreedyPolicy(KeepsItsGrasp):
    """A frozen Q-function: the greedy action at the nearest stored state. It acts and reads
    as it did in training (`trained`: the POLICY_SETTINGS its file's config gives; empty when
    the file keeps none: as the evaluation's config says)."""

    def __init__(self, q, name="learned"):
        super().__init__()
        self.q, self.name = q, name
        self.trained = trained_settings(q)

    # Its choice depends on the decision's time, state and grasp alone: see `replays`.
    replayable = True

    def choose(self, state) -> int:
        return self.q.greedy(state)


def replays(policy, trace, seed) -> bool:
    """Whether `policy` (one whose choices depend on what it is given alone: `replayable`)
    makes every decision of `trace` as recorded (`run_trial`'s, from the trial seeded `seed`).
    If so, its own trial from that draw on that diagram would be that trial, step for step:
    the simulation is the same function of the same actions."""
    if not getattr(policy, "replayable", False):
        return False
    policy.reset(seed)
    try:
        return all(policy.act(time_s, state, grasped) == action
                   for time_s, state, grasped, action in trace)
    except Exception:  # noqa: BLE001: a policy that raises here runs its own trial
        return False


def judged_alike(made: "JudgeSettings", wanted: "JudgeSettings") -> bool:
    """Whether a trial judged by `made` tells what one judged by `wanted` would: the same
    lift and pushes, and the standard test as `made` ran it or not asked for."""
    plain = functools.partial(dataclasses.replace, standard_push_time_s=0.0)
    return plain(made) == plain(wanted) and wanted.standard_push_time_s in (
        0.0, made.standard_push_time_s)


def as_judged(record, judge: "JudgeSettings") -> dict:
    """A trial's record as `judge` (judged_alike with the trial's) would have written it."""
    record = copy.deepcopy(record)
    if judge.standard_push_time_s == 0.0:
        record.update(standard_shake_success=None, standard_shake=None)
    return record


@dataclass(frozen=True)
class PolicySetting:
    """A config value a policy learned under and keeps acting with: how often it decides,
    how its approach moves, how its states read the object."""

    path: str  # in the config, dotted
    says: str  # what the policy does with it, before the value
    unit: str = ""

    def of(self, config):
        value = config
        for part in self.path.split("."):
            value = getattr(value, part)
        return value

    def shown(self, value) -> str:
        text = ("true" if value else "false") if isinstance(value, bool) else \
            (f"({', '.join(f'{v:g}' for v in value)})" if isinstance(value, (list, tuple))
             else f"{value:g}")
        return f"{text} {self.unit}" if self.unit else text


POLICY_SETTINGS = (
    PolicySetting("decision_period_s", "decides every", "s"),
    PolicySetting("controller.approach_speed_m_per_s", "approaches at", "m/s"),
    PolicySetting("controller.grasp_centre_m", "brings an object under the grasp centre at",
                  "m"),
    PolicySetting("scene.elongated_ratio", "reads an object's turn with scene.elongated_ratio"),
    PolicySetting("scene.elongated_half_turn",
                  "reads an elongated object's turn with scene.elongated_half_turn"),
    PolicySetting("scene.symmetric_half_turn",
                  "reads a symmetric object's turn with scene.symmetric_half_turn"),
    PolicySetting("scene.symmetric_quarter_turn",
                  "reads a square object's turn with scene.symmetric_quarter_turn"),
    PolicySetting("controller.turn_clearance_m",
                  "turns its wrist with the palm climbing to controller.turn_clearance_m =", "m"),
    PolicySetting("controller.low_pinch_depth_m",
                  "pinches a rod lying across the fingers with controller.low_pinch_depth_m =",
                  "m"),
    PolicySetting("controller.wide_close_width_m",
                  "closes on a wide object with controller.wide_close_width_m =", "m"),
    PolicySetting("controller.wide_press_m",
                  "lands on a wide object's top with controller.wide_press_m =", "m"),
    PolicySetting("controller.tall_height_m",
                  "brings a tall object nearer the thumb with controller.tall_height_m =", "m"),
    PolicySetting("controller.tall_grasp_centre_m",
                  "brings a tall object under controller.tall_grasp_centre_m =", "m"),
    PolicySetting("controller.tall_finger_speed_rad_per_s",
                  "closes on a tall object with controller.tall_finger_speed_rad_per_s =",
                  "rad/s"),
    PolicySetting("scene.reach_depth_m",
                  "reads an object's reach from its top part with scene.reach_depth_m =", "m"),
    PolicySetting("controller.firm_pinch_width_m",
                  "pinches a thin upright firmly with controller.firm_pinch_width_m =", "m"),
    PolicySetting("controller.rim_pinch_height_m",
                  "pinches a flat ring's rim with controller.rim_pinch_height_m =", "m"),
)


def trained_settings(q) -> dict:
    """{setting path: value} of POLICY_SETTINGS that a Q-function was trained with; empty
    when it keeps no config."""
    text = q.metadata.get("config_yaml")
    return dict(_trained_settings(text)) if text else {}


@functools.lru_cache(maxsize=8)
def _trained_settings(config_yaml):
    # Parsed once per config text: training's validation makes a policy for every trial.
    from grasp.config import GraspConfig, config_from_yaml

    # A file written before an option was trained as the code before it acted: reading every
    # object's turn in its own frame (a ratio of 0) and over the whole circle, the grasp
    # centre under the finger roots, the wrist turned without the palm climbing, a rod lying
    # under the grasp centre (and, by the fields' defaults, a wide object closed and landed
    # on as any other, a tall one brought where any other is).
    before = GraspConfig()
    before.controller.turn_clearance_m = 0.0
    before.controller.low_pinch_depth_m = 0.0
    before.scene.elongated_ratio = 0.0
    before.scene.elongated_half_turn = False
    before.scene.symmetric_half_turn = False
    before.controller.grasp_centre_m = [0.045, 0.0]
    config = config_from_yaml(config_yaml, defaults=before)
    return tuple((s.path, _frozen(s.of(config))) for s in POLICY_SETTINGS)


def _frozen(value):
    """A setting's value, hashable (a list as a tuple), so that values compare and key."""
    return tuple(value) if isinstance(value, list) else value


def _with_value(config, path, value):
    head, _, rest = path.partition(".")
    if rest:
        value = _with_value(getattr(config, head), rest, value)
    return dataclasses.replace(config, **{head: value})


def config_for_policy(config, policy):
    """`config` with the policy's own POLICY_SETTINGS where it has them (a copy; `config` is
    left alone): a policy acts as it learned to, whatever the evaluation's config says."""
    acting = config
    for setting in POLICY_SETTINGS:
        value = getattr(policy, "trained", {}).get(setting.path)
        if value is not None and value != _frozen(setting.of(config)):
            acting = _with_value(acting, setting.path,
                                 list(value) if isinstance(value, tuple) else value)
    return acting


def acting_key(config) -> tuple:
    """The POLICY_SETTINGS of `config`, hashable: diagrams built alike share it."""
    return tuple(_frozen(s.of(config)) for s in POLICY_SETTINGS)


BASELINES = ("scripted", "random", "rules")


def rules_policy(config):
    """The strategy rules of the config alone, untrained: greedy on what they add."""
    from grasp.training import make_qfunction

    return GreedyPolicy(make_qfunction(config), name="rules")


def make_policy(spec: str, config=None):
    """A baseline by name (`scripted`, `random`, `rules`: the config's strategies alone) or a
    saved policy, frozen: a Q-function file (greedy) or a deep-RL model (deterministic)."""
    if spec == "scripted":
        return ScriptedPolicy()
    if spec == "random":
        return RandomPolicy()
    if spec == "rules":
        from grasp.config import load_config

        return rules_policy(config or load_config())
    from grasp.actions import ACTION_NAMES
    from grasp.qfunction import QFunction, PolicyFileError
    from grasp.state import STATE_NAMES

    if not Path(spec).exists():
        raise PolicyFileError(f"{spec}: no such policy file; expected {', '.join(BASELINES)} "
                              "or a policy file (.npz from grasp train, model.zip from grasp "
                              "train-sb3)")
    if Path(spec).suffix == ".zip":
        from grasp.deep_rl import DeepRLPolicy

        return DeepRLPolicy.load(spec)
    q = QFunction.load(spec, expect_state_names=STATE_NAMES, expect_action_names=ACTION_NAMES)
    return GreedyPolicy(q, name=str(spec))


def _uniform(generator, low, high):
    return low + (high - low) * generator() / 2.0**32  # mt19937 draws 32-bit integers


CONDITIONS = ("static", "moving")


def check_condition(condition):
    if condition not in CONDITIONS:
        raise ValueError(f"unknown condition {condition!r}; expected one of "
                         f"{', '.join(CONDITIONS)}")


@dataclass
class TrialDraw:
    palm_offset_m: tuple
    yaw_rad: float
    mass_scale: float = 1.0
    friction: float = None  # between the hand and the object; None: the models' own
    direction_rad: float = 0.0  # moving condition: where the object starts, seen from the spot
    speed_m_per_s: float = 0.0  # moving condition: how fast the table carries it


def draw_trial(generator, ranges) -> TrialDraw:
    """One trial's draws, always all of them and in this order (a condition ignores some), so
    that trial k of a seed is the same trial in every condition."""
    base = np.array(ranges.palm_start_from_top_m, dtype=float)
    across, height = ranges.palm_across_m, ranges.palm_height_m
    offset = base + [_uniform(generator, -across, across), _uniform(generator, -across, across),
                     _uniform(generator, -height, height)]
    return TrialDraw(palm_offset_m=tuple(offset),
                     yaw_rad=_uniform(generator, -math.pi, math.pi),
                     mass_scale=_uniform(generator, *ranges.mass_scale),
                     friction=_uniform(generator, *ranges.friction),
                     direction_rad=_uniform(generator, -math.pi, math.pi),
                     speed_m_per_s=_uniform(generator, *ranges.moving_speed_m_per_s))


def trial_start(grasp, draw: TrialDraw, condition, ranges, wrist_rad=0.0, posture="open"):
    """The diagram context a trial (or a training episode) starts from: the object turned,
    weighted and given its friction (and, moving, set off and sliding), the hand at rest at
    the drawn palm start (from the centre of the object's top), its wrist and fingers as
    given."""
    from pydrake.math import RigidTransform
    from pydrake.multibody.math import SpatialVelocity
    from pydrake.multibody.tree import SpatialInertia

    check_condition(condition)
    context = grasp.diagram.CreateDefaultContext()
    plant, body = grasp.plant, grasp.object_body
    plant_context = plant.GetMyMutableContextFromRoot(context)
    X_WB = plant.GetFreeBodyPose(plant_context, body)
    # Turned about the vertical through its own origin, wherever the scene puts it.
    X_WB = RigidTransform(RotationMatrix.MakeZRotation(draw.yaw_rad) @ X_WB.rotation(),
                          X_WB.translation())
    # The palm starts from the object's top as it lies at its place (turned, not yet set off).
    palm_start = top_centre_W(X_WB, grasp.object_corners_B) + draw.palm_offset_m
    if condition == "moving":
        away = ranges.moving_start_distance_m * np.array(
            [math.cos(draw.direction_rad), math.sin(draw.direction_rad), 0.0])
        X_WB = RigidTransform(away) @ X_WB
    plant.SetFreeBodyPose(plant_context, body, X_WB)
    if condition == "moving":
        v = -draw.speed_m_per_s * np.array([math.cos(draw.direction_rad),
                                            math.sin(draw.direction_rad), 0.0])
        plant.SetFreeBodySpatialVelocity(plant_context, body, SpatialVelocity(w=[0, 0, 0], v=v))
    M = body.CalcSpatialInertiaInBodyFrame(plant_context)
    body.SetSpatialInertiaInBodyFrame(plant_context, SpatialInertia(
        M.get_mass() * draw.mass_scale, M.get_com(), M.get_unit_inertia()))
    if draw.friction is not None:
        grasp.set_hand_object_friction(context, draw.friction)
    grasp.set_hand_start(context, palm_start, wrist_rad, posture)
    return context


def run_trial(grasp, simulator, policy, draw: TrialDraw, ranges, seed, condition="static",
              judge_settings=JudgeSettings(), recorder=None, trace=None):
    """One trial: place the object and the hand, run the policy's episode, judge the grasp.
    A trial that fails (a solver error, a non-finite state, a policy that raises) is a failed
    trial whose record says why (`error`); it never stops the evaluation. `trace`, a list when
    given, gets each decision as (time_s, state, grasped, action): what `replays` reads."""
    record = {"condition": condition, "palm_offset_m": list(draw.palm_offset_m),
              "yaw_rad": draw.yaw_rad, "mass_scale": draw.mass_scale,
              "friction": draw.friction}
    if condition == "moving":
        record.update(direction_rad=draw.direction_rad, speed_m_per_s=draw.speed_m_per_s)
    loop = DecisionLoop(grasp, simulator)
    probe = GraspProbe(grasp)
    policy.reset(seed)
    loop.begin(trial_start(grasp, draw, condition, ranges),
               TableDrive.for_condition(condition, draw, ranges.moving_start_distance_m))
    live = loop.context
    if recorder is not None:
        recorder.start()
    steps = int(round(ranges.episode_time_s / loop.dt))
    time_to_grasp, deepest = None, 0.0

    def decide(time_s, state, grasped):
        action = policy.act(time_s, state, grasped)
        if trace is not None:
            trace.append((time_s, state, grasped, action))
        return action

    try:
        action = decide(0.0, loop.state(), False)
        for k in range(1, steps + 1):
            decision = loop.advance(action)
            if time_to_grasp is None and decision.epsilon > 0:
                time_to_grasp = k * loop.dt
            deepest = max(deepest, probe.sample(live, 0, "").max_object_depth_m)
            if k < steps:
                action = decide(k * loop.dt, decision.state, bool(decision.terms[RQ] > 0))
        outputs = grasp.diagram.GetOutputPort
        record.update(epsilon_at_end=float(outputs("epsilon").Eval(live)[0]),
                      segments_in_contact=int(outputs("segments_in_contact").Eval(live)[0]))
        if recorder is not None:  # a recording runs on in time; the standard test rewinds
            judge_settings = dataclasses.replace(judge_settings, standard_push_time_s=0.0)
        verdict = judge_grasp(grasp, simulator, judge_settings)
        record.update(lift_success=verdict.lift_success, shake_success=verdict.shake_success,
                      worst_shift_m=verdict.worst_shift_m, worst_turn_rad=verdict.worst_turn_rad,
                      standard_shake_success=verdict.standard_shake_success,
                      standard_shake=verdict.standard_shake, error=verdict.error)
    except Exception as e:  # noqa: BLE001: whatever a trial raises fails that trial alone
        # It fails the standard test too, where that test was to run.
        standard = judge_settings.standard_push_time_s > 0 and recorder is None
        record.update(lift_success=False, shake_success=False,
                      standard_shake_success=False if standard else None,
                      standard_shake=[] if standard else None, error=error_line(e))
        record.setdefault("epsilon_at_end", 0.0)
        record.setdefault("segments_in_contact", 0)
    finally:
        loop.end()
    record.update(time_to_grasp_s=time_to_grasp, deepest_penetration_m=deepest)
    return record


def record_trial(config, source, policy, seed, html_path, condition="static", trial=0):
    """Trial `trial` of the draws of `seed` simulated again with a meshcat recording of its
    episode, lift and pushes, written to `html_path` as a page that replays offline (the
    standard test, which rewinds, is not run). Returns the trial's record (an evaluation's of
    that draw, but for the standard test), the epsilon at each decision of its episode, and
    the plant steps per wall second it ran at."""
    import time

    from pydrake.systems.analysis import Simulator

    from grasp.diagram import make_grasp_diagram
    from grasp.recording import make_meshcat, recorder_for

    config = config_for_policy(config, policy)
    grasp = make_grasp_diagram(config, source, meshcat=make_meshcat())
    simulator = Simulator(grasp.diagram)
    recorder = recorder_for(grasp)
    draw = trial_draws(seed, trial + 1, config.evaluation)[trial]
    epsilon_port = grasp.diagram.GetOutputPort("epsilon")
    times, epsilon = [], []

    class Traced:
        name = policy.name

        def reset(self, s):
            policy.reset(s)

        def act(self, time_s, state, grasped=False):
            times.append(time_s)
            epsilon.append(float(epsilon_port.Eval(simulator.get_context())[0]))
            return policy.act(time_s, state, grasped)

    start = time.perf_counter()
    record = run_trial(grasp, simulator, Traced(), draw, config.evaluation,
                       trial_seed(seed, trial), condition,
                       judge_settings=judge_settings(config.evaluation), recorder=recorder)
    wall = time.perf_counter() - start
    record["trial"] = trial
    recorder.stop_and_export(html_path)
    rate = simulator.get_context().get_time() / config.plant.time_step / wall
    return record, {"times_s": times, "epsilon": epsilon}, rate


# --- evaluating a policy over seeded trials, in parallel when asked ------------------------
class EvaluationWorld:
    """A worker's world for trials (grasp.workers): one diagram and simulator per object,
    each built the first time a trial needs it, then reused for every policy and trial."""

    def __init__(self, config_yaml: str):
        from grasp.config import config_from_yaml

        self.config = config_from_yaml(config_yaml)
        self.diagrams = {}

    def _diagram(self, source, policy):
        from grasp.diagram import make_grasp_diagram
        from grasp.objects import source_on_this_machine
        from pydrake.systems.analysis import Simulator

        config = config_for_policy(self.config, policy)
        # The diagram decides, approaches and reads the object as the policy does.
        key = (source,) + acting_key(config)
        if key not in self.diagrams:
            grasp = make_grasp_diagram(config, source_on_this_machine(source))
            self.diagrams[key] = (grasp, Simulator(grasp.diagram))
        return key, self.diagrams[key]

    def trials_job(self, job):
        """Trial `trial` (one draw, one seed, one condition) for each of several policies, as
        [(record, the name of the policy whose trial it is, or None)]. A policy that makes
        every decision of a trial already run here, on the same diagram and judged alike, is
        given that trial's record in place of simulating it again: what a policy trained from
        strategy rules and the rules alone do on most draws."""
        source, takers, trial, draw, seed, condition = job
        run, out = [], []  # run: (policy name, diagram key, judge, trace, record) simulated
        for policy, judge in takers:
            key, (grasp, simulator) = self._diagram(source, policy)
            made_by, record = next(((name, as_judged(made, judge))
                                    for name, made_key, made_judge, trace, made in run
                                    if made_key == key and judged_alike(made_judge, judge)
                                    and replays(policy, trace, seed)), (None, None))
            if record is None:
                trace = []
                record = run_trial(grasp, simulator, policy, draw, self.config.evaluation, seed,
                                   condition, judge_settings=judge, trace=trace)
                record["trial"] = trial
                if record["error"] is None:  # a failed trial's trace may stop short
                    run.append((policy.name, key, judge, trace, record))
            out.append((record, made_by))
        return out


def judge_settings(ranges) -> JudgeSettings:
    """The judge of an evaluation with these settings (the standard test's length)."""
    return JudgeSettings(standard_push_time_s=ranges.standard_shake_time_s)


def _evaluation_key(config) -> str:
    """What a pool's worlds must share with an evaluation: its config, whatever its object."""
    from grasp.config import config_to_yaml

    each = copy.deepcopy(config)
    each.scene.object = ""
    return config_to_yaml(each)


def evaluation_pool(config, workers=None, most=None):
    """Workers for evaluations with `config` (on any of its objects, with any policy), to pass
    to `evaluate` as `pool` when there are several: each builds an object's diagram once."""
    from grasp.workers import open_pool

    if workers is None:
        workers = config.evaluation.workers
    pool = open_pool(EvaluationWorld, (_evaluation_key(config),), workers, config.parallel,
                     most=most)
    pool.evaluation_key = _evaluation_key(config)
    return pool


def _pool_or_new(pool, config, workers, trials):
    """The caller's pool, left open; or a new one, closed when the block ends."""
    import contextlib

    if pool is not None:
        return contextlib.nullcontext(pool)
    return evaluation_pool(config, workers, most=trials)


def trial_draws(seed, trials, ranges):
    from pydrake.common import RandomGenerator

    generator = RandomGenerator(seed)
    return [draw_trial(generator, ranges) for _ in range(trials)]


def trial_seed(seed, trial):
    """The seed of trial (or training episode) `trial` of a run seeded `seed`: distinct for
    every trial below 100,003, and within the 32 bits Drake's RandomGenerator takes."""
    return (seed * 100003 + trial) % 2**32


# Evaluation seeds lie below 2^31; the starts training draws come from seeds at or above it,
# so no training episode ever starts from a draw of an evaluation or validation set.
TRAINING_DRAW_SEEDS = 2**31


def training_draw(seed, episode, ranges) -> TrialDraw:
    """The start of training episode `episode`, drawn like a trial's from the ranges."""
    (draw,) = trial_draws(TRAINING_DRAW_SEEDS + trial_seed(seed, episode) % 2**31, 1, ranges)
    return draw


@dataclass(frozen=True)
class Batch:
    """One evaluation's trials: a policy on an object, `trials` seeded draws of `seed`, in one
    condition, judged by `judge` (None: the config's judge)."""
    source: object
    policy: object
    trials: int
    seed: int
    condition: str = "static"
    judge: JudgeSettings | None = None


def evaluate_batches(config, batches, workers=None, pool=None, on_trial=None):
    """The results of several evaluations, in order, each as soon as its trials are in. All
    their trials go to the workers as one stream, so that no worker waits at the end of one
    evaluation for another's last trial; each trial is the same job, and gives the same
    record, as in an evaluation of its own. `on_trial(batch, record, done)` hears of each
    trial as it comes."""
    from grasp.objects import portable_source

    ranges = config.evaluation
    if pool is not None and getattr(pool, "evaluation_key", None) != _evaluation_key(config):
        raise ValueError("evaluate: the pool was opened for another config")
    jobs, owners, shared = [], [], {}
    for b, batch in enumerate(batches):
        check_condition(batch.condition)
        traveling = portable_source(batch.source)
        judge = batch.judge or judge_settings(ranges)
        acting = acting_key(config_for_policy(config, batch.policy))
        replayable = getattr(batch.policy, "replayable", False)
        for k, draw in enumerate(trial_draws(batch.seed, batch.trials, ranges)):
            # Replayable policies' trials of one draw on one diagram go to one job, where a
            # policy that decides as one before it there is not simulated again.
            group = (traveling, batch.seed, k, batch.condition, acting)
            if replayable and group in shared:
                j = shared[group]
                jobs[j][1].append((batch.policy, judge))
                owners[j].append(b)
                continue
            if replayable:
                shared[group] = len(jobs)
            jobs.append((traveling, [(batch.policy, judge)], k, draw, trial_seed(batch.seed, k),
                         batch.condition))
            owners.append([b])
    records = [[] for _ in batches]
    replayed = [collections.Counter() for _ in batches]
    ready = 0  # results go out in the batches' order, each once its trials are in
    with _pool_or_new(pool, config, workers, len(jobs)) as running:
        for owned, out in zip(owners, running.map("trials_job", jobs)):
            for b, (record, made_by) in zip(owned, out):
                records[b].append(record)
                if made_by is not None:
                    replayed[b][made_by] += 1
                if on_trial is not None:
                    on_trial(batches[b], record, len(records[b]))
            while ready < len(batches) and len(records[ready]) == batches[ready].trials:
                batch = batches[ready]
                yield summarize(sorted(records[ready], key=lambda r: r["trial"]),
                                batch.source.name, batch.policy.name, batch.condition,
                                batch.seed, ranges, config_for_policy(config, batch.policy),
                                dict(replayed[ready]))
                ready += 1


def evaluate(config, source, policy, trials, seed, condition="static", workers=None,
             out=print, pool=None, judge: JudgeSettings | None = None):
    """Success rates with Wilson intervals and the per-trial records. Trial k's draws and
    seed depend only on (seed, k): the result is the same with any number of workers and on
    any backend. `pool` (from `evaluation_pool(config)`) runs the trials; without one, this
    evaluation opens its own. `judge`: by default, `judge_settings(config.evaluation)`."""
    def say(batch, record, done):
        note = f" ({record['error']})" if record["error"] else ""
        out(f"  {source.name} {condition} {policy.name}: trial {record['trial']} "
            f"({done} of {trials}) lift "
            f"{'ok' if record['lift_success'] else 'no'}, shake "
            f"{'ok' if record['shake_success'] else 'no'}{note}")

    (result,) = evaluate_batches(config, [Batch(source, policy, trials, seed, condition, judge)],
                                 workers, pool, on_trial=say)
    return result


def evaluate_objects(config, sources, policy, trials, seed, condition="static", workers=None,
                     out=print, pool=None):
    """The same trials (trial k: the same draw and seed) on each object, on one pool and in
    one stream of trials; the results in order, each as `evaluate` gives it."""
    results = []
    for result in evaluate_batches(config, [Batch(source, policy, trials, seed, condition)
                                            for source in sources], workers, pool):
        results.append(result)
        out(f"  {summary_row(result)}")
    return results


def deepest_penetration_m(result) -> float:
    return max((r.get("deepest_penetration_m") or 0.0 for r in result["per_trial"]),
               default=0.0)


# Why a trial failed, read from its record, in the order the trial runs: the episode, the lift,
# then the pushes (which stop at their first failure, so the worst shift and turn are the
# failing sample's).
FAILURES = ("failed with an error", "no finger on it", "no force closure",
            "not held after the lift", "an error in the pushes", "turned in the grip",
            "slid in the grip", "let go in a push")


def failure(record, judge: JudgeSettings = JudgeSettings()):
    """One of FAILURES for a failed trial's record, None for one that held through the shake."""
    if not record["lift_success"]:
        if record.get("error"):
            return "failed with an error"
        if record["epsilon_at_end"] > 0:
            return "not held after the lift"
        return "no force closure" if record["segments_in_contact"] else "no finger on it"
    if record["shake_success"]:
        return None
    if record.get("error"):
        return "an error in the pushes"
    if record["worst_turn_rad"] > judge.max_turn_rad:
        return "turned in the grip"
    if record["worst_shift_m"] > judge.max_shift_m:
        return "slid in the grip"
    return "let go in a push"  # the object no longer held by the thumb and another digit


def failures(records) -> dict:
    """{reason: trials} over the failed trials, in FAILURES' order."""
    reasons = [failure(r) for r in records]
    return {reason: reasons.count(reason) for reason in FAILURES if reason in reasons}


def failures_text(result) -> str:
    """'3 no force closure, 1 turned in the grip', or '' when every trial held."""
    return ", ".join(f"{n} {reason}" for reason, n in result.get("failures", {}).items())


def summary_row(result) -> str:
    def rate(key):
        low, high = result[f"{key}_ci95"]
        return f"{result[f'{key}_success_rate']:4.0%} ({low:.0%}-{high:.0%})"
    failed = f"  {result['failed_simulations']} failed" if result["failed_simulations"] else ""
    standard = "" if result.get("standard_shake_success_rate") is None else \
        f"standard {rate('standard_shake'):15s} "
    return (f"{result['object']:14s} lift {rate('lift'):15s} shake {rate('shake'):15s} "
            f"{standard}deepest {1000 * deepest_penetration_m(result):4.1f} mm{failed}")


def summary_table(results) -> str:
    """A text table of per-object results, and their mean."""
    standard = any(r.get("standard_shake_success_rate") is not None for r in results)
    lines = [f"{'object':14s} {'lift (95%)':20s} {'shake (95%)':21s} "
             f"{'standard shake (95%)':24s}penetration" if standard else
             f"{'object':14s} {'lift (95%)':20s} {'shake (95%)':21s} penetration"]
    lines += [summary_row(r) for r in results]
    if results:
        lift = sum(r["lift_success_rate"] for r in results) / len(results)
        shake = sum(r["shake_success_rate"] for r in results) / len(results)
        judged = [r["standard_shake_success_rate"] for r in results
                  if r.get("standard_shake_success_rate") is not None]
        mean_standard = f"standard {np.mean(judged):4.0%}{'':11s} " if standard else ""
        lines.append(f"{'mean':14s} lift {lift:4.0%}{'':11s} shake {shake:4.0%}{'':11s} "
                     f"{mean_standard}deepest "
                     f"{1000 * max(deepest_penetration_m(r) for r in results):4.1f} mm")
    why = [f"  {r['object']:14s} {failures_text(r)}" for r in results if r.get("failures")]
    if why:
        lines += ["why the failed trials failed:"] + why
    return "\n".join(lines)


def summarize(records, object_name, policy_name, condition, seed, ranges, acting,
              replayed_from=None):
    """The evaluation's figures and its trials; `acting`: the config the policy acted with
    (its decision period and approach speed are recorded); `replayed_from`: {policy name:
    how many of the trials were that policy's, decided alike} (`EvaluationWorld.trials_job`)."""
    trials = len(records)
    lifts = sum(r["lift_success"] for r in records)
    shakes = sum(r["shake_success"] for r in records)
    # The standard test, over the trials that ran it (all of an evaluation's; none of a
    # recorded trial's or training's); a failed lift fails it.
    judged = [r["standard_shake_success"] for r in records
              if r.get("standard_shake_success") is not None]
    ranges_out = {"palm_start_from_top_m": list(ranges.palm_start_from_top_m),
                  "palm_across_m": ranges.palm_across_m, "palm_height_m": ranges.palm_height_m,
                  "yaw_rad": [-math.pi, math.pi], "mass_scale": list(ranges.mass_scale),
                  "friction": list(ranges.friction), "episode_time_s": ranges.episode_time_s}
    if condition == "moving":
        ranges_out.update(moving_start_distance_m=ranges.moving_start_distance_m,
                          moving_speed_m_per_s=list(ranges.moving_speed_m_per_s))
    return {"object": object_name, "policy": policy_name, "condition": condition,
            "trials": trials, "seed": seed,
            "lift_success_rate": lifts / trials if trials else 0.0,
            "shake_success_rate": shakes / trials if trials else 0.0,
            "lift_ci95": list(wilson_interval(lifts, trials)),
            "shake_ci95": list(wilson_interval(shakes, trials)),
            "standard_shake_trials": len(judged),
            "standard_shake_success_rate": sum(judged) / len(judged) if judged else None,
            "standard_shake_ci95": list(wilson_interval(sum(judged), len(judged)))
            if judged else None,
            "failed_simulations": sum(1 for r in records if r.get("error")),
            "failures": failures(records),
            "decision_period_s": acting.decision_period_s,
            "approach_speed_m_per_s": acting.controller.approach_speed_m_per_s,
            "grasp_centre_m": list(acting.controller.grasp_centre_m),
            # ... and, for an object this tall at rest or taller, this one instead
            "tall_height_m": acting.controller.tall_height_m,
            "tall_grasp_centre_m": list(acting.controller.tall_grasp_centre_m),
            "tall_finger_speed_rad_per_s": acting.controller.tall_finger_speed_rad_per_s,
            "firm_pinch_width_m": acting.controller.firm_pinch_width_m,
            "rim_pinch_height_m": acting.controller.rim_pinch_height_m,
            "reach_depth_m": acting.scene.reach_depth_m,
            "ranges": ranges_out, "replayed_from": dict(replayed_from or {}),
            "per_trial": records}
