"""Seeded sweeps of the scripted grasp: start offsets and object turns (slow; pytest -m slow).

The script does not turn the wrist, so the banana is turned only within ±0.5 rad here, where
the script holds it in about 85% of trials (34 of 40 over three seeds); at any angle it is the
case that tells policies apart.
"""

import numpy as np
import pytest
from pydrake.common import RandomGenerator

from grasp.config import load_config
from grasp.diagram import make_grasp_diagram
from grasp.simulate import (SCRIPTED_GRASP, held_grasp_summary, parse_action_sequence,
                            run_sequence)

pytestmark = pytest.mark.slow


def _uniform(generator, low, high):
    return low + (high - low) * generator() / 2.0**32  # mt19937 draws 32-bit integers


@pytest.mark.parametrize("name, yaw_range, trials, required", [
    ("box", np.pi, 10, 10), ("mug", np.pi, 10, 10), ("banana", 0.5, 10, 8)])
def test_scripted_grasp_over_start_offsets_and_turns(name, yaw_range, trials, required):
    generator = RandomGenerator(7)
    held = 0
    for _ in range(trials):
        config = load_config()
        config.scene.object = name
        config.scene.object_yaw_rad = _uniform(generator, -yaw_range, yaw_range)
        config.scene.palm_start_xyz_m = [_uniform(generator, -0.03, 0.03),
                                         _uniform(generator, -0.03, 0.03),
                                         0.2 + _uniform(generator, -0.02, 0.02)]
        result = run_sequence(make_grasp_diagram(config), parse_action_sequence(SCRIPTED_GRASP))
        summary = held_grasp_summary(result)
        held += summary["held"] and summary["slip_m"] < 0.01
        assert summary["hold_object_depth_m"] <= 0.002  # closing impacts may briefly go deeper
    assert held >= required
