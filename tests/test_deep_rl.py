"""The deep-RL baseline (grasp/deep_rl.py): `grasp train-sb3` trains DQN on the grasping
environment and saves a model that `grasp eval` judges like every other policy."""

import json
import pickle
from pathlib import Path

import numpy as np
import pytest

from test_command_line import grasp, one_error_line, snapshot

pytest.importorskip("stable_baselines3")  # the test extra installs it: CI runs these

from grasp.deep_rl import DeepRLPolicy  # noqa: E402
from grasp.evaluation import make_policy  # noqa: E402
from grasp.qfunction import PolicyFileError  # noqa: E402
from grasp.state import STATE_SIZE  # noqa: E402


@pytest.fixture(scope="module")
def dqn_run(tmp_path_factory):
    """A few hundred steps of DQN on two environment processes, through the command."""
    import tempfile

    folder = tmp_path_factory.mktemp("sb3")
    scratch = Path(tempfile.gettempdir())
    before = set(scratch.glob("SB3-*"))
    result = grasp("train-sb3", "--algo", "dqn", "--steps", "240", "--workers", "2", "--out",
                   "run", "--seed", "3", "--snapshot-every", "100", cwd=folder)
    assert result.returncode == 0, result.stderr
    assert "wrote run/model.zip" in result.stdout
    assert set(scratch.glob("SB3-*")) == before  # no logger folder left behind
    return folder


def test_a_tiny_dqn_run_saves_a_model_in_sb3s_format(dqn_run):
    from stable_baselines3 import DQN

    run = dqn_run / "run"
    info = json.loads((run / "sb3.json").read_text())
    assert info["algo"] == "dqn" and info["steps"] >= 240 and info["environments"] == 2
    model = DQN.load(run / "model.zip", device="cpu")
    assert model.action_space.n == 15 and model.observation_space.shape == (32,)
    lines = (run / "monitor.csv").read_text().splitlines()
    assert lines[1].split(",") == ["r", "l", "t", "end"]
    episodes = [line.split(",") for line in lines[2:]]
    assert len(episodes) >= 2  # 240 steps of at most 40-decision episodes on 2 environments
    assert {e[3] for e in episodes} <= {"grasp", "knocked away", "fell", "time limit", "failed"}
    assert not list(run.glob("*.partial*"))
    # --snapshot-every 100 on 2 environments: saved after steps 100 and 200 (SB3 counts
    # steps of all environments), each a model DQN.load reads
    snapshots = sorted(p.name for p in (run / "snapshots").glob("*.zip"))
    assert snapshots == ["model_100_steps.zip", "model_200_steps.zip"]
    assert DQN.load(run / "snapshots" / snapshots[0], device="cpu").num_timesteps == 100
    # Each snapshot is a policy grasp eval takes: what it is lies beside it.
    snapshot = make_policy(str(run / "snapshots" / snapshots[0]))
    assert snapshot.info["algo"] == "dqn" and snapshot.info["state_scales"] == info["state_scales"]


def test_grasp_eval_judges_the_model_on_the_same_trials(dqn_run):
    result = grasp("eval", "--policy", "run/model.zip", "--trials", "2", "--workers", "2",
                   "--json", "eval.json", cwd=dqn_run)
    assert result.returncode == 0, result.stderr
    record = json.loads((dqn_run / "eval.json").read_text())
    assert record["policy"] == "run/model.zip" and record["trials"] == 2
    assert [t["trial"] for t in record["per_trial"]] == [0, 1]
    assert all(t["error"] is None for t in record["per_trial"])


def test_the_policy_acts_the_same_after_travelling_to_a_worker(dqn_run):
    policy = make_policy(str(dqn_run / "run" / "model.zip"))
    travelled = pickle.loads(pickle.dumps(policy))
    rng = np.random.default_rng(0)
    states = rng.normal(size=(20, STATE_SIZE)) * 0.05
    chosen = [policy.choose(s) for s in states]
    assert chosen == [travelled.choose(s) for s in states]
    assert all(0 <= a < 15 for a in chosen)
    # Frozen: once a decision earns Rq, the action that made the grasp is kept.
    policy.reset(0)
    first = policy.act(0.0, states[0])
    assert all(policy.act(0.1 * k, s, grasped=True) == first for k, s in enumerate(states))


def test_mistakes_are_one_line_and_write_nothing(dqn_run, tmp_path):
    before = snapshot(dqn_run / "run")
    line = one_error_line(grasp("train-sb3", "--algo", "dqn", "--out", "run", cwd=dqn_run),
                          "--out run already holds a deep-RL run", "--force")
    assert snapshot(dqn_run / "run") == before, line
    one_error_line(grasp("train-sb3", "--algo", "sac", "--out", "x", cwd=tmp_path), "--algo")
    one_error_line(grasp("train-sb3", "--algo", "ppo", "--steps", "0", "--out", "x",
                         cwd=tmp_path), "--steps", "at least 1")
    (tmp_path / "y.yaml").write_text("scene: {object: bananna}\n")
    one_error_line(grasp("train-sb3", "--algo", "ppo", "--config", "y.yaml", "--out", "x",
                         cwd=tmp_path), "unknown object 'bananna'")
    assert not (tmp_path / "x").exists()
    (tmp_path / "lone.zip").write_bytes((dqn_run / "run" / "model.zip").read_bytes())
    with pytest.raises(PolicyFileError, match="no sb3.json beside it"):
        DeepRLPolicy.load(tmp_path / "lone.zip")


def test_ppo_learns_in_whole_rollouts_that_fit_the_budget(tmp_path):
    from grasp.config import load_config
    from grasp.deep_rl import ppo_rollout, train_sb3

    # 8,245 steps on 2 environments: 4,123 each, in 3 rollouts of 1,375 (8,250 in all), where
    # SB3's 2,048 would make 3 rollouts of 4,096 (12,288).
    assert ppo_rollout(8245, 2) == 1375
    assert ppo_rollout(4096, 2) == 2048 and ppo_rollout(240, 2) == 120
    config = load_config()
    config.learner.episode_time_s = 1.0
    info = train_sb3(config, tmp_path / "ppo", "ppo", 48, workers=1, seed=1,
                     progress=lambda line: None)
    assert info["algo"] == "ppo" and info["steps"] == 48
    assert make_policy(str(tmp_path / "ppo" / "model.zip")).choose(np.zeros(STATE_SIZE) + 0.01) in \
        range(15)
