"""The deep-RL baseline: DQN or PPO from Stable-Baselines3 on `grasp.env.GraspEnv`, trained on
vectorised environments (one per core), saved in SB3's own format and judged by `grasp eval`
on the same trials as every other policy. Needs the rl extra: pip install -e '.[rl]'.

The networks see each state variable divided by the learner's scale for it
(`learner.scale_*`: the paper learner's own notion of a unit), so every input is of order one.
DQN keeps SB3's defaults but for the discount (the learner's γ) and the target network,
updated 20 times in a run of fewer than 200,000 steps (SB3's every 10,000 steps would leave it
untouched in short runs), and learning from step 100 or half the run, whichever is sooner; PPO keeps SB3's defaults but for the discount and, in short runs, a
rollout that fits the budget.
"""

import io
import json
import math
import os
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from grasp.actions import ACTION_NAMES
from grasp.atomic import write_atomically
from grasp.config import GraspConfig, config_from_yaml, config_to_yaml
from grasp.evaluation import KeepsItsGrasp
from grasp.qfunction import PolicyFileError
from grasp.state import STATE_NAMES

ALGOS = ("dqn", "ppo")
MODEL, INFO, CONFIG, MONITOR = "model.zip", "sb3.json", "config.yaml", "monitor.csv"
RUN_FILES = (MODEL, INFO, CONFIG, MONITOR)
SNAPSHOTS = "snapshots"  # DIR/snapshots/model_<steps>_steps.zip, SB3's CheckpointCallback
RL_EXTRA = "pip install -e '.[rl]'"


class RLExtraMissing(ImportError):
    """Stable-Baselines3 (or torch) is not installed."""


def require_sb3():
    try:
        import stable_baselines3
        import torch  # noqa: F401
    except ImportError:
        raise RLExtraMissing(f"the deep-RL baseline needs Stable-Baselines3 and torch: "
                             f"{RL_EXTRA}") from None
    return stable_baselines3


def algorithm_class(algo: str):
    sb3 = require_sb3()
    if algo not in ALGOS:
        raise ValueError(f"algo must be one of {', '.join(ALGOS)}, got {algo!r}")
    return {"dqn": sb3.DQN, "ppo": sb3.PPO}[algo]


def observation_scales(learner_config):
    """The learner's state scales, with a variable its look-up leaves out (gap_PO_z by
    default) on the position scale: the network reads every variable."""
    from grasp.training import state_scales
    scales = state_scales(learner_config)
    return np.where(np.isfinite(scales), scales, learner_config.scale_position_m)


class ScaledState(gym.ObservationWrapper):
    """The state divided by the learner's scales, as float32 (what the network reads)."""

    def __init__(self, env, scales):
        super().__init__(env)
        self.scales = np.asarray(scales, dtype=float)
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=self.scales.shape,
                                            dtype=np.float32)

    def observation(self, observation):
        return (np.asarray(observation) / self.scales).astype(np.float32)


def _environment_maker(config_yaml: str):
    def make():
        import torch

        from grasp.env import GraspEnv
        from grasp.training import at_training_step

        torch.set_num_threads(1)  # one core per environment process
        # Simulated as the paper's learner trains (learner.time_step_s), judged as it is.
        config = at_training_step(config_from_yaml(config_yaml))
        return ScaledState(GraspEnv(config), observation_scales(config.learner))
    return make


def _algorithm(algo, venv, config: GraspConfig, steps, seed):
    gamma = config.learner.discount
    if algo == "dqn":
        return algorithm_class("dqn")("MlpPolicy", venv, gamma=gamma, seed=seed, device="cpu",
                                      target_update_interval=max(1, min(10_000, steps // 20)),
                                      learning_starts=min(100, steps // 2), verbose=0)
    rollout = ppo_rollout(steps, venv.num_envs)
    collected = rollout * venv.num_envs
    batch = max(b for b in range(1, 65) if collected % b == 0)  # mini-batches that fit it
    return algorithm_class("ppo")("MlpPolicy", venv, gamma=gamma, seed=seed, device="cpu",
                                  n_steps=rollout, batch_size=batch, verbose=0)


def ppo_rollout(steps, environments, longest=2048):
    """Steps per environment in one PPO rollout: SB3's 2048 at most, and as many equal
    rollouts as the budget needs (PPO learns in whole rollouts: 2048 on each of 2
    environments would take a budget of 8,245 steps to 12,288)."""
    per_environment = math.ceil(steps / environments)
    rollouts = math.ceil(per_environment / longest)
    return max(2, math.ceil(per_environment / rollouts))


def train_sb3(config: GraspConfig, out_dir, algo: str, steps: int, workers: int = 0,
              seed: int = 0, progress=print, snapshot_every: int = 0) -> dict:
    """Trains `algo` for `steps` environment steps on config.scene.object; writes
    DIR/model.zip (SB3's format), DIR/sb3.json (what it is and how it was trained),
    DIR/config.yaml and DIR/monitor.csv (every episode's return, length and end). With
    `snapshot_every` N, the model is also saved every N steps into DIR/snapshots (a learning
    curve from one run: each is judged like the final model). Returns the sb3.json record."""
    sb3 = require_sb3()
    import torch
    from stable_baselines3.common.callbacks import BaseCallback, CheckpointCallback
    from stable_baselines3.common.logger import Logger
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecMonitor

    from grasp.workers import worker_count

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    for stale in RUN_FILES:
        (out / stale).unlink(missing_ok=True)
    for stale in [*(out / SNAPSHOTS).glob("*.zip"), out / SNAPSHOTS / INFO]:
        stale.unlink(missing_ok=True)
    environments = max(1, min(worker_count(workers), steps))
    makers = [_environment_maker(config_to_yaml(config))] * environments
    venv = SubprocVecEnv(makers, start_method="fork") if environments > 1 else \
        DummyVecEnv(makers)
    venv = VecMonitor(venv, str(out / MONITOR), info_keywords=("end",))  # how each ended
    venv.seed(seed)
    torch.manual_seed(seed)
    model = _algorithm(algo, venv, config, steps, seed)
    # SB3's default logger makes an empty folder in the system's temporary folder each run;
    # this run's record is monitor.csv and sb3.json.
    model.set_logger(Logger(folder=None, output_formats=[]))

    class Report(BaseCallback):
        def __init__(self):
            super().__init__()
            self.next = max(1, steps // 10)

        def _on_step(self):
            if self.num_timesteps >= self.next:
                returns = [e["r"] for e in self.model.ep_info_buffer]
                mean = f", mean return {np.mean(returns):.1f} over the last {len(returns)} " \
                    "episodes" if returns else ""
                progress(f"{algo}: {self.num_timesteps}/{steps} steps, "
                         f"{time.perf_counter() - began:.0f} s{mean}")
                self.next += max(1, steps // 10)
            return True

    run = {"algo": algo, "seed": seed, "environments": environments,
           "object": config.scene.object, "snapshot_every": snapshot_every,
           "state_names": list(STATE_NAMES), "action_names": list(ACTION_NAMES),
           "state_scales": [float(s) for s in observation_scales(config.learner)],
           "sb3_version": sb3.__version__, "torch_version": torch.__version__}
    callbacks = [Report()]
    if snapshot_every:  # SB3 counts its save_freq in calls, one per step of all environments
        callbacks.append(CheckpointCallback(max(1, snapshot_every // environments),
                                            str(out / SNAPSHOTS), name_prefix="model"))
        # What a snapshot is, beside it, so that grasp eval judges one while the run goes on.
        (out / SNAPSHOTS).mkdir(exist_ok=True)
        write_atomically(out / SNAPSHOTS / INFO, json.dumps(run, indent=1) + "\n")
    began = time.perf_counter()
    try:
        model.learn(total_timesteps=steps, callback=callbacks)
    finally:
        venv.close()
    wall = time.perf_counter() - began
    partial = out / (MODEL + ".partial.zip")
    model.save(partial)  # SB3 writes the zip itself: written beside, then moved into place
    os.replace(partial, out / MODEL)
    info = dict(run, steps=int(model.num_timesteps), training_wall_s=round(wall, 2))
    write_atomically(out / CONFIG, config_to_yaml(config))
    write_atomically(out / INFO, json.dumps(info, indent=1) + "\n")
    return info


class DeepRLPolicy(KeepsItsGrasp):
    """A model saved by `train_sb3`, frozen and deterministic. It travels to workers as the
    model file's bytes and is loaded there on first use."""

    def __init__(self, model_bytes: bytes, info: dict, name: str):
        super().__init__()
        self.model_bytes, self.info, self.name = model_bytes, info, name
        self.scales = np.asarray(info["state_scales"], dtype=float)
        self._model = None

    @classmethod
    def load(cls, path):
        path = Path(path)
        info_path = path.parent / INFO
        if not path.is_file():
            raise PolicyFileError(f"{path}: no such model file")
        if not info_path.is_file():
            raise PolicyFileError(f"{path}: no {INFO} beside it; a model from grasp train-sb3 "
                                  "has one")
        try:
            info = json.loads(info_path.read_text())
            algo, names = info["algo"], (info["state_names"], info["action_names"])
        except (ValueError, KeyError) as e:
            raise PolicyFileError(f"{info_path}: unreadable ({e})") from None
        if names != (list(STATE_NAMES), list(ACTION_NAMES)):
            raise PolicyFileError(f"{path}: trained on other state variables or actions than "
                                  "this version of grasp has")
        if algo not in ALGOS:
            raise PolicyFileError(f"{info_path}: algo {algo!r} is not one of {ALGOS}")
        require_sb3()
        return cls(path.read_bytes(), info, name=str(path))

    def __getstate__(self):
        return {"model_bytes": self.model_bytes, "info": self.info, "name": self.name}

    def __setstate__(self, state):
        self.__init__(state["model_bytes"], state["info"], state["name"])

    def choose(self, state) -> int:
        if self._model is None:
            import torch

            torch.set_num_threads(1)
            self._model = algorithm_class(self.info["algo"]).load(
                io.BytesIO(self.model_bytes), device="cpu")
        action, _ = self._model.predict((np.asarray(state) / self.scales).astype(np.float32),
                                        deterministic=True)
        return int(action)
