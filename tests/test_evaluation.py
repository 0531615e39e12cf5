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


def test_eval_command_writes_its_schema(tmp_path, capsys):
    import json

    from grasp.cli import main
    out = tmp_path / "eval.json"
    assert main(["eval", "--policy", "scripted", "--object", "box", "--trials", "2",
                 "--seed", "3", "--json", str(out)]) == 0
    result = json.loads(out.read_text())
    for key in ("object", "trials", "seed", "lift_success_rate", "shake_success_rate",
                "lift_ci95", "shake_ci95", "per_trial", "ranges"):
        assert key in result
    assert result["trials"] == 2 and len(result["per_trial"]) == 2
    for record in result["per_trial"]:
        for key in ("lift_success", "shake_success", "epsilon_at_end", "time_to_grasp_s",
                    "segments_in_contact", "deepest_penetration_m"):
            assert key in record
    assert result["lift_success_rate"] == 1.0  # the script grasps the box
    # One seed, one result.
    again = tmp_path / "again.json"
    main(["eval", "--policy", "scripted", "--trials", "2", "--seed", "3", "--json", str(again)])
    assert json.loads(again.read_text())["per_trial"] == result["per_trial"]


def test_eval_takes_a_policy_file_and_an_sdf_path(tmp_path, capsys):
    import json

    import numpy as np

    from grasp.actions import ACTION_NAMES
    from grasp.cli import main
    from grasp.qfunction import QFunction
    from grasp.state import STATE_NAMES
    q = QFunction(STATE_NAMES, ACTION_NAMES, np.full(29, 0.1), 1e6)
    q.add(np.zeros(29))
    q.values[0, ACTION_NAMES.index("approach")] = 1.0
    q.save(tmp_path / "policy.npz")
    ball = tmp_path / "ball.sdf"
    ball.write_text(
        '<?xml version="1.0"?><sdf version="1.9"><model name="ball"><link name="ball">'
        '<pose>0 0 0.035 0 0 0</pose><inertial><mass>0.1</mass><inertia><ixx>5e-5</ixx>'
        '<iyy>5e-5</iyy><izz>5e-5</izz><ixy>0</ixy><ixz>0</ixz><iyz>0</iyz></inertia>'
        '</inertial><collision name="c"><geometry><sphere><radius>0.035</radius></sphere>'
        '</geometry></collision></link></model></sdf>')
    out = tmp_path / "eval.json"
    assert main(["eval", "--policy", str(tmp_path / "policy.npz"), "--object", str(ball),
                 "--trials", "1", "--json", str(out)]) == 0
    assert json.loads(out.read_text())["object"] == "ball"
    bad = tmp_path / "broken.npz"
    bad.write_bytes(b"not a policy")
    assert main(["eval", "--policy", str(bad), "--trials", "1"]) == 2
    assert "not a readable policy file" in capsys.readouterr().err
