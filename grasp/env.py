"""A Gymnasium environment over the grasping diagram, for the deep-RL libraries people reach for
first (Stable-Baselines3 and the like).

    import gymnasium, grasp.env
    env = gymnasium.make("grasp/Grasp-v0", object="mug", condition="moving")

One step is one decision of the paper's learner: a basis action (`Discrete(15)`, named in
`env.unwrapped.action_names`) held for `decision_period_s`. The observation is the state
(`state_names`: the paper's 29 variables and gap_PO_z), the reward the diagram's `reward` port
(its terms in `info["terms"]`). An episode ends (`terminated`) at a grasp that earns Rq, or with the object
knocked away or fallen, as a training episode does; it is cut off (`truncated`) at
`learner.episode_time_s`. `reset` draws the start as an evaluation trial does (palm offset, yaw,
mass, friction; in the moving condition the object's approach) from the environment's seeded
generator; `options={"draw": TrialDraw(...)}` gives it instead. With `render_mode="html"`,
`render()` returns the episode so far as a self-contained meshcat page.
"""

import copy
from pathlib import Path

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from pydrake.common import RandomGenerator
from pydrake.systems.analysis import Simulator

from grasp.actions import ACTION_NAMES
from grasp.config import GraspConfig, load_config, validate
from grasp.diagram import make_grasp_diagram
from grasp.episode import SIMULATION_ERRORS, DecisionLoop, TableDrive, error_line
from grasp.evaluation import TrialDraw, check_condition, draw_trial, trial_start
from grasp.objects import resolve_object
from grasp.recording import make_meshcat, recorder_for
from grasp.reward import TERM_NAMES
from grasp.state import STATE_NAMES

ENV_ID = "grasp/Grasp-v0"
RESET_OPTIONS = ("condition", "draw")


class GraspEnv(gym.Env):
    """The hand, the object and the table of `config` (a GraspConfig, a YAML file read over the
    defaults, or None for the defaults), on `object` (a name or an SDF path; default the
    config's scene.object), in `condition` ("static" or "moving")."""

    metadata = {"render_modes": ["html"], "render_fps": 10}

    def __init__(self, config=None, object=None, condition="static", render_mode=None):
        if config is None or isinstance(config, (str, Path)):
            config = load_config(config)
        elif isinstance(config, GraspConfig):
            config = copy.deepcopy(config)
        else:
            raise TypeError(f"GraspEnv: config must be a GraspConfig, a YAML file or None, got "
                            f"{type(config).__name__}")
        if object is not None:
            config.scene.object = str(object)
        self.config = validate(config)
        check_condition(condition)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"GraspEnv: render_mode must be None or one of "
                             f"{self.metadata['render_modes']}, got {render_mode!r}")
        self.condition, self.render_mode = condition, render_mode
        self.action_names, self.state_names = ACTION_NAMES, STATE_NAMES
        self.action_space = spaces.Discrete(len(ACTION_NAMES))
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(len(STATE_NAMES),),
                                            dtype=np.float64)
        self.dt = config.decision_period_s
        self.metadata = dict(self.metadata, render_fps=round(1.0 / self.dt))
        self.max_steps = int(round(config.learner.episode_time_s / self.dt))

        meshcat = make_meshcat() if render_mode == "html" else None
        self.grasp = make_grasp_diagram(config, resolve_object(config.scene.object),
                                        meshcat=meshcat)
        self.simulator = Simulator(self.grasp.diagram)
        self.recorder = recorder_for(self.grasp) if meshcat is not None else None
        self.loop = DecisionLoop(self.grasp, self.simulator)
        self._started = False  # step() needs a reset() first
        self._observation = None

    # --- the episode ------------------------------------------------------------------
    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = sorted(set(options) - set(RESET_OPTIONS))
        if unknown:
            raise ValueError(f"GraspEnv.reset: unknown options {unknown}; it takes "
                             f"{', '.join(RESET_OPTIONS)}")
        condition = options.get("condition", self.condition)
        check_condition(condition)
        ranges = self.config.evaluation
        draw = options.get("draw")
        if draw is None:
            # The evaluation's draws, from this environment's seeded generator.
            draw = draw_trial(RandomGenerator(int(self.np_random.integers(2**32))), ranges)
        elif not isinstance(draw, TrialDraw):
            raise TypeError(f"GraspEnv.reset: options['draw'] must be a TrialDraw, got "
                            f"{type(draw).__name__}")
        self.loop.begin(trial_start(self.grasp, draw, condition, ranges),
                        TableDrive.for_condition(condition, draw,
                                                 ranges.moving_start_distance_m))
        self._started = True
        if self.recorder is not None:
            self.recorder.visualizer.DeleteRecording()
            self.recorder.start()
        self._observation = self.loop.state()
        return self._observation.copy(), {"draw": draw, "condition": condition,
                                          "time_s": self.loop.context.get_time()}

    def step(self, action):
        if not self._started:
            raise RuntimeError("GraspEnv.step: call reset() first")
        if not self.action_space.contains(action):
            raise ValueError(f"GraspEnv.step: action must be an integer from 0 to "
                             f"{self.action_space.n - 1}, got {action!r}")
        try:
            decision = self.loop.advance(action)
        except SIMULATION_ERRORS as e:
            # The episode ends there, as a failed training episode does; the last good
            # observation stands.
            return self._observation.copy(), 0.0, True, False, {
                "error": error_line(e),
                "end": "failed", "time_s": self.loop.context.get_time()}
        self._observation = decision.state
        terminated = decision.end is not None
        truncated = not terminated and self.loop.decisions >= self.max_steps
        info = {"terms": dict(zip(TERM_NAMES, map(float, decision.terms))),
                "epsilon": decision.epsilon, "time_s": self.loop.context.get_time(),
                "end": decision.end or ("time limit" if truncated else None)}
        return decision.state.copy(), decision.reward, terminated, truncated, info

    def render(self):
        """The episode so far as a self-contained HTML page (render_mode "html"); None
        otherwise."""
        if self.recorder is None:
            return None
        visualizer = self.recorder.visualizer
        visualizer.StopRecording()
        visualizer.PublishRecording()
        html = self.recorder.meshcat.StaticHtml()
        visualizer.StartRecording(set_transforms_while_recording=False)
        return html

    def close(self):
        self.recorder = None
        self.simulator = None
        self._started = False


if ENV_ID not in gym.registry:
    gym.register(id=ENV_ID, entry_point="grasp.env:GraspEnv")
