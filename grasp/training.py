"""Training: value iteration from the initiation set (Algorithm 1), then SARSA episodes.

Reading of Algorithm 1 (SPEC): from each initiation state, every basis action is tried from the
saved diagram context for one decision step, down to depth n, with Q(s, a) = R + γ v and v the
best value below (at depth 0, max_a Q(s, a) of the current function). The values are assigned,
as the algorithm writes them, into the nearest-neighbour function.

Parallel and exact. Each initiation state's tree is computed against the function as it stood
before value iteration, and the trees are merged in initiation-set order; SARSA episodes run in
rounds that act on one snapshot of Q, and their updates are replayed onto Q in episode order.
So a run gives the same Q whatever the number of workers and the backend (grasp.workers;
serial is one worker), and one seed gives one result. (The garbled original lets each tree
see the previous trees' values; with that reading no parallel run could match the serial
one.)
"""

import copy
import json
import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pydrake.systems.analysis import InitializeParams, Simulator

from grasp.actions import ACTION_NAMES
from grasp.atomic import write_atomically
from grasp.config import (GraspConfig, config_from_yaml, config_to_yaml, load_config,
                          validate)
from grasp.diagram import make_grasp_diagram
from grasp.episode import SIMULATION_ERRORS, DecisionLoop, TableDrive, error_line
from grasp.evaluation import (GreedyPolicy, JudgeSettings, TrialDraw, judge_grasp, replays,
                              run_trial, summarize, training_draw, trial_draws, trial_seed,
                              trial_start)
from grasp.learner import LearnerSystem, LearningSettings
from grasp.objects import ObjectSource, portable_source, resolve_object, source_on_this_machine
from grasp.qfunction import QFunction
from grasp.reward import RQ, TERM_NAMES
from grasp.state import STATE_NAMES
from grasp.strategy import rules_from_config
from grasp.workers import WorkerDied, open_pool



def state_scales(learner_config) -> np.ndarray:
    """Per-dimension scales of the state (STATE_NAMES), from the config's units; infinite for
    a variable the look-up does not read."""
    L = learner_config
    return np.array([L.scale_position_m] * 3 + [L.scale_velocity_m_per_s] * 3
                    + [L.scale_angle_rad] * 3 + [L.scale_joint_rad] * 20
                    + [L.scale_gap_m if L.scale_gap_m > 0 else np.inf]
                    + [L.scale_extent_m if L.scale_extent_m > 0 else np.inf] * 2)


def make_qfunction(config: GraspConfig) -> QFunction:
    L = config.learner
    q = QFunction(STATE_NAMES, ACTION_NAMES, state_scales(L), L.novelty_threshold,
                  reach=L.reach, neighbours=L.neighbours, kernel_width=L.kernel_width,
                  kernel_read=L.kernel_read)
    for rule in rules_from_config(config.learner.strategies):
        q.inject(rule)
    return q


def learning_settings(config: GraspConfig, seed: int, training=True) -> LearningSettings:
    L = config.learner
    return LearningSettings(training=training, exploration=L.exploration,
                            learning_rate=L.learning_rate, discount=L.discount, seed=seed,
                            exploration_hold=L.exploration_hold,
                            exploration_bonus=L.exploration_bonus,
                            exploring_starts=L.exploring_starts)


def episode_condition(moving_share, episode) -> str:
    """The condition drawn training episode `episode` starts in: "moving" for a share
    `moving_share` of the episodes, spread evenly (at 0.5 the odd ones), else "static"."""
    moving = math.floor((episode + 1) * moving_share) > math.floor(episode * moving_share)
    return "moving" if moving else "static"


GRASP_HOLD_S = 0.4  # how long the grasping action goes on before a grasp is tested
# The grasp tests of `learner.grasp_test`: the evaluation's judge in brief (a 6 cm lift; then,
# for "shake", pushes of 0.2 s along each axis).
GRASP_TEST_SETTINGS = {
    "lift": JudgeSettings(lift_time_s=0.5, settle_time_s=0.1, push_time_s=0.0,
                          standard_push_time_s=0.0),
    "shake": JudgeSettings(lift_time_s=0.5, settle_time_s=0.1, push_time_s=0.2,
                           standard_push_time_s=0.0)}
# Validation judges as the evaluation does, but for the standard test (12 s more a trial).
VALIDATION_JUDGE = JudgeSettings(standard_push_time_s=0.0)


@dataclass
class _EpisodeRun:
    """What an episode's decision loop accumulates."""

    end: str = "time limit"
    error: str = None
    rewards: list = field(default_factory=list)  # the reward read at each decision k·Δ, k ≥ 1
    terms_sum: np.ndarray = field(default_factory=lambda: np.zeros(len(TERM_NAMES)))
    max_epsilon: float = 0.0
    tests: int = 0


@dataclass
class EpisodeResult:
    index: int
    start: int
    decisions: list  # (state, action, reward received at that decision or None)
    final_reward: float
    terms: np.ndarray  # the sums of Rp, Rc, Rq, Rv, Re over the episode
    total: float  # the return (undiscounted)
    grasped: bool
    end: str  # grasp, knocked away, fell, time limit
    max_epsilon: float
    wall_s: float
    sim_s: float
    error: str = None  # why the simulation failed (then end is "failed"), or None
    grasp_tests: int = 0  # how many grasps were tested (learner.grasp_test)
    condition: str = "static"  # the condition the episode started in (learner.moving_share)


def at_training_step(config: GraspConfig) -> GraspConfig:
    """The config training simulates with: the plant at `learner.time_step_s` where it is set
    (a copy), else the config itself."""
    if config.learner.time_step_s > 0:
        config = copy.deepcopy(config)
        config.plant.time_step = config.learner.time_step_s
        validate(config)
    return config


class TrainingWorld:
    """The diagrams one process trains with: one driven by the learner, one by fixed actions."""

    def __init__(self, config: GraspConfig, source: ObjectSource = None):
        self.config = config = at_training_step(config)
        source = source or resolve_object(config.scene.object)
        self.learner = LearnerSystem(make_qfunction(config), config.decision_period_s,
                                     learning_settings(config, config.learner.seed))
        self.learner.recording = True
        self.grasp = make_grasp_diagram(config, source, learner=self.learner)
        self.simulator = Simulator(self.grasp.diagram)
        self.fixed = make_grasp_diagram(config, source)
        self.fixed_simulator = Simulator(self.fixed.diagram)
        self.dt = config.decision_period_s

    def episode_draw(self, episode):
        """(draw, condition) of drawn training episode `episode` (`episode_condition`)."""
        L = self.config.learner
        return (training_draw(L.seed, episode, self.config.evaluation),
                episode_condition(L.moving_share, episode))

    def start_context(self, grasp, start_index, episode=None):
        """The context an episode starts from: initiation state `start_index`, or, when
        `episode` is given, that episode's start drawn from the evaluation's ranges, in its
        condition (its drive: `start_drive`)."""
        ranges = self.config.evaluation
        if episode is not None:
            return trial_start(grasp, *self.episode_draw(episode), ranges)
        start = self.config.learner.initiation_set[start_index]
        draw = TrialDraw(palm_offset_m=tuple(start.palm_offset_m), yaw_rad=start.object_yaw_rad)
        return trial_start(grasp, draw, "static", ranges, start.wrist_rad, start.posture)

    def start_drive(self, episode=None):
        """The moving condition's drive of drawn episode `episode`, for `DecisionLoop.begin`
        (None at rest, and for an initiation state)."""
        if episode is None:
            return None
        draw, condition = self.episode_draw(episode)
        return TableDrive.for_condition(condition, draw,
                                        self.config.evaluation.moving_start_distance_m)

    def run_episode(self, q: QFunction, index: int, seed: int, start_index: int,
                    training=True):
        """One episode acting on q: ε-greedy SARSA (it changes q: pass a copy), or frozen and
        greedy (q is left as it is); returns what it did."""
        config, learner = self.config, self.learner
        learner.q = q
        learner.settings = learning_settings(config, seed, training)
        learner.reseed(seed)
        learner.decisions = []
        drawn = index if config.learner.start_draws and training else None
        condition = "static" if drawn is None else episode_condition(
            config.learner.moving_share, drawn)
        loop = DecisionLoop(self.grasp, self.simulator)
        loop.begin(self.start_context(self.grasp, start_index, drawn), self.start_drive(drawn))
        context = loop.context
        steps = int(round(config.learner.episode_time_s / self.dt))
        wall_start = time.perf_counter()
        run = _EpisodeRun()
        try:
            self._advance(loop, steps, run)
        except SIMULATION_ERRORS as e:
            # A failed simulation is logged and its updates discarded; training goes on.
            run.end, run.error = "failed", error_line(e)
        # The reward received at decision k is the one the loop read at k·Δ (a grasp that
        # failed its test earns no Rq there).
        decisions = [(state, action, None if k == 0 else run.rewards[min(k, len(run.rewards)) - 1])
                     for k, (state, action, _) in enumerate(learner.decisions)]
        return EpisodeResult(
            index=index, start=start_index, decisions=decisions,
            final_reward=float(run.rewards[-1]) if run.rewards else 0.0, terms=run.terms_sum,
            total=float(sum(run.rewards)), grasped=run.end == "grasp", end=run.end,
            max_epsilon=float(run.max_epsilon), wall_s=time.perf_counter() - wall_start,
            sim_s=context.get_time(), error=run.error, grasp_tests=run.tests,
            condition=condition)

    def _advance(self, loop, steps, run):
        """The episode's decision steps (the learner in the diagram chooses), into `run`."""
        for _ in range(steps):
            decision = loop.advance()  # the decision at its end is still pending
            run.max_epsilon = max(run.max_epsilon, decision.epsilon)
            terms, reward = decision.terms, decision.reward
            if decision.end == "grasp" and self.config.learner.grasp_test != "none":
                run.tests += 1
                if not self._grasp_holds(loop.context):
                    reward -= self.config.reward.wq * terms[RQ]
                    terms[RQ] = 0.0
                    decision.end = "grasp let go"
            run.terms_sum += terms
            run.rewards.append(reward)
            if decision.end is not None:  # a grasp ends it, as the paper has it, or a loss
                run.end = decision.end
                return

    def _grasp_holds(self, context) -> bool:
        """Whether the grasp made at this decision holds through the config's grasp test. As
        a frozen policy does from its grasp on, the learner keeps the action that made it
        (for `GRASP_HOLD_S`, as the fingers close in); then the hand keeps its finger
        targets and lifts (and, for "shake", is pushed)."""
        grasp, simulator = self.grasp, self.simulator
        self.learner.force_action(context, grasp.diagram.GetOutputPort("action").Eval(context)[0])
        simulator.AdvanceTo(context.get_time() + GRASP_HOLD_S)
        verdict = judge_grasp(grasp, simulator,
                              GRASP_TEST_SETTINGS[self.config.learner.grasp_test],
                              set_action=self.learner.force_action)
        return verdict.shake_success

    def value_iteration(self, q: QFunction, start_index: int, depth: int):
        """Algorithm 1 from one initiation state: [(state, action, value)] in visit order."""
        grasp, simulator = self.fixed, self.fixed_simulator
        context = simulator.get_mutable_context()
        context.SetTimeStateAndParametersFrom(self.start_context(grasp, start_index))
        port = grasp.diagram.GetInputPort("action")
        port.FixValue(context, [0.0])
        simulator.Initialize()
        state_port = grasp.diagram.GetOutputPort("state")
        reward_port = grasp.diagram.GetOutputPort("reward")
        discount = self.config.learner.discount
        samples = []
        quiet = InitializeParams(suppress_initialization_events=True)

        def expand(saved, k, n):
            context.SetTimeStateAndParametersFrom(saved)
            s = state_port.Eval(context).copy()
            if n == 0:
                return float(np.max(q.learned(s)))
            best = -np.inf
            for a in range(len(ACTION_NAMES)):
                context.SetTimeStateAndParametersFrom(saved)  # restore(s)
                port.FixValue(context, [float(a)])
                simulator.Initialize(quiet)
                try:
                    simulator.AdvanceTo((k + 1) * self.dt)
                except SIMULATION_ERRORS:
                    continue  # a branch whose simulation fails has no value to give
                r = reward_port.Eval(context)[0]
                v = expand(context.Clone(), k + 1, n - 1)
                value = r + discount * v
                samples.append((s, a, value))
                best = max(best, value)
            # Every branch failed: the state is worth what the function already says.
            return best if np.isfinite(best) else float(np.max(q.learned(s)))

        expand(context.Clone(), 0, depth)
        return samples

    # The jobs a pool runs (grasp.workers): each takes one picklable tuple.
    def episode_job(self, job):
        # q is the round's snapshot, this episode's own copy (a pool's jobs arrive pickled,
        # as they stood when the round began, in this process as in a worker).
        q, index, seed, start = job
        return self.run_episode(q, index, seed, start)

    def value_iteration_job(self, job):
        q, start, depth = job
        return self.value_iteration(q, start, depth)

    def validation_job(self, job):
        """A validation trial: (its record, its decisions as `run_trial` traces them)."""
        q, trial, draw, seed = job
        trace = []
        record = run_trial(self.fixed, self.fixed_simulator, GreedyPolicy(q), draw,
                           self.config.evaluation, seed, judge_settings=VALIDATION_JUDGE,
                           trace=trace)
        return dict(record, trial=trial), trace


def apply_episode(q: QFunction, result: EpisodeResult, settings: LearningSettings,
                  replay_backward=False, trace_decay=0.0):
    """Replays an episode's SARSA updates onto q; the last step is terminal.

    The paper's form (the defaults): one-step targets r + γ Q(s', a'), in episode order. With
    `trace_decay` λ the targets are λ-returns, G = r + γ ((1 − λ) Q(s', a') + λ G'); with
    `replay_backward` the updates run from the episode's end, each target reading the values
    its successor has just been given, so a last reward reaches the first decision at once.
    """
    if not replay_backward and trace_decay == 0.0:
        previous = None
        for state, action, reward in result.decisions:
            index, _ = q.index_for(state)
            if previous is not None:
                target = reward + settings.discount * q.learned_values(index)[action]
                q.update(previous[0], previous[1], target, settings.learning_rate)
            previous = (index, action)
        if previous is not None:
            q.update(previous[0], previous[1], result.final_reward, settings.learning_rate)
        return
    steps = result.decisions
    if not steps:
        return
    indices = [q.index_for(state)[0] for state, _, _ in steps]  # stored in visit order
    actions = [action for _, action, _ in steps]
    rewards = [reward for _, _, reward in steps[1:]] + [result.final_reward]
    gamma, lam = settings.discount, trace_decay

    def target(t, following):
        if t == len(steps) - 1:
            return rewards[t]
        bootstrap = q.bootstrap(indices[t + 1], steps[t + 1][0])[actions[t + 1]]
        return rewards[t] + gamma * ((1 - lam) * bootstrap + lam * following)

    if replay_backward:
        following = 0.0
        for t in reversed(range(len(steps))):
            following = target(t, following)
            q.update(indices[t], actions[t], following, settings.learning_rate)
        return
    targets, following = [0.0] * len(steps), 0.0
    for t in reversed(range(len(steps))):  # from the values as they stood before the episode
        following = targets[t] = target(t, following)
    for t in range(len(steps)):
        q.update(indices[t], actions[t], targets[t], settings.learning_rate)


def apply_value_iteration(q: QFunction, samples):
    for state, action, value in samples:
        index, _ = q.index_for(state)
        q.assign(index, action, value)


# --- workers ------------------------------------------------------------------------------
def training_world(config_yaml: str, source) -> "TrainingWorld":
    """A worker's world (grasp.workers): the config travels as YAML text, the object as a
    portable source."""
    return TrainingWorld(config_from_yaml(config_yaml), source_on_this_machine(source))


def training_pool(config: GraspConfig, workers: int):
    """Workers for a training run; never more than a round, a tree set or a validation has
    jobs."""
    L = config.learner
    source = portable_source(resolve_object(config.scene.object))
    return open_pool(training_world, (config_to_yaml(config), source), workers,
                     config.parallel,
                     most=max(1, L.episodes_per_round, len(L.initiation_set), L.validation_trials))


# --- the training run ---------------------------------------------------------------------
@dataclass(frozen=True)
class RunFiles:
    """The names of a run's files in its folder (a demo keeps two runs side by side)."""

    policy: str = "policy.npz"  # also the checkpoint
    log: str = "episodes.jsonl"
    config: str = "config.yaml"
    validation: str = "validation.jsonl"

    @classmethod
    def named(cls, suffix):
        return cls(f"policy_{suffix}.npz", f"episodes_{suffix}.jsonl", f"config_{suffix}.yaml",
                   f"validation_{suffix}.jsonl")


def _episode_record(result: EpisodeResult, q: QFunction) -> dict:
    record = {"episode": result.index, "start": result.start, "return": result.total,
              "length": len(result.decisions), "grasped": result.grasped, "end": result.end,
              "max_epsilon": result.max_epsilon, "states_stored": len(q),
              "wall_s": round(result.wall_s, 4), "sim_s": round(result.sim_s, 4),
              "error": result.error, "grasp_tests": result.grasp_tests}
    if result.condition != "static":  # logs of runs at rest read as they always have
        record["condition"] = result.condition
    record.update({name: float(v) for name, v in zip(TERM_NAMES, result.terms)})
    return record


def train(config: GraspConfig, out_dir, *, resume=False, workers=None, progress=print,
          stop_after_episodes=None, files=RunFiles()):
    """Trains and writes DIR/policy.npz (also the checkpoint), DIR/episodes.jsonl,
    DIR/config.yaml and, when the learner validates, DIR/validation.jsonl (names: `files`).
    Returns the Q-function."""
    out = Path(out_dir)
    policy_path = out / files.policy
    L = config.learner
    settings = learning_settings(config, L.seed)
    if resume:
        q = QFunction.load(policy_path, expect_state_names=STATE_NAMES,
                           expect_action_names=ACTION_NAMES)
        progress_done = _progress_of(q)
    else:
        q, progress_done = make_qfunction(config), _Progress()
    q.metadata["config_yaml"] = config_to_yaml(config)
    # The workers first: a cluster that cannot be reached stops the run before it writes.
    with training_pool(config, L.workers if workers is None else workers) as pool:
        _prepare_run_files(config, out, files, progress_done if resume else None)
        try:
            _train_rounds(config, q, pool, out, files, settings, progress_done, progress,
                          stop_after_episodes)
        except WorkerDied as e:
            raise WorkerDied(f"{e}; the run stopped at its last checkpoint, {policy_path}: go "
                             f"on with grasp train --resume {out}") from None
    return q


def _prepare_run_files(config, out: Path, files: RunFiles, resumed: "_Progress | None"):
    """A resumed run keeps its files up to its checkpoint; a new one starts them afresh. Either
    way DIR/config.yaml is the config the run goes on with (a resume may ask for more
    episodes)."""
    if resumed is not None:
        _truncate_log(out / files.log, resumed.episodes)
        _truncate_log(out / files.validation, resumed.episodes + 1, key="episodes")
    else:
        out.mkdir(parents=True, exist_ok=True)
        # A run starts over: nothing of an earlier one in DIR may pass for its checkpoint.
        for stale in (out / files.policy, out / files.validation):
            stale.unlink(missing_ok=True)
        write_atomically(out / files.log, "")
        if config.learner.validation_trials > 0:
            write_atomically(out / files.validation, "")
    write_atomically(out / files.config, config_to_yaml(config))


@dataclass
class _Progress:
    """How far a run has come (saved with each checkpoint)."""

    episodes: int = 0
    value_iteration_done: bool = False
    grasps: int = 0
    wall_s: float = 0.0  # training's own wall time, validation not included


def _train_rounds(config, q, pool, out, files, settings, done, progress,
                  stop_after_episodes):
    L = config.learner
    policy_path, log_path = out / files.policy, out / files.log
    started = time.perf_counter() - done.wall_s

    def elapsed():
        return time.perf_counter() - started

    if not done.value_iteration_done and L.value_iteration_depth > 0:
        jobs = [(q, k, L.value_iteration_depth) for k in range(len(L.initiation_set))]
        for samples in pool.map("value_iteration_job", jobs):
            apply_value_iteration(q, samples)
        done.value_iteration_done = True
        done.wall_s = elapsed()
        _checkpoint(q, policy_path, done)
        progress(f"value iteration: depth {L.value_iteration_depth} from "
                 f"{len(L.initiation_set)} starts, {len(q)} states stored, {elapsed():.1f} s")
    validated = {}  # the validation trials run so far (`_validate`)
    if done.episodes == 0 and L.validation_trials > 0 and not _validated(out / files.validation):
        started += _validate(config, q, pool, out / files.validation, done, progress,
                             validated)
    total = L.episodes if stop_after_episodes is None else min(L.episodes,
                                                               stop_after_episodes)
    first_episode, wall_at_first = done.episodes, done.wall_s
    while done.episodes < total:
        count = min(L.episodes_per_round, total - done.episodes)
        jobs = [(q, e, trial_seed(L.seed, e), e % len(L.initiation_set))
                for e in range(done.episodes, done.episodes + count)]
        results = pool.map("episode_job", jobs)
        with open(log_path, "a", encoding="utf-8") as log:
            for result in results:
                if result.error is None:
                    apply_episode(q, result, settings, L.replay_backward, L.trace_decay)
                else:
                    progress(f"episode {result.index} failed ({result.error}); its "
                             "updates are discarded")
                done.grasps += result.grasped
                log.write(json.dumps(_episode_record(result, q)) + "\n")
            log.flush()
            os.fsync(log.fileno())
        before = done.episodes
        done.episodes += count
        done.wall_s = elapsed()
        if done.episodes // L.checkpoint_every > before // L.checkpoint_every \
                or done.episodes == total:
            _checkpoint(q, policy_path, done)
            if L.validation_trials > 0:
                started += _validate(config, q, pool, out / files.validation, done,
                                     progress, validated)
        left = (total - done.episodes) * (done.wall_s - wall_at_first) \
            / max(1, done.episodes - first_episode)
        progress(f"episodes {done.episodes}/{L.episodes}  states {len(q)}  grasps "
                 f"{done.grasps}  {done.wall_s:.0f} s, about {left:.0f} s to go")
    _checkpoint(q, policy_path, done)


def validation_draws(config):
    """The validation set: its own seed, never the test's, the same draws at every check."""
    L = config.learner
    return trial_draws(L.validation_seed, L.validation_trials, config.evaluation)


def _validate(config, q, pool, path, done, progress, before=None) -> float:
    """Evaluates the frozen greedy policy on the validation set; appends a line to `path`.
    Returns the wall time it took (not counted as training's). `before` ({trial: (record,
    trace)}, kept across checkpoints) holds the trials of the checks before: a trial whose
    every decision the policy still makes alike is that trial again, and is not simulated."""
    began = time.perf_counter()
    L = config.learner
    before = {} if before is None else before
    draws = validation_draws(config)
    seeds = [trial_seed(L.validation_seed, k) for k in range(len(draws))]
    policy = GreedyPolicy(q)
    again = [k for k in range(len(draws))
             if not (k in before and replays(policy, before[k][1], seeds[k]))]
    records = {k: before[k][0] for k in range(len(draws)) if k not in again}
    for k, (record, trace) in zip(again, pool.map("validation_job",
                                                  [(q, k, draws[k], seeds[k]) for k in again])):
        records[k] = record
        if record["error"] is None:  # a failed trial's trace may stop short
            before[k] = (record, trace)
        else:
            before.pop(k, None)
    result = summarize([records[k] for k in range(len(draws))], config.scene.object,
                       "validation", "static", L.validation_seed, config.evaluation, config)
    line = {"episodes": done.episodes, "training_wall_s": round(done.wall_s, 2),
            "trials": result["trials"], "seed": L.validation_seed,
            "lift_success_rate": result["lift_success_rate"],
            "shake_success_rate": result["shake_success_rate"],
            "states_stored": len(q), "yaw_rad": [round(d.yaw_rad, 6) for d in draws]}
    with open(path, "a", encoding="utf-8") as f:
        f.write(json.dumps(line) + "\n")
        f.flush()
        os.fsync(f.fileno())
    same = len(draws) - len(again)
    progress(f"validation after {done.episodes} episodes: lift "
             f"{line['lift_success_rate']:.0%}, shake {line['shake_success_rate']:.0%} "
             f"({result['trials']} trials, seed {L.validation_seed}"
             f"{f'; {same} decided as at a check before, not simulated again' if same else ''})")
    return time.perf_counter() - began


def _validated(path: Path) -> bool:
    return path.exists() and path.stat().st_size > 0


def _progress_of(q: QFunction) -> _Progress:
    done = q.metadata.get("training", {})
    return _Progress(int(done.get("episodes_done", 0)),
                     bool(done.get("value_iteration_done", False)),
                     int(done.get("grasps", 0)), float(done.get("wall_s", 0.0)))


def checkpoint_progress(run_dir, files=RunFiles()):
    """How far the run in `run_dir` has come by its last checkpoint (None: no checkpoint)."""
    path = Path(run_dir) / files.policy
    if not path.exists():
        return None
    return _progress_of(QFunction.load(path, expect_state_names=STATE_NAMES,
                                       expect_action_names=ACTION_NAMES))


def run_files_in(run_dir, files=RunFiles()) -> list:
    """The files of a training run that `run_dir` already holds."""
    return [Path(run_dir) / name for name in (files.config, files.log, files.policy,
                                              files.validation)
            if (Path(run_dir) / name).exists()]


def _checkpoint(q, path, done: _Progress):
    q.metadata["training"] = {"episodes_done": done.episodes,
                              "value_iteration_done": done.value_iteration_done,
                              "grasps": done.grasps, "wall_s": done.wall_s}
    q.save(path)


def _truncate_log(path: Path, keep_below: int, key="episode"):
    """Keeps the log lines of the episodes the checkpoint holds (a kill may have left more)."""
    if not path.exists():
        write_atomically(path, "")
        return
    kept = []
    for line in path.read_text(encoding="utf-8").splitlines():
        try:
            record = json.loads(line)
        except json.JSONDecodeError:
            break  # a line cut short by a kill, and whatever follows it
        if record.get(key, keep_below) < keep_below:
            kept.append(line)
    write_atomically(path, "".join(line + "\n" for line in kept))


def load_run_config(run_dir) -> GraspConfig:
    return load_config(Path(run_dir) / "config.yaml")
