"""Runs a fixed sequence of basis actions on the grasping diagram and reports what happened.

A sequence is written `name:seconds,name:seconds,...`, for example
`approach:1.5,close:0.8,lift:1.0,hold:1.0`.
"""

import time
from dataclasses import dataclass, field

import numpy as np
from pydrake.systems.analysis import Simulator

from grasp import actions, contacts
from grasp.diagram import GraspDiagram
from grasp.episode import play, sample_grid
from grasp.reward import TERM_NAMES

# The scripted grasp: it knows where the object is (approach), closes, lifts and holds.
SCRIPTED_GRASP = "approach:1.5,close:0.8,lift:1.0,hold:1.0"


class SequenceError(ValueError):
    """An action sequence that cannot be read."""


def parse_action_sequence(text: str):
    """[(action name, seconds), ...] from 'name:seconds,...'; raises SequenceError."""
    steps = []
    for item in text.split(","):
        item = item.strip()
        name, sep, seconds = item.partition(":")
        if not sep:
            raise SequenceError(f"--actions item {item!r} is not name:seconds")
        if name not in actions.ACTION_NAMES:
            raise SequenceError(f"--actions: unknown action {name!r}: expected one of "
                                f"{', '.join(actions.ACTION_NAMES)}")
        try:
            duration = float(seconds)
        except ValueError:
            raise SequenceError(f"--actions item {item!r}: {seconds!r} is not a number of "
                                "seconds") from None
        if not np.isfinite(duration) or duration <= 0:
            raise SequenceError(f"--actions item {item!r}: seconds must be positive")
        steps.append((name, duration))
    return steps


@dataclass
class Sample:
    """The grasp at one instant."""

    time_s: float
    step: int  # index into the sequence
    action: str
    object_clearance_m: float  # the object's signed distance to the table: its height above it
    p_PO_m: np.ndarray  # object position in the palm frame
    object_digits: set  # digits with a segment touching the object
    object_segments: set  # hand bodies touching the object
    max_object_depth_m: float
    max_table_depth_m: float
    # How hard each part of the hand (palm, thumb, index, ...) presses on the object: the sum
    # of its contact forces along their normals, N.
    pressing_N: dict = field(default_factory=dict)


@dataclass
class SequenceResult:
    steps: list
    samples: list = field(default_factory=list)
    wall_time_s: float = 0.0
    plant_steps: int = 0
    reward_times: np.ndarray = None  # decision times
    reward_rows: np.ndarray = None  # Rp, Rc, Rq, Rv, Re, R, epsilon at each decision

    @property
    def sim_time_s(self):
        return self.samples[-1].time_s if self.samples else 0.0

    @property
    def steps_per_s(self):
        return self.plant_steps / self.wall_time_s if self.wall_time_s > 0 else float("nan")

    def during(self, step):
        return [s for s in self.samples if s.step == step]


class GraspProbe:
    """Reads a Sample from a diagram context (used at a sampling rate, never per plant step)."""

    def __init__(self, grasp: GraspDiagram):
        self.grasp = grasp
        plant = grasp.plant
        self.hand_bodies = contacts.hand_body_map(plant, grasp.hand_instance)
        self._inspector = grasp.scene_graph.model_inspector()
        self.object_name = grasp.object_body.name()
        diagram = grasp.diagram
        self._state_port = diagram.GetOutputPort("state")
        self._contact_port = diagram.GetOutputPort("contact_results")
        self._object_geometries = plant.GetCollisionGeometriesForBody(grasp.object_body)
        self._table_geometries = plant.GetCollisionGeometriesForBody(
            plant.GetBodyByName("table"))

    def object_clearance(self, context) -> float:
        """The smallest signed distance between the object's and the table's geometry."""
        sg_context = self.grasp.scene_graph.GetMyContextFromRoot(context)
        query = self.grasp.scene_graph.get_query_output_port().Eval(sg_context)
        return min(query.ComputeSignedDistancePairClosestPoints(a, b).distance
                   for a in self._object_geometries for b in self._table_geometries)

    def contacts(self, context):
        return contacts.hand_contacts(self.grasp.plant, self._contact_port.Eval(context),
                                      self.hand_bodies, self._inspector)

    def sample(self, context, step, action):
        state = self._state_port.Eval(context)  # the observer's, cached with the context
        touching = self.contacts(context)
        on_object = [c for c in touching if c.other == self.object_name]
        on_table = [c for c in touching if c.other == "table"]
        return Sample(
            time_s=context.get_time(), step=step, action=action,
            object_clearance_m=self.object_clearance(context), p_PO_m=state[:3].copy(),
            object_digits=contacts.digits_touching(touching, self.object_name),
            object_segments={c.segment for c in on_object},
            max_object_depth_m=max([c.depth_m for c in on_object], default=0.0),
            max_table_depth_m=max([c.depth_m for c in on_table], default=0.0),
            pressing_N=contacts.normal_force_by_part(on_object))


def run_sequence(grasp: GraspDiagram, steps, sample_period_s=0.02, recorder=None,
                 simulator=None) -> SequenceResult:
    """Runs the steps from the diagram's default context; samples the grasp as it goes."""
    if simulator is None:
        simulator = Simulator(grasp.diagram)
    context = simulator.get_mutable_context()
    probe = GraspProbe(grasp)
    result = SequenceResult(steps=list(steps))
    simulator.Initialize()
    if recorder is not None:
        recorder.start()
    start = time.perf_counter()
    t0 = context.get_time()
    probe_times = sample_grid(result.steps, sample_period_s, t0)
    decisions = decision_times(t0, t0 + sum(d for _, d in result.steps),
                               grasp.config.decision_period_s)
    # Where to stop, and whether the probe samples and the reward is read there: the probe's
    # own times kept as they are, a decision within 1e-9 of one read at it.
    stops = {t: [True, False] for t in probe_times}
    for d in decisions:
        near = min(probe_times, key=lambda s: abs(s - d), default=None)
        if near is not None and abs(near - d) <= 1e-9:
            stops[near][1] = True
        else:
            stops[d] = [False, True]
    reward_times, reward_rows = [], []
    outputs = grasp.diagram.GetOutputPort
    for index, name, t in play(simulator, result.steps, sorted(stops)):
        probed, decided = stops[t]
        if probed:
            result.samples.append(probe.sample(context, index, name))
        if decided:
            reward_times.append(t)
            reward_rows.append(np.concatenate([outputs(port).Eval(context) for port in
                                               ("reward_terms", "reward", "epsilon")]))
    result.wall_time_s = time.perf_counter() - start
    result.plant_steps = int(round(context.get_time() / grasp.config.plant.time_step))
    result.reward_times = np.array(reward_times)
    result.reward_rows = np.array(reward_rows).reshape(-1, len(TERM_NAMES) + 2)
    return result


def decision_times(t0, t_end, period_s):
    """The decisions' times after t0 up to t_end: t0 + k·period_s, k = 1, 2, ..."""
    count = int(np.floor((t_end - t0) / period_s + 1e-9))
    return [t0 + k * period_s for k in range(1, count + 1)]


def held_grasp_summary(result):
    """Figures of the last step (the hold): height, slip in the palm, digits, penetration."""
    last = len(result.steps) - 1
    hold = result.during(last)
    digits = set.intersection(*[s.object_digits for s in hold]) if hold else set()
    clearance = min((s.object_clearance_m for s in hold), default=0.0)
    return {
        "clearance_m": clearance,
        "slip_m": float(np.linalg.norm(hold[-1].p_PO_m - hold[0].p_PO_m)) if hold else 0.0,
        "digits": sorted(digits),
        "held": clearance >= contacts.MIN_CLEARANCE_M and contacts.holds(digits),
        "max_object_depth_m": max(s.max_object_depth_m for s in result.samples),
        "max_table_depth_m": max(s.max_table_depth_m for s in result.samples),
        "hold_object_depth_m": max((s.max_object_depth_m for s in hold), default=0.0),
        # The mean through the hold of how hard each part presses on the object (N).
        "pressing_N": {part: float(np.mean([s.pressing_N.get(part, 0.0) for s in hold]))
                       for part in contacts.HAND_PARTS} if hold else {},
    }


def describe(result: SequenceResult) -> str:
    """Lines a person reads: at the end of each step, the object's height and what touches it."""
    lines = []
    for index, (name, _) in enumerate(result.steps):
        samples = [s for s in result.samples if s.step == index]
        if not samples:
            continue
        s = samples[-1]
        segments = ", ".join(sorted(s.object_segments)) or "nothing"
        height_cm = round(100 * s.object_clearance_m, 1) + 0.0  # no "-0.0"
        lines.append(f"{index + 1}. {name:9s} until t = {s.time_s:5.2f} s: object "
                     f"{height_cm:5.1f} cm above the table; touching it: {segments}")
    if result.reward_rows is not None and len(result.reward_rows):
        t_end = 0.0
        lines.append("reward per step (sum over its decisions): "
                     + "  ".join(f"{n:>7s}" for n in TERM_NAMES + ("R", "max eps")))
        for index, (name, duration) in enumerate(result.steps):
            t_start, t_end = t_end, t_end + duration
            rows = result.reward_rows[(result.reward_times > t_start + 1e-9)
                                      & (result.reward_times <= t_end + 1e-9)]
            if len(rows):
                sums = rows[:, :6].sum(axis=0)
                lines.append(f"   {index + 1}. {name:9s} " + "  ".join(f"{v:7.3f}" for v in sums)
                             + f"  {rows[:, 6].max():7.4f}")
    if result.samples:
        last = result.samples[-1]
        pressing = ", ".join(f"{part} {last.pressing_N[part]:.2f}" for part in contacts.HAND_PARTS
                             if part in last.pressing_N)
        lines.append(f"pressing on the object at t = {last.time_s:.2f} s (normal force, N): "
                     f"{pressing or 'nothing'}")
    deepest = max((max(s.max_object_depth_m, s.max_table_depth_m) for s in result.samples),
                  default=0.0)
    lines.append(f"deepest hand penetration {1000 * deepest:.2f} mm; {result.plant_steps} plant "
                 f"steps in {result.wall_time_s:.2f} s ({result.steps_per_s:,.0f} steps/s)")
    return "\n".join(lines)
