"""grasp.env.GraspEnv: a Gymnasium environment over the grasping diagram."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import grasp.env  # noqa: F401: registers grasp/Grasp-v0
from grasp.config import load_config
from grasp.env import GraspEnv
from grasp.evaluation import SCRIPTED_STEPS, ScriptedPolicy, TrialDraw
from grasp.reward import TERM_NAMES


@pytest.fixture(scope="module")
def env():
    made = gym.make("grasp/Grasp-v0")
    yield made.unwrapped
    made.close()


def test_passes_gymnasiums_checker(env):
    check_env(env, skip_render_check=True)
    assert env.action_space.n == len(env.action_names) == 15
    assert env.observation_space.shape == (len(env.state_names),) == (32,)


def test_one_seed_gives_one_trajectory(env):
    actions = [2, 2, 6, 6, 1, 5, 9, 13, 14, 0]

    def run(seed):
        observation, info = env.reset(seed=seed)
        observations, rewards = [observation], []
        for action in actions:
            observation, reward, terminated, truncated, _ = env.step(action)
            observations.append(observation)
            rewards.append(reward)
            if terminated or truncated:
                break
        return info["draw"], np.array(observations), rewards

    first, again, other = run(11), run(11), run(12)
    assert first[0] == again[0]
    np.testing.assert_array_equal(first[1], again[1])
    assert first[2] == again[2]
    assert other[0] != first[0]  # another seed, another start


def test_the_scripted_grasp_earns_rq_and_ends_the_episode(env):
    """The scripted baseline's action sequence, driven through step(), closes on the box: the
    episode terminates at the grasp, with Rq in the reward."""
    policy = ScriptedPolicy()
    draw = TrialDraw(palm_offset_m=(0.0, 0.0, 0.03), yaw_rad=0.0, mass_scale=1.0,
                     friction=0.8, direction_rad=0.0, speed_m_per_s=0.2)
    observation, _ = env.reset(seed=0, options={"draw": draw})
    total = 0.0
    for k in range(env.max_steps):
        observation, reward, terminated, truncated, info = env.step(
            policy.act(k * env.dt, observation))
        total += reward
        if terminated or truncated:
            break
    assert terminated and not truncated and info["end"] == "grasp"
    assert info["terms"]["Rq"] > 0 and info["epsilon"] > 0
    assert set(info["terms"]) == set(TERM_NAMES)
    assert total > 50  # Rq is weighted by far the most (reward.wq)
    assert k + 1 < sum(duration for _, duration in SCRIPTED_STEPS) / env.dt


def test_an_episode_is_cut_off_at_its_time():
    config = load_config()
    config.learner.episode_time_s = 0.5
    env = GraspEnv(config)
    env.reset(seed=1)
    ends = [env.step(0)[2:4] for _ in range(env.max_steps)]  # hold: the hand stays put
    assert env.max_steps == 5
    assert ends[:-1] == [(False, False)] * 4 and ends[-1] == (False, True)


def test_bad_use_is_named(env):
    fresh = GraspEnv()
    with pytest.raises(RuntimeError, match="reset"):
        fresh.step(0)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="from 0 to 14"):
        env.step(15)
    with pytest.raises(ValueError, match="unknown options \\['speed'\\]"):
        env.reset(options={"speed": 1})
    with pytest.raises(ValueError, match="render_mode"):
        GraspEnv(render_mode="human")
    with pytest.raises(TypeError, match="config"):
        GraspEnv(config=3)


def test_make_takes_the_object_and_condition_and_renders_html():
    made = gym.make("grasp/Grasp-v0", object="mug", condition="moving", render_mode="html")
    env = made.unwrapped
    _, info = env.reset(seed=2)
    assert info["condition"] == "moving" and env.config.scene.object == "mug"
    env.step(0)
    page = env.render()
    assert page.lstrip().lower().startswith("<!doctype html")
    for _ in range(5):
        env.step(0)
    assert len(env.render()) > len(page)  # the recording goes on: more frames
    made.close()


def test_a_sliding_object_is_lost_only_away_from_its_place():
    # The palm 30 cm up, out of the way: the box starts 8 cm from its place and is carried
    # 16 cm, 8 cm past it, then slides to rest. Measured from where it started it would be
    # "knocked away" at 10 cm, before the hand could reach it; from its place it never is.
    moving = GraspEnv(load_config(), condition="moving")
    draw = TrialDraw(palm_offset_m=(0.0, 0.0, 0.30), yaw_rad=0.0, direction_rad=0.5,
                     speed_m_per_s=0.3)
    moving.reset(seed=0, options={"draw": draw})
    hold = moving.action_names.index("hold")
    steps, terminated, truncated = 0, False, False
    while not (terminated or truncated):
        _, _, terminated, truncated, info = moving.step(hold)
        steps += 1
    assert truncated and not terminated and info["end"] == "time limit"
    assert steps == moving.max_steps
    moving.close()
