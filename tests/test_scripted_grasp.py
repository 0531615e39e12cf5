"""The scripted approach-close-lift-hold grasps each shipped object: it is lifted, held still
in the palm by the thumb and another digit, with no fingertip sunk into anything."""

import numpy as np
import pytest

from grasp.config import load_config
from grasp.diagram import make_grasp_diagram
from grasp.simulate import (SCRIPTED_GRASP, held_grasp_summary, parse_action_sequence,
                            run_sequence)


def scripted_grasp(name, yaw=0.0, config_path=None):
    config = load_config(config_path)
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
    # The firm grip presses each digit's servos at their limit: the box at yaw 0 is squeezed
    # across by the index's and the little finger's tips, about 110 N each, and at the hand's
    # and the object's 100,000 N/m in series (50,000 N/m) point contact sinks 2.3 mm there
    # (4.3 mm at 50,000 N/m a side); the other cases 1.8 mm at most.
    assert summary["max_object_depth_m"] <= 0.0026  # measured: 2.3 mm on the box at yaw 0
    assert summary["max_table_depth_m"] <= 0.002
    # The thumb and another digit press on it through the hold.
    pressing = summary["pressing_N"]
    assert pressing["thumb"] > 0.5
    assert max(pressing[d] for d in ("index", "middle", "ring", "little")) > 0.5


def test_the_hands_contact_forces_carry_the_held_objects_weight():
    """Held still in the air, the object's weight is carried by the hand alone: the sum of
    the hand's contact forces on it is m g upward, and each part presses (positive normal
    force) with no contact outside its friction cone."""
    from grasp.contacts import combined_friction, normal_force_by_part
    from grasp.simulate import GraspProbe
    from sequences import run_on_diagram

    # At yaw 0.7 the box lies across palm and digits and is still at the end of the hold (at
    # yaw 0 the firm grip holds it between thumb, index and middle alone, nearly on a line,
    # and it rolls slowly about that line through the hold, so it is not at rest there).
    grasp, simulator = run_on_diagram(SCRIPTED_GRASP, object_yaw_rad=0.7)
    context = simulator.get_context()
    on_object = [c for c in GraspProbe(grasp).contacts(context) if c.other == "box"]
    mass = grasp.object_body.get_mass(grasp.plant.GetMyContextFromRoot(context))
    weight_W = mass * grasp.plant.gravity_field().gravity_vector()
    total = np.sum([c.f_W for c in on_object], axis=0)
    np.testing.assert_allclose(total, -weight_W, atol=0.03 * np.linalg.norm(weight_W))
    assert all(v > 0 for v in normal_force_by_part(on_object).values())
    inspector = grasp.scene_graph.model_inspector()
    for c in on_object:
        normal = np.dot(c.f_W, c.nhat_W)
        tangential = np.linalg.norm(c.f_W - normal * c.nhat_W)
        mu = combined_friction(inspector, c.hand_geometry, c.other_geometry)
        assert tangential <= 1.01 * mu * normal


def test_pressing_sums_each_parts_forces_along_their_normals():
    from grasp.contacts import HandContact, normal_force_by_part

    def contact(segment, f, n):
        return HandContact(segment, "box", np.zeros(3), np.array(n, float), np.array(f, float),
                           0.001, None, None)
    contacts = [contact("thumb_3", [3, 0, 4], [0, 0, 1]),   # 4 N along the normal
                contact("thumb_2", [0, 2, 0], [0, 1, 0]),   # 2 N
                contact("index_3", [1, 1, 0], [0.6, 0.8, 0]),  # 0.6 + 0.8 = 1.4 N
                contact("palm", [0, 0, -1], [0, 0, -1])]    # 1 N
    assert normal_force_by_part(contacts) == pytest.approx({"thumb": 6.0, "index": 1.4,
                                                            "palm": 1.0})


def test_one_configuration_gives_one_result():
    a, b = scripted_grasp("box", 0.3), scripted_grasp("box", 0.3)
    np.testing.assert_array_equal(a.samples[-1].p_PO_m, b.samples[-1].p_PO_m)


def test_the_soft_grip_changes_only_the_digit_gains_and_squeezes_less():
    from grasp.config import CONFIG_DIR

    path = CONFIG_DIR / "soft_grip.yaml"
    soft, shipped = load_config(path), load_config()
    assert 3 * soft.controller.finger.kp == shipped.controller.finger.kp
    assert soft.controller.thumb.kp == soft.controller.finger.kp  # every digit alike, as it was
    soft.controller.finger = shipped.controller.finger
    soft.controller.thumb = shipped.controller.thumb
    assert repr(soft.plant) == repr(shipped.plant)  # a bound struct, compared by its fields
    soft.plant = shipped.plant
    assert soft == shipped
    # The scripted box grasp, held: the shipped (firm) thumb presses more than half as hard
    # again as the soft one.
    pressing = [held_grasp_summary(scripted_grasp("box", config_path=p))["pressing_N"]["thumb"]
                for p in (path, None)]
    assert pressing[1] > 1.5 * pressing[0]  # measured: 44.7 N against 10.2 N (26.0 N evenly)


def test_light_fingers_push_at_half_the_limit_and_squeeze_the_box_less_deep():
    from grasp import hand
    from grasp.config import CONFIG_DIR

    light = CONFIG_DIR / "light_fingers.yaml"
    limits = {}
    for path in (None, light):
        plant = make_grasp_diagram(load_config(path)).plant
        limits[path] = {name: plant.GetJointActuatorByName(name).effort_limit()
                        for name in hand.HAND_JOINTS}
    for name in hand.HAND_JOINTS:
        finger = name in hand.DIGIT_JOINTS and not name.startswith("thumb")
        assert limits[light][name] == (0.75 if finger else limits[None][name]), name
    assert limits[None]["index_flex3"] == 1.5 and limits[None]["palm_z"] == 60.0  # the model's
    # The scripted box grasp, held (yaw 0): the fingers press with less than half the force
    # and the deepest contact is shallower (measured: 310 N against 131 N, 2.3 mm against
    # 1.1 mm), and the box is still held.
    shipped, lighter = (held_grasp_summary(scripted_grasp("box", config_path=p))
                        for p in (None, light))
    fingers = ("index", "middle", "ring", "little")
    assert lighter["held"]
    assert sum(lighter["pressing_N"][f] for f in fingers) < \
        0.5 * sum(shipped["pressing_N"][f] for f in fingers)
    assert lighter["max_object_depth_m"] < 0.7 * shipped["max_object_depth_m"]


@pytest.mark.parametrize("config_name", [None, "even_thumb.yaml", "soft_grip.yaml"])
def test_the_thumb_servos_take_the_thumb_gains_and_the_fingers_theirs(config_name):
    from grasp import hand
    from sequences import shipped_config

    config = shipped_config(config_name)
    grasp = make_grasp_diagram(config)
    c = config.controller
    for name in hand.DIGIT_JOINTS:
        gains = grasp.plant.GetJointActuatorByName(name).get_controller_gains()
        assert gains.p == (c.thumb.kp if name.startswith("thumb") else c.finger.kp), name
    assert (c.thumb.kp, c.finger.kp) == {None: (8.0, 3.0), "even_thumb.yaml": (3.0, 3.0),
                                         "soft_grip.yaml": (1.0, 1.0)}[config_name]
