"""The scripted approach-close-lift-hold grasps each shipped object: it is lifted, held still
in the palm by the thumb and another digit, with no fingertip sunk into anything."""

import numpy as np
import pytest

from grasp.config import load_config
from grasp.diagram import make_grasp_diagram
from grasp.simulate import (SCRIPTED_GRASP, held_grasp_summary, parse_action_sequence,
                            run_sequence)


def scripted_grasp(name, yaw=0.0):
    config = load_config()
    config.scene.object = name
    config.scene.object_yaw_rad = yaw
    grasp = make_grasp_diagram(config)
    steps = parse_action_sequence(SCRIPTED_GRASP)
    assert steps[-1] == ("hold", 1.0)
    return run_sequence(grasp, steps)


# The banana lies across the fingers at yaw 0 (its long axis along the palm's width).
@pytest.mark.parametrize("name, yaw", [("box", 0.0), ("box", 0.7), ("mug", 0.0), ("mug", 2.0),
                                       ("banana", 0.0)])
def test_scripted_grasp_lifts_and_holds(name, yaw):
    result = scripted_grasp(name, yaw)
    summary = held_grasp_summary(result)
    hold = result.during(len(result.steps) - 1)
    assert hold[-1].time_s - hold[0].time_s >= 0.95
    assert summary["clearance_m"] >= 0.05, "lifted at least 5 cm off the table"
    assert summary["slip_m"] < 0.01, "under 1 cm of slip relative to the palm"
    assert "thumb" in summary["digits"] and len(summary["digits"]) >= 2
    assert summary["max_object_depth_m"] <= 0.002
    assert summary["max_table_depth_m"] <= 0.002


def test_one_configuration_gives_one_result():
    a, b = scripted_grasp("box", 0.3), scripted_grasp("box", 0.3)
    np.testing.assert_array_equal(a.samples[-1].p_PO_m, b.samples[-1].p_PO_m)
