"""The loops that drive a grasp diagram through time, written once for every caller.

- `DecisionLoop`: one decision period at a time, the way a policy acts (the paper's Δ). A
  training episode (the diagram's own learner chooses), an evaluation trial (a policy outside
  the diagram chooses) and the Gymnasium environment (the agent chooses) all step through it,
  so they read the state, the reward and the episode's end the same way.
- `play`: a fixed sequence of (action, seconds), sampled at given times: `grasp simulate`, the
  tests' scripted grasps and the benchmark.
- `TableDrive`: the moving condition's conveyor, renewed every control period.
"""

import math
from dataclasses import dataclass

import numpy as np
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce

from grasp import actions
from grasp.contacts import combined_friction
from grasp.reward import RQ
from grasp.state import object_motion

# What a failing simulation raises: Drake's solver and geometry errors (RuntimeError), a
# non-finite state (ValueError, from the loop or the learner). The episode ends there; the
# caller decides what a failed episode is worth.
SIMULATION_ERRORS = (RuntimeError, ValueError)
FALL_DROP_M = 0.02  # a centre of mass this far below its start: tipped over, or fallen


def error_line(error: Exception) -> str:
    """An exception as one line for a log: its type and the first line of its message."""
    text = str(error).strip()
    return f"{type(error).__name__}: {text.splitlines()[0] if text else ''}"


def object_lost(learner_config, start_com, com):
    """Why an episode ends with the object out of reach ("knocked away", "fell"), or None:
    its centre of mass pushed across by more than `knocked_away_m`, or dropped."""
    if np.linalg.norm(com[:2] - start_com[:2]) > learner_config.knocked_away_m:
        return "knocked away"
    if com[2] < start_com[2] - FALL_DROP_M:
        return "fell"
    return None


@dataclass
class Decision:
    """What one decision period ended with."""

    state: np.ndarray  # the state (state.STATE_NAMES)
    terms: np.ndarray  # the reward's terms (reward.TERM_NAMES), a copy
    reward: float
    epsilon: float
    end: str = None  # "grasp" (Rq earned), "knocked away", "fell", or None: the episode goes on


class TableDrive:
    """The moving condition's conveyor: a horizontal force on the object, at the middle of its
    base, that cancels the table's friction and holds its velocity at `speed` toward its place
    in the scene (under the palm's start, give or take the drawn start offset), until the hand
    first touches it or it has gone `2 distance`."""

    GAIN_PER_S = 10.0  # velocity feedback; updated every control period

    def __init__(self, grasp, context, draw, distance_m):
        self.grasp = grasp
        plant = grasp.plant
        self._toward = -np.array([math.cos(draw.direction_rad), math.sin(draw.direction_rad)])
        self._speed = draw.speed_m_per_s
        self._limit = 2.0 * distance_m
        plant_context = plant.GetMyContextFromRoot(context)
        self._mass = grasp.object_body.get_mass(plant_context)
        self._gravity = float(np.linalg.norm(plant.gravity_field().gravity_vector()))
        inspector = grasp.scene_graph.get_query_output_port().Eval(
            grasp.scene_graph.GetMyContextFromRoot(context)).inspector()
        table = plant.GetCollisionGeometriesForBody(plant.GetBodyByName("table"))[0]
        self.table_friction = combined_friction(inspector, table, grasp.object_geometries()[0])
        com = grasp.object_body.default_com()
        self._p_BoBq_B = np.array([com[0], com[1], grasp.object_corners_B[:, 2].min()])
        self._start = self._com_motion(context)[0]
        # Where it is carried: its place in the scene, from which an episode tells an object
        # knocked away (not from where it started sliding, 8 cm off).
        self.place_xy = self._start + distance_m * self._toward
        self.driving = True

    @classmethod
    def for_condition(cls, condition, draw, distance_m):
        """How a loop makes the drive of `condition` from its live context (None: static)."""
        if condition != "moving":
            return None
        return lambda grasp, context: cls(grasp, context, draw, distance_m)

    def _com_motion(self, context):
        """The object's centre of mass: horizontal position and velocity."""
        _, p, v = object_motion(self.grasp.diagram.GetOutputPort("object_state").Eval(context),
                                self.grasp.object_body.default_com())
        return p[:2].copy(), v[:2].copy()

    def forces(self, context):
        """The force list for the next control period (empty once the drive has stopped)."""
        if not self.driving:
            return []
        p, v = self._com_motion(context)
        touched = self.grasp.diagram.GetOutputPort("contact_flags").Eval(context).any()
        self.driving = not touched and np.linalg.norm(p - self._start) < self._limit
        if not self.driving:
            return []
        wanted = self._speed * self._toward
        f_xy = self._mass * (self.table_friction * self._gravity * self._toward
                             + self.GAIN_PER_S * (wanted - v))
        push = ExternallyAppliedSpatialForce()
        push.body_index = self.grasp.object_body.index()
        push.p_BoBq_B = self._p_BoBq_B
        push.F_Bq_W = SpatialForce(tau=[0, 0, 0], f=[f_xy[0], f_xy[1], 0.0])
        return [push]


class DecisionLoop:
    """Drives `grasp` (a GraspDiagram) in `simulator`, one decision period at a time.

    `begin(start)` sets the episode's start; each `advance(action)` holds `action` for one
    period (where the diagram carries its own learner, `advance()` lets it choose) and
    returns the `Decision` read at the period's end, the decision there still pending. An
    episode ends at a grasp that earns Rq, or with the object knocked away or fallen
    (`learner.knocked_away_m`, `FALL_DROP_M`); callers that run on past an end (an evaluation
    trial runs its whole episode) may ignore it."""

    def __init__(self, grasp, simulator):
        diagram = grasp.diagram
        self.grasp, self.simulator = grasp, simulator
        self.dt = grasp.config.decision_period_s
        self.control_dt = grasp.config.controller.control_period_s
        self._learner_config = grasp.config.learner  # knocked_away_m
        self._action = diagram.GetInputPort("action") if diagram.HasInputPort("action") else None
        self._forces = diagram.GetInputPort("external_forces")
        self._state = diagram.GetOutputPort("state")
        self._terms = diagram.GetOutputPort("reward_terms")
        self._reward = diagram.GetOutputPort("reward")
        self._epsilon = diagram.GetOutputPort("epsilon")
        self._object = diagram.GetOutputPort("object_state")
        self._p_com = grasp.object_body.default_com()
        self.decisions = 0
        self.drive = self._start_com = None

    @property
    def context(self):
        return self.simulator.get_mutable_context()

    def begin(self, start, drive=None):
        """Sets the simulator to `start` (a context at t = 0) with no applied forces and the
        action 0, and initializes it. `drive(grasp, context)` makes the moving condition's
        TableDrive from the live context (`TableDrive.for_condition`)."""
        live = self.context
        live.SetTimeStateAndParametersFrom(start)
        self._forces.FixValue(live, [])
        self.drive = drive(self.grasp, live) if drive is not None else None
        if self._action is not None:
            self._action.FixValue(live, [0.0])
        self.simulator.Initialize()
        _, self._start_com, _ = object_motion(self._object.Eval(live), self._p_com)
        if self.drive is not None:  # a sliding object is lost away from its place, not its start
            self._start_com[:2] = self.drive.place_xy
        self.decisions = 0

    def state(self) -> np.ndarray:
        """The state now (a copy); ValueError when it is not finite."""
        live = self.context
        state = self._state.Eval(live).copy()
        if not np.all(np.isfinite(state)):
            raise ValueError(f"non-finite state at t = {live.get_time():.3f} s")
        return state

    def advance(self, action=None) -> Decision:
        live = self.context
        if action is not None:
            if self._action is None:
                raise ValueError("DecisionLoop.advance: this diagram's own learner chooses its "
                                 "actions; call advance() with no action")
            self._action.FixValue(live, [float(action)])
        self.decisions += 1
        advance_with_drive(self.simulator, self.decisions * self.dt, self.drive, self._forces,
                           self.control_dt)
        state = self.state()
        terms = self._terms.Eval(live).copy()
        _, com, _ = object_motion(self._object.Eval(live), self._p_com)
        end = "grasp" if terms[RQ] > 0 else object_lost(self._learner_config, self._start_com,
                                                             com)
        return Decision(state=state, terms=terms, reward=float(self._reward.Eval(live)[0]),
                        epsilon=float(self._epsilon.Eval(live)[0]), end=end)

    def end(self):
        """Leaves the diagram with no applied forces (the drive's last one removed)."""
        self._forces.FixValue(self.context, [])


def advance_with_drive(simulator, t_end, drive, force_port, control_dt):
    """Advances to t_end; in the moving condition (a TableDrive) its force is renewed every
    control period."""
    live = simulator.get_mutable_context()
    while live.get_time() < t_end - 1e-9:
        if drive is not None:
            force_port.FixValue(live, drive.forces(live))
            simulator.AdvanceTo(min(t_end, live.get_time() + control_dt))
        else:
            simulator.AdvanceTo(t_end)


def sample_grid(steps, period_s, t0=0.0):
    """Every `period_s` within each (action, seconds) step from its start, and its end."""
    times, t = [], t0
    for _, duration in steps:
        t_end = t + duration
        while t < t_end - 1e-9:
            t = min(t + period_s, t_end)
            times.append(t)
    return times


def play(simulator, steps, sample_times=()):
    """Holds each (action name, seconds) of `steps` in turn from the context's time, through the
    diagram's `action` input; yields (step index, action name, t) after advancing to each of
    `sample_times` (increasing; a time on a boundary belongs to the step that ends there),
    and advances to every step's end."""
    context = simulator.get_mutable_context()
    port = simulator.get_system().GetInputPort("action")
    samples = iter(sample_times)
    sample = next(samples, None)
    t = context.get_time()
    for index, (name, duration) in enumerate(steps):
        port.FixValue(context, [float(actions.action_index(name))])
        t += duration
        while sample is not None and sample <= t:
            simulator.AdvanceTo(sample)
            yield index, name, sample
            sample = next(samples, None)
        if context.get_time() < t - 1e-9:
            simulator.AdvanceTo(t)
