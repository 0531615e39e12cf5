"""Training: value iteration from the initiation set (Algorithm 1), then SARSA episodes.

Reading of Algorithm 1 (SPEC): from each initiation state, every basis action is tried from the
saved diagram context for one decision step, down to depth n, with Q(s, a) = R + γ v and v the
best value below (at depth 0, max_a Q(s, a) of the current function). The values are assigned,
as the algorithm writes them, into the nearest-neighbour function.

Parallel and exact. Each initiation state's tree is computed against the function as it stood
before value iteration, and the trees are merged in initiation-set order; SARSA episodes run in
rounds that act on one snapshot of Q, and their updates are replayed onto Q in episode order.
So a run gives the same Q whatever the number of worker processes (serial is one worker), and
one seed gives one result. (The garbled original lets each tree see the previous trees'
values; with that reading no parallel run could match the serial one.)
"""

import copy
import json
import multiprocessing
import os
import time
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed
from pydrake.systems.analysis import InitializeParams, Simulator

from grasp.actions import ACTION_NAMES
from grasp.atomic import write_atomically
from grasp.config import GraspConfig, load_config, validate
from grasp.diagram import make_grasp_diagram
from grasp.learner import LearnerSystem, LearningSettings
from grasp.objects import resolve_object
from grasp.qfunction import QFunction
from grasp.reward import TERM_NAMES
from grasp.state import STATE_NAMES, object_motion
from grasp.strategy import rules_from_config

RQ = TERM_NAMES.index("Rq")


def state_scales(learner_config) -> np.ndarray:
    """Per-dimension scales of the 29-D state, from the config's units."""
    L = learner_config
    return np.array([L.scale_position_m] * 3 + [L.scale_velocity_m_per_s] * 3
                    + [L.scale_angle_rad] * 3 + [L.scale_joint_rad] * 20)


def make_qfunction(config: GraspConfig) -> QFunction:
    q = QFunction(STATE_NAMES, ACTION_NAMES, state_scales(config.learner),
                  config.learner.novelty_threshold, reach=config.learner.reach)
    for rule in rules_from_config(config.learner.strategies):
        q.inject(rule)
    return q


def learning_settings(config: GraspConfig, seed: int, training=True) -> LearningSettings:
    L = config.learner
    return LearningSettings(training=training, exploration=L.exploration,
                            learning_rate=L.learning_rate, discount=L.discount, seed=seed)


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


# What a failing simulation raises: Drake's solver and geometry errors (RuntimeError), a
# non-finite state refused by the learner (ValueError).
SIMULATION_ERRORS = (RuntimeError, ValueError)


def _first_line(error: Exception) -> str:
    text = str(error).strip()
    return f"{type(error).__name__}: {text.splitlines()[0] if text else ''}"


class TrainingWorld:
    """The diagrams one process trains with: one driven by the learner, one by fixed actions."""

    def __init__(self, config: GraspConfig):
        self.config = config
        source = resolve_object(config.scene.object)
        self.learner = LearnerSystem(make_qfunction(config), config.decision_period_s,
                                     learning_settings(config, config.learner.seed))
        self.learner.recording = True
        self.grasp = make_grasp_diagram(config, source, learner=self.learner)
        self.simulator = Simulator(self.grasp.diagram)
        self.fixed = make_grasp_diagram(config, source)
        self.fixed_simulator = Simulator(self.fixed.diagram)
        self.dt = config.decision_period_s

    def start_context(self, grasp, start_index):
        """The diagram's default context with the hand at an initiation state."""
        start = self.config.learner.initiation_set[start_index]
        context = grasp.diagram.CreateDefaultContext()
        x, y = self.config.scene.object_xy_m
        grasp.set_hand_start(context, np.array([x, y, 0.0]) + start.palm_offset_m,
                             start.wrist_rad, start.posture)
        return context

    def run_episode(self, q: QFunction, index: int, seed: int, start_index: int,
                    training=True):
        """One episode acting on q: ε-greedy SARSA (it changes q: pass a copy), or frozen and
        greedy (q is left as it is); returns what it did."""
        config, learner = self.config, self.learner
        learner.q = q
        learner.settings = learning_settings(config, seed, training)
        learner.reseed(seed)
        learner.decisions = []
        context = self.simulator.get_mutable_context()
        context.SetTimeStateAndParametersFrom(self.start_context(self.grasp, start_index))
        self.grasp.clear_reward_log(context)
        self.simulator.Initialize()
        diagram = self.grasp.diagram
        object_port = diagram.GetOutputPort("object_state")
        p_com = self.grasp.object_body.default_com()
        _, start_com, _ = object_motion(object_port.Eval(context), p_com)
        terms_port = diagram.GetOutputPort("reward_terms")
        total_port = diagram.GetOutputPort("reward")
        epsilon_port = diagram.GetOutputPort("epsilon")
        terms_sum, total, max_epsilon = np.zeros(len(TERM_NAMES)), 0.0, 0.0
        steps = int(round(config.learner.episode_time_s / self.dt))
        wall_start = time.perf_counter()
        end, reward, error = "time limit", 0.0, None
        try:
            end, reward, total, max_epsilon = self._advance(
                steps, context, terms_port, total_port, epsilon_port, object_port, p_com,
                start_com, terms_sum)
        except SIMULATION_ERRORS as e:
            # A failed simulation is logged and its updates discarded; training goes on.
            end, error = "failed", _first_line(e)
        return EpisodeResult(
            index=index, start=start_index, decisions=list(learner.decisions),
            final_reward=float(reward), terms=terms_sum, total=float(total),
            grasped=end == "grasp", end=end, max_epsilon=float(max_epsilon),
            wall_s=time.perf_counter() - wall_start, sim_s=context.get_time(), error=error)

    def _advance(self, steps, context, terms_port, total_port, epsilon_port, object_port,
                 p_com, start_com, terms_sum):
        """The episode's decision steps; returns (end, last reward, return, max epsilon)."""
        config = self.config
        end, reward, total, max_epsilon = "time limit", 0.0, 0.0, 0.0
        for k in range(1, steps + 1):
            self.simulator.AdvanceTo(k * self.dt)  # the decision at k·Δ is still pending
            state = self.grasp.diagram.GetOutputPort("state").Eval(context)
            if not np.all(np.isfinite(state)):
                raise ValueError(f"non-finite state at t = {context.get_time():.3f} s")
            terms = terms_port.Eval(context)
            reward = total_port.Eval(context)[0]
            terms_sum += terms
            total += reward
            max_epsilon = max(max_epsilon, epsilon_port.Eval(context)[0])
            if terms[RQ] > 0:
                end = "grasp"
                break
            _, position, _ = object_motion(object_port.Eval(context), p_com)
            if np.linalg.norm(position[:2] - start_com[:2]) > config.learner.knocked_away_m:
                end = "knocked away"
                break
            if position[2] < start_com[2] - 0.02:  # its centre of mass: tipped over, or fallen
                end = "fell"
                break
        return end, reward, total, max_epsilon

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


def apply_episode(q: QFunction, result: EpisodeResult, settings: LearningSettings):
    """Replays an episode's SARSA updates onto q, in order; the last step is terminal."""
    previous = None
    for state, action, reward in result.decisions:
        index, _ = q.index_for(state)
        if previous is not None:
            target = reward + settings.discount * q.learned_values(index)[action]
            q.update(previous[0], previous[1], target, settings.learning_rate)
        previous = (index, action)
    if previous is not None:
        q.update(previous[0], previous[1], result.final_reward, settings.learning_rate)


def apply_value_iteration(q: QFunction, samples):
    for state, action, value in samples:
        index, _ = q.index_for(state)
        q.assign(index, action, value)


# --- processes ----------------------------------------------------------------------------
_WORLD = None


def _init_worker(config_yaml):
    global _WORLD
    config = validate(yaml_load_typed(schema=GraspConfig, data=config_yaml,
                                      defaults=GraspConfig()))
    _WORLD = TrainingWorld(config)


def _episode_job(job):
    q, index, seed, start = job
    # Every episode of a round acts on its own copy of the round's snapshot, in this process
    # as in a worker (where the job arrives pickled).
    return _WORLD.run_episode(copy.deepcopy(q), index, seed, start)


def _value_iteration_job(job):
    q, start, depth = job
    return _WORLD.value_iteration(q, start, depth)


class WorkerDied(RuntimeError):
    """A worker process ended without returning its job (killed, out of memory, crashed)."""


def process_pool(workers, initializer, initargs):
    """A pool that reports a worker's death (BrokenProcessPool) instead of waiting for it.
    fork: workers start at once and a user's script needs no __main__ guard."""
    method = "fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn"
    return ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context(method),
                               initializer=initializer, initargs=initargs)


def results_in_pool(pool, function, jobs):
    """Results in job order, each as it arrives; a dead worker raises WorkerDied at once."""
    try:
        yield from pool.map(function, jobs)
    except BrokenProcessPool as e:
        raise WorkerDied(f"a worker process died ({e})") from None


class Runner:
    """Runs jobs in this process (one worker) or in a pool of processes, in order."""

    def __init__(self, config: GraspConfig, workers: int):
        self.workers = workers
        if workers <= 1:
            _init_worker(yaml_dump_typed(config))
            self.pool = None
        else:
            self.pool = process_pool(workers, _init_worker, (yaml_dump_typed(config),))

    def map(self, function, jobs):
        if self.pool is None:
            return [function(job) for job in jobs]
        return list(results_in_pool(self.pool, function, jobs))

    def close(self):
        if self.pool is not None:
            self.pool.shutdown(wait=True, cancel_futures=True)


# --- the training run ---------------------------------------------------------------------
def _episode_record(result: EpisodeResult, q: QFunction) -> dict:
    record = {"episode": result.index, "start": result.start, "return": result.total,
              "length": len(result.decisions), "grasped": result.grasped, "end": result.end,
              "max_epsilon": result.max_epsilon, "states_stored": len(q),
              "wall_s": round(result.wall_s, 4), "sim_s": round(result.sim_s, 4),
              "error": result.error}
    record.update({name: float(v) for name, v in zip(TERM_NAMES, result.terms)})
    return record


def train(config: GraspConfig, out_dir, *, resume=False, workers=None, progress=print,
          stop_after_episodes=None):
    """Trains and writes DIR/policy.npz (also the checkpoint), DIR/episodes.jsonl, and
    DIR/config.yaml. Returns the Q-function."""
    out = Path(out_dir)
    policy_path, log_path = out / "policy.npz", out / "episodes.jsonl"
    L = config.learner
    if workers is None:
        workers = L.workers or os.cpu_count() or 1
    settings = learning_settings(config, L.seed)
    if resume:
        q = QFunction.load(policy_path, expect_state_names=STATE_NAMES,
                           expect_action_names=ACTION_NAMES)
        done = q.metadata.get("training", {})
        episodes_done = int(done.get("episodes_done", 0))
        vi_done = bool(done.get("value_iteration_done", False))
        grasps = int(done.get("grasps", 0))
        _truncate_log(log_path, episodes_done)
    else:
        out.mkdir(parents=True, exist_ok=True)
        write_atomically(out / "config.yaml", yaml_dump_typed(config))
        q = make_qfunction(config)
        q.metadata["config_yaml"] = yaml_dump_typed(config)
        episodes_done, vi_done, grasps = 0, False, 0
        write_atomically(log_path, "")
    runner = Runner(config, min(workers, max(1, L.episodes_per_round, len(L.initiation_set))))
    start_time = time.perf_counter()
    try:
        _train_rounds(config, q, runner, out, settings, episodes_done, vi_done, grasps,
                      start_time, progress, stop_after_episodes)
    except WorkerDied as e:
        raise WorkerDied(f"{e}; the run stopped at its last checkpoint, {policy_path}: go on "
                         f"with grasp train --resume {out}") from None
    finally:
        runner.close()
    return q


def _train_rounds(config, q, runner, out, settings, episodes_done, vi_done, grasps,
                  start_time, progress, stop_after_episodes):
    L = config.learner
    policy_path, log_path = out / "policy.npz", out / "episodes.jsonl"
    if not vi_done and L.value_iteration_depth > 0:
        jobs = [(q, k, L.value_iteration_depth) for k in range(len(L.initiation_set))]
        for samples in runner.map(_value_iteration_job, jobs):
            apply_value_iteration(q, samples)
        vi_done = True
        _checkpoint(q, policy_path, episodes_done, vi_done, grasps)
        progress(f"value iteration: depth {L.value_iteration_depth} from "
                 f"{len(L.initiation_set)} starts, {len(q)} states stored, "
                 f"{time.perf_counter() - start_time:.1f} s")
    total = L.episodes if stop_after_episodes is None else min(L.episodes,
                                                               stop_after_episodes)
    first_episode = episodes_done
    while episodes_done < total:
        count = min(L.episodes_per_round, total - episodes_done)
        jobs = [(q, e, L.seed * 100003 + e, e % len(L.initiation_set))
                for e in range(episodes_done, episodes_done + count)]
        results = runner.map(_episode_job, jobs)
        with open(log_path, "a", encoding="utf-8") as log:
            for result in results:
                if result.error is None:
                    apply_episode(q, result, settings)
                else:
                    progress(f"episode {result.index} failed ({result.error}); its "
                             "updates are discarded")
                grasps += result.grasped
                log.write(json.dumps(_episode_record(result, q)) + "\n")
            log.flush()
            os.fsync(log.fileno())
        before = episodes_done
        episodes_done += count
        if episodes_done // L.checkpoint_every > before // L.checkpoint_every \
                or episodes_done == total:
            _checkpoint(q, policy_path, episodes_done, vi_done, grasps)
        elapsed = time.perf_counter() - start_time
        left = (total - episodes_done) * elapsed / max(1, episodes_done - first_episode)
        progress(f"episodes {episodes_done}/{L.episodes}  states {len(q)}  grasps "
                 f"{grasps}  {elapsed:.0f} s, about {left:.0f} s to go")
    _checkpoint(q, policy_path, episodes_done, vi_done, grasps)


def _checkpoint(q, path, episodes_done, vi_done, grasps):
    q.metadata["training"] = {"episodes_done": episodes_done, "value_iteration_done": vi_done,
                              "grasps": grasps}
    q.save(path)


def _truncate_log(path: Path, episodes_done: int):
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
        if record.get("episode", episodes_done) < episodes_done:
            kept.append(line)
    write_atomically(path, "".join(line + "\n" for line in kept))


def load_run_config(run_dir) -> GraspConfig:
    return load_config(Path(run_dir) / "config.yaml")
