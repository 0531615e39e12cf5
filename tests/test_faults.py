"""Faults in a run: a failing simulation, a dead worker, a run killed with SIGKILL."""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from grasp import training
from grasp.config import InitiationState, load_config
from grasp.qfunction import QFunction

SMALL = """
learner:
  strategies: []
  value_iteration_depth: 0
  episodes: {episodes}
  episodes_per_round: 2
  checkpoint_every: 2
  episode_time_s: 1.0
  workers: {workers}
  validation_trials: 0
  initiation_set:
    - {{palm_offset_m: [0.0, 0.0, 0.04]}}
    - {{palm_offset_m: [0.02, 0.0, 0.03]}}
"""


def small_config(episodes=4, workers=1):
    config = load_config()
    L = config.learner
    L.strategies, L.value_iteration_depth, L.episodes = [], 0, episodes
    L.validation_trials = 0
    L.episodes_per_round, L.checkpoint_every, L.episode_time_s = 2, 2, 1.0
    L.initiation_set = [InitiationState([0.0, 0.0, 0.04]), InitiationState([0.02, 0.0, 0.03])]
    return config


def log_of(run):
    return [json.loads(line) for line in (run / "episodes.jsonl").read_text().splitlines()]


def test_a_failing_episode_is_logged_and_training_goes_on(tmp_path, monkeypatch):
    start_context = training.TrainingWorld.start_context

    def broken_start(self, grasp, start_index, episode=None):
        context = start_context(self, grasp, start_index, episode)
        if start_index == 1:  # the object flung so fast that its pose overflows to infinity
            plant = grasp.plant
            plant.SetVelocities(plant.GetMyMutableContextFromRoot(context),
                                grasp.object_instance, np.full(6, 1e308))
        return context

    monkeypatch.setattr(training.TrainingWorld, "start_context", broken_start)
    lines = []
    q = training.train(small_config(), tmp_path, workers=1, progress=lines.append)
    log = log_of(tmp_path)
    assert [r["episode"] for r in log] == [0, 1, 2, 3]
    for record in log:
        if record["start"] == 1:
            assert record["end"] == "failed" and record["error"]
        else:
            assert record["end"] != "failed" and record["error"] is None
    assert any("episode 1 failed" in line for line in lines)
    assert np.all(np.isfinite(q.values)) and np.all(np.isfinite(q.states))
    assert QFunction.load(tmp_path / "policy.npz").metadata["training"]["episodes_done"] == 4


def _dies_at_episode_2(world, job):
    q, index, seed, start = job
    if index == 2:
        os._exit(1)  # the worker vanishes, as under the OOM killer
    return world.run_episode(q, index, seed, start)


def test_a_dead_worker_is_reported_and_the_run_does_not_hang(tmp_path, monkeypatch):
    monkeypatch.setattr(training.TrainingWorld, "episode_job", _dies_at_episode_2)
    began = time.perf_counter()
    with pytest.raises(training.WorkerDied, match="--resume"):
        training.train(small_config(episodes=6), tmp_path, workers=2,
                       progress=lambda line: None)
    assert time.perf_counter() - began < 120
    # What was checkpointed before the death is intact and loads.
    done = QFunction.load(tmp_path / "policy.npz").metadata["training"]["episodes_done"]
    assert done == 2 and [r["episode"] for r in log_of(tmp_path)] == [0, 1]


def test_a_run_killed_with_sigkill_resumes_with_its_log_intact(tmp_path):
    config = tmp_path / "small.yaml"
    config.write_text(SMALL.format(episodes=10, workers=1))
    killed, whole = tmp_path / "killed", tmp_path / "whole"
    command = [sys.executable, "-m", "grasp.cli", "train", "--config", str(config), "--out"]
    child = subprocess.Popen(command + [str(killed)], stdout=subprocess.DEVNULL,
                             stderr=subprocess.DEVNULL)
    log = killed / "episodes.jsonl"
    deadline = time.time() + 300
    while time.time() < deadline:  # kill it mid-run, past its first checkpoint
        if log.exists() and len(log.read_text().splitlines()) >= 5:
            break
        time.sleep(0.05)
    child.send_signal(signal.SIGKILL)
    child.wait()
    assert child.returncode == -signal.SIGKILL
    done = QFunction.load(killed / "policy.npz").metadata["training"]["episodes_done"]
    assert 2 <= done < 10, "killed between its first checkpoint and its end"
    resumed = subprocess.run([sys.executable, "-m", "grasp.cli", "train", "--resume",
                              str(killed)], capture_output=True, text=True, timeout=600)
    assert resumed.returncode == 0, resumed.stderr
    subprocess.run(command + [str(whole)], check=True, capture_output=True, timeout=600)
    assert [r["episode"] for r in log_of(killed)] == list(range(10))
    strip = [{k: v for k, v in r.items() if k != "wall_s"} for r in log_of(killed)]
    assert strip == [{k: v for k, v in r.items() if k != "wall_s"} for r in log_of(whole)]
    a, b = QFunction.load(killed / "policy.npz"), QFunction.load(whole / "policy.npz")
    np.testing.assert_array_equal(a.states, b.states)
    np.testing.assert_array_equal(a.values, b.values)


def test_nothing_in_the_learner_grows_from_episode_to_episode():
    # The learner's decision record lives in the world every episode reuses.
    config = small_config()
    world = training.TrainingWorld(config)
    q = training.make_qfunction(config)
    for episode in range(3):
        result = world.run_episode(q, episode, episode, 0, training=False)
        assert len(world.learner.decisions) == len(result.decisions)  # this episode's alone
