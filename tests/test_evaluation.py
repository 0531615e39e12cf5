"""The grasp judge: lift and shake, and the Wilson interval of a success rate."""

import pytest

from grasp.config import load_config
from grasp.diagram import make_grasp_diagram
from grasp.evaluation import judge_grasp, wilson_interval
from grasp.simulate import parse_action_sequence, run_sequence


@pytest.mark.parametrize("successes, trials, low, high", [
    (5, 10, 0.2366, 0.7634), (0, 10, 0.0, 0.2775), (10, 10, 0.7225, 1.0), (19, 20, 0.7639, 0.9911)])
def test_wilson_interval_matches_worked_values(successes, trials, low, high):
    lo, hi = wilson_interval(successes, trials)
    assert lo == pytest.approx(low, abs=1e-4) and hi == pytest.approx(high, abs=1e-4)


def judged(name, sequence):
    config = load_config()
    config.scene.object = name
    grasp = make_grasp_diagram(config)
    from pydrake.systems.analysis import Simulator
    simulator = Simulator(grasp.diagram)
    run_sequence(grasp, parse_action_sequence(sequence), simulator=simulator)
    return judge_grasp(grasp, simulator)


@pytest.mark.parametrize("name", ["box", "mug"])
def test_a_scripted_grasp_survives_the_lift_and_the_pushes(name):
    result = judged(name, "approach:1.5,close:0.8")
    assert result.lift_success and result.shake_success
    assert result.clearance_after_lift_m > 0.05
    assert result.worst_shift_m < 0.02 and result.worst_turn_rad < 0.26


def test_an_open_hand_lifts_nothing():
    result = judged("box", "approach:1.5,open:0.3")
    assert not result.lift_success and not result.shake_success
    assert result.clearance_after_lift_m < 0.01
