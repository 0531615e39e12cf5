"""Configuration of the grasping diagram: typed dataclasses loaded from YAML.

Every field with a physical unit says it in its name. `load_config` reads a YAML file over the
committed defaults (`grasp/configs/default.yaml`) with `pydrake.common.yaml.yaml_load_typed`,
then checks ranges, so that a bad value stops with a message naming the field.
"""

import difflib
import math
import typing
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml
from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed
from pydrake.multibody.plant import MultibodyPlantConfig

from grasp import hand
from grasp.actions import FINGER_ACTIONS, FIRM_PINCH, WIDE_CLOSE
from grasp.qfunction import KERNEL_READS
from grasp.strategy import StrategyError, parse_rule
from grasp.workers import BACKENDS, split_address

CONFIG_DIR = Path(__file__).resolve().parent / "configs"
DEFAULT_CONFIG = CONFIG_DIR / "default.yaml"
PAPER_CONFIG = CONFIG_DIR / "paper.yaml"  # the learner as the paper has it


GRASP_TESTS = ("none", "lift", "shake")
# Drake's RandomGenerator (mt19937) takes a 32-bit unsigned seed.
SEED_MAX = 2**32 - 1


class ConfigError(ValueError):
    """A configuration value is missing, malformed or out of range."""


def _default_plant():
    # Point contact; scene.hand_contact: hydroelastic runs the plant on hydroelastic_with_fallback
    # (grasp.diagram.plant_config).
    # 'lagged' is Drake's default SAP-family approximation; TAMSI is deprecated.
    return MultibodyPlantConfig(time_step=0.001, contact_model="point",
                                discrete_contact_approximation="lagged")


@dataclass
class GainsConfig:
    """PD(+I) gains of one joint group. kp is in N/m (prismatic) or N·m/rad (revolute).

    The damping is derived from physics, kd = 2 ζ sqrt(kp M), where M is the joint's effective
    inertia (the diagonal of the mass matrix at the start posture), so that each joint is
    damped at the same ratio whatever the size of its link.
    """

    kp: float = 1.0
    damping_ratio: float = 1.0
    ki_per_s: float = 0.0  # integral gain as a multiple of kp: I term = kp * ki_per_s * ∫e dt
    # The most each servo of the group pushes with (N or N·m); 0: the hand model's own
    # (models/hand.sdf: 1.5 N·m a digit joint). A closed grip presses at it, so it sets how
    # hard a grasp squeezes and how deep point contact sinks (README, "How deep it sinks").
    effort_limit: float = 0.0


@dataclass
class ControllerConfig:
    """The basis-action controllers."""

    # Python controllers act at this rate; the plant's implicit PD acts at every step.
    control_period_s: float = 0.02
    palm: GainsConfig = field(default_factory=lambda: GainsConfig(
        kp=3000.0, damping_ratio=1.0, ki_per_s=4.0))
    wrist: GainsConfig = field(default_factory=lambda: GainsConfig(kp=20.0, damping_ratio=1.0))
    finger: GainsConfig = field(default_factory=lambda: GainsConfig(kp=3.0, damping_ratio=1.0))
    # The thumb opposes all four fingers in a wrap: at the fingers' gains the four closing on
    # a can's far side pushed it past the thumb toward the wrist (README, "How hard it grips").
    thumb: GainsConfig = field(default_factory=lambda: GainsConfig(kp=8.0, damping_ratio=1.0))
    palm_speed_m_per_s: float = 0.12
    wrist_speed_rad_per_s: float = 1.5
    finger_speed_rad_per_s: float = 3.0
    # The thumb's joints move faster, so that closing it meets the object as the fingers do
    # and stops them sweeping it toward the wrist.
    thumb_speed_rad_per_s: float = 6.0
    # The approach puts the object's centre under the grasp centre and the palm face this far
    # above the object's top.
    approach_clearance_m: float = 0.004
    # Beyond this horizontal distance from the object the approach moves at a safe height.
    approach_align_tolerance_m: float = 0.01
    approach_safe_height_m: float = 0.03
    # The approach's own speed (the learner alone's: `demo.alone_approach_speed_m_per_s`).
    approach_speed_m_per_s: float = 0.12
    # While the wrist turns with the object's centre of mass beside the palm (outside its
    # face), the palm climbs (at palm_speed_m_per_s) until its face is this far above the
    # object's top, so that the open thumb, hanging 3 cm below it, does not sweep the object
    # (0: the turn never moves the palm).
    turn_clearance_m: float = 0.045
    # An object that reaches less than this from its centre of mass along both of the palm's
    # axes (a pen standing: e_PO_x, e_PO_y) is brought under the pinch point, between the
    # thumb's and the index's tips, rather than the grasp centre (0: never).
    narrow_reach_m: float = 0.018
    # A thin object lying across the fingers (reaching less than narrow_reach_m across its
    # footprint's long axis, that axis along the palm's y: a rod) is brought under the pinch
    # point too, the palm stopping this far above its centre of mass rather than on its top,
    # where the fingertips met the table (0: neither; README, "Basis actions").
    low_pinch_depth_m: float = 0.05
    # Where the thumb's and the index's distal segments come closest in the pinch posture, in
    # the palm frame (x toward the finger roots, y toward the little finger; a test checks it
    # against the hand's kinematics): a narrow upright is brought under it. Under the grasp
    # centre the closing fingers met a 2.4 cm cylinder's top and pushed it over toward the
    # wrist, and a pinch there closed beside it.
    pinch_point_m: list[float] = field(default_factory=lambda: [0.0355, -0.037])
    # Where the approach brings the object's centre of mass, 3 cm out of the palm's face, in
    # the palm frame (x, y; the finger roots lie at x = 4.5 cm): under the fingers' proximal
    # segments, so that they close around its far side and the thumb meets its near side.
    # Under the finger roots (x 4.5 cm) the closing fingertips swept a small cube toward the
    # wrist and held a box face-on on a line of three contacts (README, "The test set").
    grasp_centre_m: list[float] = field(default_factory=lambda: [0.06, 0.0])
    # An object at least this wide across its footprint's least width at rest (a large ball,
    # a large cube, a tin) is closed on with the `close_wide` posture's joints over the close
    # posture's: a thumb that reaches down the object's near side, where the close posture's
    # curls onto its top (0: never; README, "The test set").
    wide_close_width_m: float = 0.0  # default.yaml: 0.075, with its posture
    # ... and its palm lands this much lower, pressed on the object's top by its servo: the
    # palm above, the fingers and the thumb then hold it together, where fingers and thumb
    # alone let a push turn a ball out (0: landed on as any object; with wide_close_width_m 0
    # no object is wide; README, "The test set").
    wide_press_m: float = 0.0  # default.yaml: 0.011
    # An object at least this tall at rest (a tall can, a bottle, a carton) is brought under
    # `tall_grasp_centre_m` instead, 1 cm nearer the thumb: there the closing digits' pushes
    # on a can 6.8 cm across balance, and it stands, where under the grasp centre they lean
    # it over on the table, their push's lever its height, and it drops out in the lift
    # (0: never; README, "The test set").
    tall_height_m: float = 0.0  # default.yaml: 0.125
    tall_grasp_centre_m: list[float] = field(default_factory=lambda: [0.05, 0.0])
    # ... and `close` drives the four fingers at this speed on it, a narrow upright (a pen, a
    # bottle read by its neck: within a square 2 narrow_reach_m on a side) excepted: the
    # thumb, at its own, hooks the near rim first and the fingers then take the far side
    # without leaning it over (0: finger_speed_rad_per_s, as any object; README, "The test
    # set").
    tall_finger_speed_rad_per_s: float = 0.0  # default.yaml: 1.5
    # An object whose footprint at rest is no wider than this in any direction (a pen, a thin
    # cylinder standing) is pinched with the `pinch_firm` posture's joints over the pinch
    # posture's: their targets lie past each other, so the tips squeeze what lies between.
    # The pinch posture's tips meet about 2.5 cm apart: a 2.6 cm cylinder of 350 g slipped
    # out in the lift, and a pen was never touched (0: never; README, "The test set").
    firm_pinch_width_m: float = 0.0  # default.yaml: 0.045, with its posture
    # A flat ring (objects.flat_ring_radius: a bangle lying) is brought with its rim under the
    # pinch point, the thumb over its hole, the palm's face this far above its centre of mass,
    # and pinched there with the firm pinch's joints, thumb inside and index outside. Landed
    # on as any object, a ring 9.4 cm across was pinched across its middle and knocked away
    # (lifted in 1 of 20 development draws; 0: a ring is approached as any object; README,
    # "The test set").
    rim_pinch_height_m: float = 0.0  # default.yaml: 0.058
    # Finger postures (joint name -> angle in rad) that the finger actions drive toward.
    postures: dict[str, dict[str, float]] = field(default_factory=dict)


HAND_CONTACT_MODELS = ("point", "pads", "hydroelastic")  # scene.hand_contact (diagram.HAND_MODELS)


@dataclass
class SceneConfig:
    """What is on the table and where the hand starts."""

    object: str = "box"  # a shipped object's name, or a path to an SDF file with one free body
    object_xy_m: list[float] = field(default_factory=lambda: [0.0, 0.0])
    object_yaw_rad: float = 0.0
    # Where the palm starts: this far from the centre of the object's top (its collision
    # geometry's bounding box, as it lies at the start), or, when given, at this position in
    # the world.
    palm_start_from_top_m: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.10])
    palm_start_xyz_m: list[float] = field(default_factory=list)
    wrist_start_rad: float = 0.0
    start_posture: str = "open"
    # The arm that carries the hand is not modelled; it holds the hand's own weight.
    hand_gravity: bool = False
    # The hand's contact geometry: "point" (models/hand.sdf: a capsule per phalanx, a box
    # palm with a 5 x 5 grid of pad spheres on its face) or "pads" (models/hand_pads.sdf: the
    # same with pad spheres on each phalanx's palmar side too, several contact points per
    # segment) or "hydroelastic" (models/hand_hydroelastic.sdf:
    # the same capsules and palm as compliant hydroelastic volumes against rigid-hydroelastic
    # objects; the plant runs hydroelastic_with_fallback, the table stays on point contact).
    hand_contact: str = "point"
    # An object whose footprint is at least this many times as long as it is wide has its turn
    # (the state's yaw_HO) read from its long axis, not from the axes its author drew
    # (grasp.state.shape_turn); 0: never (every object's turn read in its model frame).
    elongated_ratio: float = 2.0
    # Such an object's turn read modulo a half turn (yaw_HO within ±π/2) where its footprint
    # is the same turned a half turn about its centre of mass (a rod, not a banana): lying
    # across the fingers either way round is then the same grasp (README, "The state").
    elongated_half_turn: bool = True
    # ... and so is the turn of every object whose footprint is the same turned a half turn
    # (the square box, a can, a ball), elongated or not: held turned a half turn it is held
    # alike, and the hand turns at most a quarter turn to it (README, "The state").
    symmetric_half_turn: bool = True
    # ... and, where the footprint is the same turned a quarter turn as well (a square box, a
    # can, a ball), modulo a quarter turn (yaw_HO within ±π/4): the hand turns at most an
    # eighth of a turn to it. Off: the rules grasp sooner, but the demo trained with it
    # gained the box and lost the tall can (README, "The state").
    symmetric_quarter_turn: bool = False
    # The object's reach across the palm (e_PO_x, e_PO_y), by which the rules and the approach
    # tell a narrow object to pinch, and the footprint the firm pinch reads
    # (controller.firm_pinch_width_m), are those of what of its collision geometry lies
    # within this depth of the object's top at rest, a geometry reaching deeper cut there
    # where that makes it narrower (objects.top_part_corners): a bottle's neck, not its body,
    # and a cone's tip, not its base (0: the whole object; README, "The test set").
    reach_depth_m: float = 0.0  # default.yaml: 0.03


@dataclass
class RewardConfig:
    """R = wp·Rp + wc·Rc + wq·Rq − wv·Rv − we·Re every decision step; the paper's weights."""

    wp: float = 0.1  # per metre of approach toward the grasp centre
    wc: float = 0.5  # per finger segment gained in contact
    wq: float = 1000.0  # times the grasp quality epsilon, when a grasp is achieved
    wv: float = 0.2  # per m/s of object speed
    we: float = 0.001  # per N·m·s (or N·s) of effort, summed over the 24 actuators
    # Rq is withheld while the object moves out of the palm (along +z of P) faster than this:
    # a transient grasp, the object leaving the hand.
    transient_speed_m_per_s: float = 0.005
    friction_pyramid_edges: int = 8


@dataclass
class InitiationState:
    """A start of training: the palm from the centre of the object's top, the wrist and a
    finger posture."""

    palm_offset_m: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.02])
    wrist_rad: float = 0.0
    posture: str = "open"
    object_yaw_rad: float = 0.0  # the object turned about the vertical through its origin


@dataclass
class StrategyRule:
    """"where <condition> prefer <action> by <amount>": added to Q(s, action) wherever the
    condition holds, e.g. where: "p_PO_z < 0.06 and v_PO_z < 0.01", prefer: close, by: 5."""

    where: str = ""
    prefer: str = ""
    by: float = 0.0


def _default_initiation_set():
    # Six starts above the object's top: over its centre, and offset across and in height.
    return [InitiationState([0.0, 0.0, 0.04]), InitiationState([0.03, 0.0, 0.03]),
            InitiationState([-0.03, 0.0, 0.03]), InitiationState([0.0, 0.03, 0.02]),
            InitiationState([0.0, -0.03, 0.02]), InitiationState([0.02, -0.02, 0.06])]


@dataclass
class LearnerConfig:
    """Training: value iteration from the initiation set, then SARSA episodes."""

    exploration: float = 0.1  # ε of ε-greedy
    # An exploratory action is held for this many decisions on average (1: the paper's
    # ε-greedy, one decision): approaching or closing takes many decisions in a row.
    exploration_hold: float = 1.0
    # Training adds c / sqrt(1 + tries) to the value of each action before choosing, so that
    # actions little tried where it is get tried (0: the paper's ε-greedy alone).
    exploration_bonus: float = 0.0
    # Every training episode's first decision explores (a uniform action, held as above), so
    # that every action is tried from the starts (the paper: ε-greedy there too).
    exploring_starts: bool = False
    learning_rate: float = 0.2  # α
    discount: float = 0.9  # γ
    # States are compared after dividing by these scales; h is in those scaled units.
    novelty_threshold: float = 1.0
    # A stored state's learned values speak for states within this distance of it (scaled
    # units, at least h); beyond, the policy follows the strategies alone. Trained on the box,
    # the states of a thin banana lie 2-5 units from any stored one: with no limit the box's
    # "close" reached them and overrode the pinch (banana lift 70%; within 2 units: 100%).
    reach: float = 2.0
    # Values are read from the nearest stored state (1, the paper), or averaged over this many
    # nearest within reach, weighted by a Gaussian of the distance (kernel_width, scaled
    # units) and by how often each action was tried there.
    neighbours: int = 1
    kernel_width: float = 1.0
    # What that average is of (grasp.qfunction, `_kernel_values`): each action's values where
    # it was tried ("values"), or its advantage over the best action tried at the same stored
    # state ("advantages"), so that actions are compared where they were tried together.
    kernel_read: str = "values"
    scale_position_m: float = 0.01
    scale_velocity_m_per_s: float = 0.05
    scale_angle_rad: float = 0.3
    scale_joint_rad: float = 0.2
    # gap_PO_z (the palm's height above the object's top) and e_PO_x, e_PO_y (the object's
    # reach across the palm) for the look-up: 0, not compared (the paper's 29-D state: only the
    # strategy rules read them); a length, compared on that scale, so that it tells one
    # object's states from another's. Measured, neither helped (README, "What learning buys").
    scale_gap_m: float = 0.0
    scale_extent_m: float = 0.0
    value_iteration_depth: int = 2
    episodes: int = 40
    episode_time_s: float = 4.0
    # Episodes of one round act on the same snapshot of Q, in parallel; their updates are then
    # applied in episode order, so the result does not depend on the number of workers.
    episodes_per_round: int = 4
    workers: int = 0  # worker processes or Ray actors (parallel); 0: one per CPU
    checkpoint_every: int = 10
    seed: int = 0
    # At the start and at every checkpoint the frozen greedy policy is tried on this many
    # validation trials (0: none), drawn from the evaluation's ranges with their own seed,
    # the same draws each time; a learning curve in grasps (DIR/validation.jsonl).
    validation_trials: int = 0
    validation_seed: int = 7
    # An episode ends when the object's centre of mass has moved this far across the table
    # from its place in the scene (a sliding object's, where the moving condition carries it).
    knocked_away_m: float = 0.10
    initiation_set: list[InitiationState] = field(default_factory=_default_initiation_set)
    # SARSA episodes start from the initiation set in turn (the paper), or, with `start_draws`,
    # each from a start drawn like an evaluation trial's (palm offset, object yaw, mass,
    # friction: the `evaluation` ranges) with the episode's own seed.
    start_draws: bool = False
    # With `start_draws`, this share of the episodes (spread evenly: every second one at 0.5)
    # starts in the evaluation's moving condition, the object sliding toward the hand at a
    # drawn speed from a drawn direction; the rest at rest. 0: never (the paper's objects lie
    # still).
    moving_share: float = 0.0
    # Credit for the delayed grasp reward. The paper: one-step SARSA targets, replayed in
    # episode order. `replay_backward` replays an episode from its end, so that its last
    # reward reaches its first decision at once; `trace_decay` (λ) takes λ-returns as targets
    # (0: one-step, 1: the whole return).
    replay_backward: bool = False
    trace_decay: float = 0.0
    # The paper pays Rq, and ends the episode, at the first grasp (epsilon > 0, the object not
    # leaving the palm). With "lift" that grasp earns Rq only if it holds: the action that
    # made it goes on briefly, then the hand keeps its finger targets and lifts 6 cm; with
    # "shake" it is also pushed along ±x, ±y, ±z (0.2 s each): the evaluation's test, in brief.
    grasp_test: str = "none"
    # Training may simulate at a coarser plant step than evaluation (0: plant.time_step).
    time_step_s: float = 0.0
    strategies: list[StrategyRule] = field(default_factory=list)


@dataclass
class EvaluationConfig:
    """What each evaluation trial draws (the ranges are printed with every result)."""

    # The palm's start, from the centre of the object's top as it lies at the start (its
    # collision geometry's bounding box); then drawn around it, ± across and in height.
    palm_start_from_top_m: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.04])
    palm_across_m: float = 0.03  # ± on x and y
    palm_height_m: float = 0.02  # ± on z
    mass_scale: list[float] = field(default_factory=lambda: [0.7, 1.5])
    # The friction coefficient between the hand's skin and the object, as the plant combines
    # them (the object's own coefficient is set to give it; its friction on the table follows).
    friction: list[float] = field(default_factory=lambda: [0.5, 1.0])
    episode_time_s: float = 4.0
    # The moving condition: the object starts this far from its place in the scene (under the
    # palm's start, give or take the drawn offset), in a drawn direction, and the table carries
    # it back toward that place at a drawn speed until the hand first touches it (or it has
    # gone twice that far); then it slides free.
    moving_start_distance_m: float = 0.08
    moving_speed_m_per_s: list[float] = field(default_factory=lambda: [0.1, 0.3])
    # The field's standard test after the judge (grasp.evaluation): from the lifted grasp,
    # gravity off, a push along each axis for this long; 0 skips it (2 s more than doubles a
    # trial's time).
    standard_shake_time_s: float = 2.0
    # Trials run on this many workers (parallel; 0: one per CPU); results do not depend on it.
    workers: int = 0


# The policies `grasp demo` evaluates side by side, in its tables' order.
DEMO_POLICIES = ("learned", "learned-alone", "rules", "scripted", "random")


@dataclass
class DemoConfig:
    """`grasp demo`: train on one object, then evaluate the frozen policy and the baselines."""

    train_object: str = "box"
    objects: list[str] = field(default_factory=lambda: ["box", "mug", "banana"])
    conditions: list[str] = field(default_factory=lambda: ["static", "moving"])
    # Trials per object and condition: every policy at rest, and moving the policies of
    # `moving_target_policies`; the others, moving, `moving_trials`.
    trials: int = 20
    moving_trials: int = 5
    # The policies with a target on the moving condition: the learned policy's success rates,
    # and the rules, which it must beat on the pooled paired draws (each cell of a target
    # comparison gets every draw, never the few of `moving_trials`).
    moving_target_policies: list[str] = field(default_factory=lambda: ["learned", "rules"])
    seed: int = 1
    # The test set (objects never trained on, loaded as a user's files are): the learned and
    # the scripted policy, at rest, this many trials per object (0: skipped). `test_set`
    # names its objects (names or SDF paths); empty: every object of models/test_set.
    test_set: list[str] = field(default_factory=list)
    test_set_trials: int = 10
    # The field's standard test (evaluation.standard_shake_time_s) runs at rest for these
    # policies, the ones whose figure the results give beside the judge's; on the test set
    # only if `test_set_standard_test` (its targets are the lift, the shake and the depth).
    # Each costs more than the trial it follows (about 4 s of a core against 2.5).
    standard_test_policies: list[str] = field(default_factory=lambda: ["learned", "scripted"])
    test_set_standard_test: bool = False
    # The learner alone (`learned-alone`, no strategy rules) decides every
    # `alone_decision_period_s` (0: `decision_period_s`, the paper's form) and trains for
    # `alone_episodes` (0: `learner.episodes`). Decided every 0.5 s, `approach` and `close`
    # each bring the hand most of the way in one decision, and the grasp lies a few
    # decisions from the start instead of twenty (README, "What learning buys"). 1,400
    # episodes train in 5-6 minutes, inside the 8 asked of it; over two learner seeds they
    # grasped more of the development draws than 1,000 (README, "Then the learner alone
    # trained longer").
    alone_decision_period_s: float = 0.5
    alone_episodes: int = 1400
    # Its `approach` moves at this speed (0: `controller.approach_speed_m_per_s`): at 0.27 m/s
    # one 0.5 s decision lands the palm from anywhere in the evaluation's starts, where at
    # 0.12 m/s it leaves the palm in mid-air and the next decision may close there. A policy
    # file acts with the approach it was trained with (grasp.evaluation.config_for_policy).
    alone_approach_speed_m_per_s: float = 0.27


@dataclass
class ParallelConfig:
    """Where training's episodes and trees and evaluation's trials run (grasp/workers.py)."""

    # "processes": worker processes on this machine; "ray": Ray actors, on this machine or a
    # cluster (pip install -e '.[ray]'). Results do not depend on it.
    backend: str = "processes"
    # Ray only: empty starts a Ray instance on this machine for the run; "auto" joins the
    # cluster this machine is part of (`ray start`); HOST:PORT joins the head at that address.
    address: str = ""
    # A job whose worker dies is run again on a new worker this many times before the run
    # stops (at its last checkpoint).
    retries: int = 1


@dataclass
class GraspConfig:
    plant: MultibodyPlantConfig = field(default_factory=_default_plant)
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    scene: SceneConfig = field(default_factory=SceneConfig)
    reward: RewardConfig = field(default_factory=RewardConfig)
    learner: LearnerConfig = field(default_factory=LearnerConfig)
    evaluation: EvaluationConfig = field(default_factory=EvaluationConfig)
    demo: DemoConfig = field(default_factory=DemoConfig)
    parallel: ParallelConfig = field(default_factory=ParallelConfig)
    # The learner chooses one basis action per decision step; rewards and quality are
    # evaluated at the same rate.
    decision_period_s: float = 0.1


def _check_positive(name, value):
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
        raise ConfigError(f"{name} must be a positive number, got {value!r}")


def _check_off_or_positive(name, value, zero_means):
    """A value that 0 turns off (`zero_means` says what 0 does) and is otherwise positive."""
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
        raise ConfigError(f"{name} must be a finite number >= 0 (0: {zero_means}), got "
                          f"{value!r}")


def _first_nan(value, name):
    """The dotted name of the first NaN in a config tree (dataclasses, lists, dicts), or None."""
    if isinstance(value, float):
        return name if math.isnan(value) else None
    if hasattr(value, "__dataclass_fields__"):
        items = ((f"{name}.{k}" if name else k, getattr(value, k))
                 for k in value.__dataclass_fields__)
    elif isinstance(value, dict):
        items = ((f"{name}.{k}", v) for k, v in value.items())
    elif isinstance(value, list):
        items = ((f"{name}[{k}]", v) for k, v in enumerate(value))
    else:
        return None
    for item_name, item in items:
        found = _first_nan(item, item_name)
        if found:
            return found
    return None


def validate(config: GraspConfig) -> GraspConfig:
    """Checks ranges that the YAML schema cannot express; returns the config."""
    nan = _first_nan(config, "")
    if nan:
        raise ConfigError(f"{nan} is not a number (NaN)")
    _check_positive("plant.time_step", config.plant.time_step)
    c = config.controller
    _check_positive("controller.control_period_s", c.control_period_s)
    if c.control_period_s < config.plant.time_step:
        raise ConfigError("controller.control_period_s must be at least plant.time_step, got "
                          f"{c.control_period_s} < {config.plant.time_step}")
    for group in ("palm", "wrist", "finger", "thumb"):
        gains = getattr(c, group)
        _check_positive(f"controller.{group}.kp", gains.kp)
        _check_positive(f"controller.{group}.damping_ratio", gains.damping_ratio)
        if gains.ki_per_s < 0:
            raise ConfigError(f"controller.{group}.ki_per_s must be >= 0, got {gains.ki_per_s}")
        _check_off_or_positive(f"controller.{group}.effort_limit", gains.effort_limit,
                               "the hand model's own")
    for name in ("palm_speed_m_per_s", "wrist_speed_rad_per_s", "finger_speed_rad_per_s",
                 "thumb_speed_rad_per_s", "approach_align_tolerance_m",
                 "approach_speed_m_per_s"):
        _check_positive(f"controller.{name}", getattr(c, name))
    for name in ("pinch_point_m", "grasp_centre_m", "tall_grasp_centre_m"):
        xy = getattr(c, name)
        if len(xy) != 2 or not all(math.isfinite(v) for v in xy):
            raise ConfigError(f"controller.{name} must be two finite numbers (x, y in the palm "
                              f"frame, m), got {xy}")
    zero_means = {"turn_clearance_m": "never", "narrow_reach_m": "never",
                  "low_pinch_depth_m": "never", "wide_close_width_m": "never",
                  "wide_press_m": "landed on as any object", "tall_height_m": "never",
                  "tall_finger_speed_rad_per_s": "finger_speed_rad_per_s",
                  "firm_pinch_width_m": "never", "rim_pinch_height_m": "never"}
    for name, zero in zero_means.items():
        value = getattr(c, name)
        if not (math.isfinite(value) and value >= 0):
            raise ConfigError(f"controller.{name} must be a number >= 0 (0: {zero}), got {value}")
    for name, posture, what in (("wide_close_width_m", WIDE_CLOSE, "close a wide object"),
                                ("firm_pinch_width_m", FIRM_PINCH, "pinch a thin object"),
                                ("rim_pinch_height_m", FIRM_PINCH, "pinch a ring's rim")):
        if getattr(c, name) > 0 and posture not in c.postures:
            raise ConfigError(f"controller.{name} is {getattr(c, name)}, but controller.postures "
                              f"has no posture {posture!r} to {what} with")
    _check_positive("decision_period_s", config.decision_period_s)
    speed = config.demo.alone_approach_speed_m_per_s
    if not (math.isfinite(speed) and speed >= 0):
        raise ConfigError(f"demo.alone_approach_speed_m_per_s must be a number >= 0 (0: "
                          f"controller.approach_speed_m_per_s), got {speed!r}")
    periods = {"decision_period_s": config.decision_period_s}
    if config.demo.alone_decision_period_s != 0:  # 0: the learner alone decides as above
        periods["demo.alone_decision_period_s"] = config.demo.alone_decision_period_s
    for name, period in periods.items():
        if not (math.isfinite(period) and period >= c.control_period_s):
            raise ConfigError(f"{name} must be at least controller.control_period_s "
                              f"({c.control_period_s}), got {period}")
    r = config.reward
    for name in ("wp", "wc", "wq", "wv", "we", "transient_speed_m_per_s"):
        value = getattr(r, name)
        if not (math.isfinite(value) and value >= 0):
            raise ConfigError(f"reward.{name} must be a number >= 0, got {value!r}")
    if r.friction_pyramid_edges < 3:
        raise ConfigError("reward.friction_pyramid_edges must be at least 3, got "
                          f"{r.friction_pyramid_edges}")
    _validate_learner(config)
    _validate_evaluation(config.evaluation)
    _validate_demo(config.demo)
    _validate_parallel(config.parallel)
    if config.learner.validation_trials > 0 and config.learner.validation_seed == config.demo.seed:
        raise ConfigError(f"learner.validation_seed must differ from demo.seed (both "
                          f"{config.demo.seed}): the validation set is never the test's")
    s = config.scene
    for name in ("object_xy_m", "palm_start_xyz_m", "palm_start_from_top_m", "object_yaw_rad",
                 "wrist_start_rad"):
        if not np.all(np.isfinite(getattr(s, name))):
            raise ConfigError(f"scene.{name} must be finite, got {getattr(s, name)}")
    if len(s.object_xy_m) != 2:
        raise ConfigError(f"scene.object_xy_m must have 2 values, got {len(s.object_xy_m)}")
    if len(s.palm_start_xyz_m) not in (0, 3):
        raise ConfigError("scene.palm_start_xyz_m must have 3 values (or none: from the "
                          f"object's top), got {len(s.palm_start_xyz_m)}")
    if len(s.palm_start_from_top_m) != 3:
        raise ConfigError("scene.palm_start_from_top_m must have 3 values, got "
                          f"{len(s.palm_start_from_top_m)}")
    for posture_name, posture in c.postures.items():
        for joint, angle in posture.items():
            if joint not in hand.DIGIT_JOINTS:
                raise ConfigError(f"controller.postures.{posture_name}: unknown finger joint "
                                  f"{joint!r}; expected one of {', '.join(hand.DIGIT_JOINTS)}")
            if not math.isfinite(angle):
                raise ConfigError(f"controller.postures.{posture_name}.{joint} must be a "
                                  f"finite angle, got {angle}")
    for name in FINGER_ACTIONS:  # each finger action drives toward its posture
        if name not in c.postures:
            raise ConfigError(f"controller.postures has no posture {name!r} (the {name} "
                              f"action's); it has {', '.join(sorted(c.postures))}")
    if s.start_posture not in c.postures:
        raise ConfigError(f"scene.start_posture {s.start_posture!r} is not one of the postures "
                          f"{sorted(c.postures)}")
    if s.hand_contact not in HAND_CONTACT_MODELS:
        raise ConfigError(f"scene.hand_contact {s.hand_contact!r}: expected one of "
                          f"{', '.join(HAND_CONTACT_MODELS)}")
    if not (math.isfinite(s.elongated_ratio) and (s.elongated_ratio == 0
                                                  or s.elongated_ratio >= 1)):
        raise ConfigError(f"scene.elongated_ratio must be 0 (never) or a number >= 1, got "
                          f"{s.elongated_ratio!r}")
    if not (math.isfinite(s.reach_depth_m) and s.reach_depth_m >= 0):
        raise ConfigError(f"scene.reach_depth_m must be a number >= 0 (0: the whole object), "
                          f"got {s.reach_depth_m!r}")
    return config


def _validate_learner(config: GraspConfig):
    L = config.learner
    for name in ("exploration", "learning_rate", "discount", "trace_decay", "moving_share"):
        value = getattr(L, name)
        if not (math.isfinite(value) and 0 <= value <= 1):
            raise ConfigError(f"learner.{name} must be in [0, 1], got {value!r}")
    if not (math.isfinite(L.exploration_bonus) and L.exploration_bonus >= 0):
        raise ConfigError(f"learner.exploration_bonus must be a number >= 0, got "
                          f"{L.exploration_bonus!r}")
    if not (math.isfinite(L.exploration_hold) and L.exploration_hold >= 1):
        raise ConfigError(f"learner.exploration_hold must be a number >= 1, got "
                          f"{L.exploration_hold!r}")
    if L.moving_share > 0 and not L.start_draws:
        raise ConfigError(f"learner.moving_share ({L.moving_share}) needs learner.start_draws: "
                          "the initiation set's starts lie still")
    if L.kernel_read not in KERNEL_READS:
        raise ConfigError(f"learner.kernel_read must be one of {', '.join(KERNEL_READS)}, got "
                          f"{L.kernel_read!r}")
    if L.grasp_test not in GRASP_TESTS:
        raise ConfigError(f"learner.grasp_test must be one of {', '.join(GRASP_TESTS)}, got "
                          f"{L.grasp_test!r}")
    if not (L.time_step_s == 0 or (math.isfinite(L.time_step_s) and L.time_step_s > 0)):
        raise ConfigError(f"learner.time_step_s must be 0 (the plant's) or positive, got "
                          f"{L.time_step_s!r}")
    if not L.reach >= L.novelty_threshold:
        raise ConfigError(f"learner.reach must be at least learner.novelty_threshold "
                          f"({L.novelty_threshold}), got {L.reach}")
    for name in ("novelty_threshold", "scale_position_m", "scale_velocity_m_per_s",
                 "scale_angle_rad", "scale_joint_rad", "episode_time_s", "knocked_away_m",
                 "kernel_width"):
        _check_positive(f"learner.{name}", getattr(L, name))
    for name in ("scale_gap_m", "scale_extent_m"):
        if not (math.isfinite(getattr(L, name)) and getattr(L, name) >= 0):
            raise ConfigError(f"learner.{name} must be 0 (not compared) or positive, got "
                              f"{getattr(L, name)!r}")
    for name, low in (("value_iteration_depth", 0), ("episodes", 0), ("episodes_per_round", 1),
                      ("neighbours", 1),
                      ("workers", 0), ("checkpoint_every", 1),
                      ("validation_trials", 0)):
        if getattr(L, name) < low:
            raise ConfigError(f"learner.{name} must be at least {low}, got {getattr(L, name)}")
    for name in ("seed", "validation_seed"):
        check_seed(f"learner.{name}", getattr(L, name))
    if not L.initiation_set:
        raise ConfigError("learner.initiation_set is empty: training needs at least one start")
    for k, start in enumerate(L.initiation_set):
        if len(start.palm_offset_m) != 3:
            raise ConfigError(f"learner.initiation_set[{k}].palm_offset_m must have 3 values")
        if start.posture not in config.controller.postures:
            raise ConfigError(f"learner.initiation_set[{k}].posture {start.posture!r} is not one "
                              f"of {sorted(config.controller.postures)}")
    for k, rule in enumerate(L.strategies):
        try:
            parse_rule(rule.where, rule.prefer, rule.by)
        except StrategyError as e:
            raise ConfigError(f"learner.strategies[{k}]: {e}") from None


def _validate_evaluation(e: EvaluationConfig):
    if len(e.palm_start_from_top_m) != 3:
        raise ConfigError("evaluation.palm_start_from_top_m must have 3 values, got "
                          f"{len(e.palm_start_from_top_m)}")
    for name in ("palm_across_m", "palm_height_m"):
        if not getattr(e, name) >= 0:
            raise ConfigError(f"evaluation.{name} must be >= 0, got {getattr(e, name)}")
    for name in ("episode_time_s", "moving_start_distance_m"):
        _check_positive(f"evaluation.{name}", getattr(e, name))
    _check_off_or_positive("evaluation.standard_shake_time_s", e.standard_shake_time_s,
                           "no standard test")
    for name, top in (("mass_scale", math.inf), ("friction", 2.0),
                      ("moving_speed_m_per_s", math.inf)):
        pair = getattr(e, name)
        if len(pair) != 2 or not (0 < pair[0] <= pair[1] < top):
            raise ConfigError(f"evaluation.{name} must be [low, high] with 0 < low <= high"
                              f"{f' < {top:g}' if math.isfinite(top) else ''}, got {pair}")
    if e.workers < 0:
        raise ConfigError(f"evaluation.workers must be at least 0, got {e.workers}")


def _validate_parallel(p: ParallelConfig):
    if p.backend not in BACKENDS:
        raise ConfigError(f"parallel.backend must be one of {', '.join(BACKENDS)}, got "
                          f"{p.backend!r}")
    if p.address and p.address != "auto" and split_address(p.address) is None:
        raise ConfigError(f"parallel.address must be auto, HOST:PORT or ray://HOST:PORT, got "
                          f"{p.address!r}")
    if p.address and p.backend != "ray":
        raise ConfigError(f"parallel.address {p.address!r} is for the ray backend; "
                          f"parallel.backend is {p.backend!r}")
    if p.retries < 0:
        raise ConfigError(f"parallel.retries must be at least 0, got {p.retries}")
    if p.backend == "ray":
        import importlib.util

        if importlib.util.find_spec("ray") is None:
            raise ConfigError("parallel.backend ray needs Ray, which is not installed: "
                              "pip install -e '.[ray]'")


def _validate_demo(d: DemoConfig):
    for name in ("trials", "moving_trials"):
        if getattr(d, name) < 1:
            raise ConfigError(f"demo.{name} must be at least 1, got {getattr(d, name)}")
    if d.test_set_trials < 0:
        raise ConfigError(f"demo.test_set_trials must be at least 0, got {d.test_set_trials}")
    if d.alone_episodes < 0:
        raise ConfigError(f"demo.alone_episodes must be at least 0, got {d.alone_episodes}")
    if not d.objects:
        raise ConfigError("demo.objects is empty")
    for name in ("standard_test_policies", "moving_target_policies"):
        for policy in getattr(d, name):
            if policy not in DEMO_POLICIES:
                raise ConfigError(f"demo.{name}: unknown policy {policy!r}; "
                                  f"expected some of {', '.join(DEMO_POLICIES)}")
    for condition in d.conditions:
        if condition not in ("static", "moving"):
            raise ConfigError(f"demo.conditions: unknown condition {condition!r}; expected "
                              "static or moving")
    check_seed("demo.seed", d.seed)


def check_seed(name, seed):
    if not 0 <= seed <= SEED_MAX:
        raise ConfigError(f"{name} must be an integer from 0 to {SEED_MAX}, got {seed}")


def config_to_yaml(config: GraspConfig) -> str:
    return yaml_dump_typed(config)


def config_from_yaml(text: str, defaults: GraspConfig | None = None) -> GraspConfig:
    """The config `config_to_yaml` wrote (how a config travels to a worker), validated; a
    field the text lacks (a file written before the field was) takes `defaults`' value."""
    return validate(yaml_load_typed(schema=GraspConfig, data=text,
                                    defaults=GraspConfig() if defaults is None else defaults))


def load_config(path=None) -> GraspConfig:
    """Loads the committed defaults, then the YAML file at `path` over them."""
    config = _load_yaml(DEFAULT_CONFIG, GraspConfig())
    if path is not None:
        config = _load_yaml(Path(path), config)
    return validate(config)


def _load_yaml(path: Path, defaults: GraspConfig) -> GraspConfig:
    if path.is_dir():
        raise ConfigError(f"{path}: is a folder; expected a YAML config file")
    if not path.is_file():
        raise ConfigError(f"{path}: no such config file")
    try:
        empty = yaml.safe_load(path.read_text()) is None
    except yaml.YAMLError:
        empty = False  # yaml_load_typed, below, names the error
    if empty:
        return defaults  # an empty file (or comments only) changes nothing
    try:
        return yaml_load_typed(schema=GraspConfig, filename=str(path), defaults=defaults)
    except (RuntimeError, ValueError, TypeError, yaml.YAMLError) as e:
        # yaml_load_typed reports unknown fields and type errors without the field's name;
        # keep its words, and add the file and the field where we can find it.
        message = " ".join(str(e).split())
        data = _read_yaml_or_none(path)
        unknown = _unknown_field(GraspConfig, data)
        if unknown:
            raise ConfigError(f"{path}: {unknown}") from None
        field_name = _field_with_wrong_type(GraspConfig, data)
        where = f"{field_name}: " if field_name else ""
        raise ConfigError(f"{path}: {where}{message}") from None


def _read_yaml_or_none(path):
    try:
        return yaml.safe_load(path.read_text())
    except yaml.YAMLError:
        return None


def _unknown_field(schema, data, prefix=""):
    """What to say of the first field the schema does not have, with its section and the
    fields the section does have; None when every field is known."""
    if hasattr(schema, "__fields__"):  # a pydrake config class (plant)
        fields = {f.name: f for f in schema.__fields__}
    elif hasattr(schema, "__dataclass_fields__"):
        fields = schema.__dataclass_fields__
    else:
        return None
    if isinstance(data, list):  # a list of dataclasses (the initiation set, the rules)
        for k, item in enumerate(data):
            found = _unknown_field(schema, item, f"{prefix[:-1]}[{k}].")
            if found:
                return found
        return None
    if not isinstance(data, dict):
        return None
    for name, value in data.items():
        spec = fields.get(name)
        if spec is None:
            section = prefix[:-1] or "the top level"
            near = difflib.get_close_matches(str(name), fields, n=1)
            hint = f" (did you mean {prefix}{near[0]}?)" if near else ""
            return (f"unknown field {prefix}{name}{hint}; {section} has "
                    f"{', '.join(sorted(fields))}")
        kind = getattr(spec, "type", None)
        if typing.get_origin(kind) is list:
            kind = typing.get_args(kind)[0]
        found = _unknown_field(kind, value, f"{prefix}{name}.")
        if found:
            return found
    return None


def _field_with_wrong_type(schema, data, prefix=""):
    """The dotted name of the first scalar field whose YAML value does not fit its type."""
    if not isinstance(data, dict) or not hasattr(schema, "__dataclass_fields__"):
        return None
    for name, value in data.items():
        spec = schema.__dataclass_fields__.get(name)
        if spec is None:
            continue
        kind = spec.type
        dotted = f"{prefix}{name}"
        if kind in (float, int):
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                return dotted
        elif kind is bool and not isinstance(value, bool):
            return dotted
        elif hasattr(kind, "__dataclass_fields__"):
            found = _field_with_wrong_type(kind, value, dotted + ".")
            if found:
                return found
    return None
