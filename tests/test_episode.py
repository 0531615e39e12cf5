"""grasp.episode: the one decision loop and the fixed-sequence player every caller shares."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from grasp.actions import action_index
from grasp.env import GraspEnv
from grasp.episode import DecisionLoop, play, sample_grid
from grasp.evaluation import ScriptedPolicy, TrialDraw, run_trial, trial_start


def test_sample_grid_worked_by_hand():
    # 0.05 s then 0.03 s, every 0.02 s from each step's start, and each step's end.
    times = sample_grid([("approach", 0.05), ("close", 0.03)], 0.02)
    assert times == pytest.approx([0.02, 0.04, 0.05, 0.07, 0.08], abs=1e-12)
    assert sample_grid([("approach", 0.05)], 0.02, t0=1.0) == pytest.approx([1.02, 1.04, 1.05])


def test_play_holds_each_action_and_stops_at_each_sample(box_diagram):
    simulator = Simulator(box_diagram.diagram)
    simulator.Initialize()
    context = simulator.get_context()
    active = box_diagram.diagram.GetOutputPort("active_action")
    steps = [("approach", 0.05), ("close", 0.03)]
    seen = [(index, name, t, context.get_time(), active.Eval(context)[0])
            for index, name, t in play(simulator, steps, [0.03, 0.05, 0.065])]
    assert [(i, n) for i, n, *_ in seen] == [(0, "approach"), (0, "approach"), (1, "close")]
    # It stops at each sample time, a boundary belonging to the step that ends there.
    assert [s[3] for s in seen] == pytest.approx([0.03, 0.05, 0.065], abs=1e-12)
    # The commander has switched to each step's action by its samples (it ticks every 10 ms).
    assert [s[4] for s in seen] == [action_index("approach"), action_index("approach"),
                                    action_index("close")]
    assert context.get_time() == pytest.approx(0.08, abs=1e-12)  # on to the last step's end
    for _ in play(simulator, [("hold", 0.02)]):
        raise AssertionError("no sample times, no samples")
    assert context.get_time() == pytest.approx(0.10, abs=1e-12)


def test_a_decision_is_read_at_the_end_of_its_period(box_diagram):
    simulator = Simulator(box_diagram.diagram)
    loop = DecisionLoop(box_diagram, simulator)
    draw = TrialDraw(palm_offset_m=(0.0, 0.0, 0.03), yaw_rad=0.0)
    loop.begin(trial_start(box_diagram, draw, "static", box_diagram.config.evaluation))
    start = loop.state()
    decisions = [loop.advance(action_index("approach")) for _ in range(3)]
    assert loop.context.get_time() == pytest.approx(3 * loop.dt)
    state_port = box_diagram.diagram.GetOutputPort("state")
    np.testing.assert_array_equal(decisions[-1].state, state_port.Eval(loop.context))
    # The hand moves under the action: the object's place in the palm changes by millimetres.
    assert np.linalg.norm(decisions[-1].state[:3] - start[:3]) > 0.005
    assert all(d.end is None for d in decisions)  # no grasp yet, nothing lost


def test_a_diagram_with_its_own_learner_refuses_an_action(config):
    from grasp.training import TrainingWorld

    world = TrainingWorld(config)
    loop = DecisionLoop(world.grasp, world.simulator)
    loop.begin(world.start_context(world.grasp, 0))
    with pytest.raises(ValueError, match="own learner chooses"):
        loop.advance(action_index("close"))
    assert loop.advance().state.shape == (32,)  # the learner chooses


def test_an_evaluation_trial_and_the_environment_step_alike(config):
    """Both drive the same loop: the same draw and actions give the same states, bit for bit."""
    config.evaluation.episode_time_s = 0.6
    config.evaluation.standard_shake_time_s = 0.0
    config.learner.episode_time_s = 0.6
    env = GraspEnv(config=config, object="box", condition="moving")
    draw = TrialDraw(palm_offset_m=(0.01, -0.01, 0.03), yaw_rad=0.4, mass_scale=1.2,
                     friction=0.7, direction_rad=1.0, speed_m_per_s=0.2)

    trace = []
    record = run_trial(env.grasp, Simulator(env.grasp.diagram), ScriptedPolicy(), draw,
                       config.evaluation, seed=3, condition="moving", trace=trace)
    assert record["error"] is None
    states = [state for _, state, _, _ in trace]
    observation, _ = env.reset(options={"draw": draw, "condition": "moving"})
    observations = [observation]
    for k in range(len(states) - 1):
        action = ScriptedPolicy().act(k * env.dt, observations[-1])
        observation, *_ = env.step(action)
        observations.append(observation)
    np.testing.assert_array_equal(np.array(observations), np.array(states))


def test_a_sequence_reads_the_reward_at_each_decision_and_probes_on_its_own_grid(box_diagram):
    from grasp.reward import reward_total
    from grasp.simulate import decision_times, run_sequence

    assert decision_times(0.0, 0.35, 0.1) == pytest.approx([0.1, 0.2, 0.3])
    assert decision_times(1.0, 1.3, 0.1) == pytest.approx([1.1, 1.2, 1.3])
    # Probed every 0.03 s, which 0.1 s is not a multiple of: the decisions come in between.
    result = run_sequence(box_diagram, [("approach", 0.25), ("close", 0.1)], 0.03)
    assert [s.time_s for s in result.samples] == pytest.approx(
        sample_grid([("approach", 0.25), ("close", 0.1)], 0.03), abs=1e-12)
    assert result.reward_times == pytest.approx([0.1, 0.2, 0.3], abs=1e-12)
    terms, total = result.reward_rows[:, :5], result.reward_rows[:, 5]
    weights = box_diagram.config.reward
    assert total == pytest.approx([reward_total(t, weights) for t in terms])
    assert np.all(terms[:2, 0] > 0)  # Rp: the approach brings the grasp centre nearer
    # Shorter than a decision: probed, and no reward row.
    short = run_sequence(box_diagram, [("approach", 0.05)], 0.02)
    assert len(short.samples) == 3 and short.reward_rows.shape == (0, 7)
