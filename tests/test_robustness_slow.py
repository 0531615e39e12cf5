"""Seeded sweeps of the scripted grasp: start offsets and object turns (slow; pytest -m slow).

The script does not turn the wrist, so the banana is turned only within ±0.5 rad here, where
the firm grip holds it in 31 of 40 trials over seeds 7–10 (78%; the soft grip before it 34 of
40 over three seeds); at any angle it is the case that tells policies apart. The firm grip
squeezes: a held box or mug sinks a median 2.3–2.8 mm into the hand at the pair's 25,000 N/m
(seeds 7 and 8), up to 5.0 mm (box) and 7.9 mm (mug) in single trials, past the 2 mm the soft
grip kept; the mug is held in 18 of those 20 trials, the box in all 20.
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
    ("box", np.pi, 10, 10), ("mug", np.pi, 10, 8), ("banana", 0.5, 10, 7)])
def test_scripted_grasp_over_start_offsets_and_turns(name, yaw_range, trials, required):
    generator = RandomGenerator(7)
    held, depths = 0, []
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
        depths.append(summary["hold_object_depth_m"])
    assert held >= required
    # The squeeze, not a contact sunk through: within 3 mm at the median, 1 cm at worst.
    assert np.median(depths) <= 0.003 and max(depths) <= 0.01
