"""The learner system in the diagram: frozen it acts greedily; training it applies SARSA."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from grasp.actions import ACTION_NAMES, action_index
from grasp.config import load_config
from grasp.diagram import make_grasp_diagram
from grasp.learner import LearnerSystem, LearningSettings
from grasp.qfunction import QFunction
from grasp.state import STATE_NAMES

SCALES = np.array([0.01] * 3 + [0.05] * 3 + [0.2] * 3 + [0.2] * 20 + [0.01] * 3)


def run_with(q, settings, seconds):
    config = load_config()
    learner = LearnerSystem(q, config.decision_period_s, settings)
    grasp = make_grasp_diagram(config, learner=learner)
    simulator = Simulator(grasp.diagram)
    context = simulator.get_mutable_context()
    start_state = grasp.diagram.GetOutputPort("state").Eval(context).copy()
    simulator.AdvanceTo(seconds)
    return grasp, context, learner, start_state


def test_frozen_learner_picks_the_greedy_action_and_changes_nothing():
    config = load_config()
    probe = make_grasp_diagram(config)
    start = probe.diagram.GetOutputPort("state").Eval(probe.diagram.CreateDefaultContext())
    q = QFunction(STATE_NAMES, ACTION_NAMES, SCALES, 1e6)  # one state stands for all
    i = q.add(start)
    q.assign(i, action_index("approach"), 1.0)
    before = q.values.copy()
    # The approach first brings the grasp centre over the box (6 cm), then descends.
    grasp, context, learner, _ = run_with(q, LearningSettings(training=False), 0.85)
    assert grasp.diagram.GetOutputPort("action").Eval(context)[0] == action_index("approach")
    assert grasp.diagram.GetOutputPort("active_action").Eval(context)[0] == action_index(
        "approach")
    palm_z = grasp.diagram.GetOutputPort("hand_state").Eval(context)[2]
    start_z = probe.object_top_centre(probe.diagram.CreateDefaultContext())[2] \
        + config.scene.palm_start_from_top_m[2]
    assert palm_z < start_z - 0.03  # it went down toward the box
    np.testing.assert_array_equal(q.values, before)
    assert len(q) == 1 and learner.updates == 0


def test_training_learner_stores_states_and_applies_sarsa_updates():
    q = QFunction(STATE_NAMES, ACTION_NAMES, SCALES, 0.5)
    settings = LearningSettings(training=True, exploration=1.0, learning_rate=0.5, seed=4)
    grasp, context, learner, _ = run_with(q, settings, 1.05)
    # Decisions at 0, 0.1, ..., 1.0: eleven, and an update at each but the first.
    assert learner.updates == 10
    assert len(q) >= 2
    assert np.count_nonzero(q.visits) >= 1 and q.visits.sum() == 10


def test_one_seed_gives_one_training_run():
    results = []
    for _ in range(2):
        q = QFunction(STATE_NAMES, ACTION_NAMES, SCALES, 0.5)
        run_with(q, LearningSettings(exploration=0.5, seed=11), 0.65)
        results.append((q.states.copy(), q.values.copy()))
    np.testing.assert_array_equal(results[0][0], results[1][0])
    np.testing.assert_array_equal(results[0][1], results[1][1])


def test_settings_out_of_range_are_refused():
    with pytest.raises(ValueError, match="exploration must be in"):
        LearningSettings(exploration=1.5)
