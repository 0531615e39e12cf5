"""Basis actions move the hand their way; the state matches poses set by hand."""

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.multibody.math import SpatialVelocity
from pydrake.systems.analysis import Simulator

from grasp import actions, hand
from grasp.diagram import make_grasp_diagram
from grasp.state import (STATE_NAMES, footprint_greatest_width, footprint_least_width,
                         least_width_axes, shape_turn)

J = {name: i for i, name in enumerate(hand.HAND_JOINTS)}
FLEX = [J[f"{d}_flex{k}"] for d in hand.DIGITS for k in (1, 2, 3)]
FINGER_ABD = [J[f"{d}_abd"] for d in hand.FINGERS]
# The corners of a box 10 cm along x, 6 along y, 10 tall, standing at the origin: the wide
# close's and the press's tests work their figures out on it.
WIDE_TEST_BOX = np.array([(x, y, z) for x in (-0.05, 0.05) for y in (-0.03, 0.03)
                          for z in (0.0, 0.1)])
# An object at rest at the origin, unturned (the identity quaternion), still.
AT_REST = np.array([1.0] + [0.0] * 12)


def driven(law, periods, palm_z=0.0, object_state=AT_REST):
    """The hand's 24 targets after `periods` control periods (20 ms) of an action's `law`,
    from every joint at 0 but the palm's height at `palm_z`, the object held at
    `object_state`."""
    q = np.zeros(24)
    q[actions.PALM_Z] = palm_z
    for _ in range(periods):
        q = law(q, np.zeros(48), lambda: object_state, 0.02)
    return q


def _run(config, action, seconds=0.3, start_posture="open", wrist=0.0):
    config.scene.start_posture = start_posture
    config.scene.wrist_start_rad = wrist
    config.scene.palm_start_xyz_m = [0.05, -0.04, 0.25]
    grasp = make_grasp_diagram(config)
    simulator = Simulator(grasp.diagram)
    context = simulator.get_mutable_context()
    grasp.diagram.GetInputPort("action").FixValue(context, [actions.action_index(action)])
    q0 = grasp.diagram.GetOutputPort("hand_state").Eval(context)[:24].copy()
    simulator.AdvanceTo(seconds)
    q1 = grasp.diagram.GetOutputPort("hand_state").Eval(context)[:24].copy()
    return grasp, context, q0, q1


def test_close_flexes_every_digit_and_open_extends_them(config):
    _, _, q0, q1 = _run(config, "close")
    assert np.all(q1[FLEX] - q0[FLEX] > 0.05)
    _, _, q0, q1 = _run(config, "open", start_posture="close")
    assert np.all(q1[FLEX] - q0[FLEX] < -0.05)


def test_abduct_spreads_and_adduct_gathers_the_fingers(config):
    _, _, q0, q1 = _run(config, "abduct")
    assert np.sum(np.abs(q1[FINGER_ABD])) > np.sum(np.abs(q0[FINGER_ABD])) + 0.3
    _, _, q0, q1 = _run(config, "adduct", start_posture="abduct")
    assert np.sum(np.abs(q1[FINGER_ABD])) < np.sum(np.abs(q0[FINGER_ABD])) - 0.3


def test_pinch_brings_thumb_and_index_tips_together(config):
    def tip_gap(grasp, context):
        plant = grasp.plant
        pc = grasp.plant_context(context)
        tips = [plant.EvalBodyPoseInWorld(pc, plant.GetBodyByName(f"{d}_3")).translation()
                for d in ("thumb", "index")]
        return np.linalg.norm(tips[0] - tips[1])
    grasp, context, _, _ = _run(config, "hold", seconds=0.01)
    before = tip_gap(grasp, context)
    grasp, context, _, _ = _run(config, "pinch", seconds=0.8)
    assert tip_gap(grasp, context) < before - 0.03


def test_hold_keeps_the_hand_still(config):
    _, _, q0, q1 = _run(config, "hold")
    np.testing.assert_allclose(q1, q0, atol=2e-3)


@pytest.mark.parametrize("action, direction_H", [
    ("lift", (0, 0, 1)), ("lower", (0, 0, -1)), ("forward", (1, 0, 0)),
    ("back", (-1, 0, 0)), ("left", (0, 1, 0)), ("right", (0, -1, 0))])
def test_palm_moves_in_the_hands_heading(config, action, direction_H):
    wrist = 0.6  # the heading frame is turned: "forward" follows the fingers
    _, _, q0, q1 = _run(config, action, wrist=wrist)
    moved = q1[:3] - q0[:3]
    expected = RotationMatrix.MakeZRotation(wrist).multiply(np.array(direction_H, float))
    assert np.dot(moved, expected) > 0.025  # 0.12 m/s for 0.3 s, less the start-up
    assert np.linalg.norm(moved - np.dot(moved, expected) * expected) < 0.003


def test_wrist_turns_both_ways(config):
    _, _, q0, q1 = _run(config, "turn_ccw")
    assert q1[3] - q0[3] > 0.3
    _, _, q0, q1 = _run(config, "turn_cw")
    assert q1[3] - q0[3] < -0.3


def test_approach_brings_the_grasp_centre_over_the_object(config):
    grasp, context, q0, q1 = _run(config, "approach", seconds=2.0)
    state = grasp.diagram.GetOutputPort("state").Eval(context)
    # The object's centre of mass under the grasp centre, the palm face just above its top.
    np.testing.assert_allclose(state[:2], config.controller.grasp_centre_m, atol=0.003)
    box_top_in_P = state[2] - 0.05  # the box's centre of mass is 5 cm below its top
    expected = hand.PALM_HALF_THICKNESS_M + config.controller.approach_clearance_m
    assert abs(box_top_in_P - expected) < 0.003


@pytest.mark.parametrize("config_name", [None, "tip_pinch.yaml"])
def test_the_pinch_point_lies_between_the_thumbs_and_the_index_tips_in_the_pinch(config_name):
    from sequences import shipped_config

    config = shipped_config(config_name)
    grasp = make_grasp_diagram(config)
    plant = grasp.plant
    context = plant.CreateDefaultContext()
    for posture in ("open", "pinch"):
        for joint, angle in config.controller.postures[posture].items():
            plant.GetJointByName(joint).set_angle(context, angle)
    palm = plant.GetBodyByName("palm").body_frame()
    # A distal segment's end: its capsule runs along the segment's x from its joint.
    ends = [plant.CalcRelativeTransform(context, palm, plant.GetBodyByName(f"{d}_3").body_frame())
            .multiply([length, 0.0, 0.0]) for d, length in (("thumb", 0.021), ("index", 0.02))]
    np.testing.assert_allclose(((ends[0] + ends[1]) / 2)[:2], config.controller.pinch_point_m,
                               atol=0.002)


@pytest.mark.parametrize("name, yaw, narrow", [("thin_cylinder", 0.0, True), ("box", 0.0, False),
                                               ("rod", np.pi / 2, True), ("rod", 0.0, False),
                                               ("bottle", 0.0, True)])
def test_approach_brings_a_narrow_object_under_the_pinch_point(config, name, yaw, narrow):
    # The 2.4 cm cylinder reaches 1.2-1.7 cm from its axis along the palm's axes, under the
    # 1.8 cm of controller.narrow_reach_m; the box 3 cm or more. The 2 cm rod lying across the
    # fingers (turned a quarter turn: its long axis along the palm's y) reaches 1 cm across
    # them, and the palm is held up controller.low_pinch_depth_m (5 cm) above its centre of
    # mass, where on its top the fingertips met the table; lying along the fingers it is
    # brought under the grasp centre as the box is; without the option (0), as before. The
    # bottle's neck, 2.6 cm across and 6 cm tall, is the only part of it within
    # scene.reach_depth_m (3 cm) of its top: its reach is the neck's 1.3 cm, where the whole
    # bottle's (reach_depth_m 0) is its body's 3.5 cm.
    from grasp.objects import resolve_object

    def landed(config):
        grasp = make_grasp_diagram(config, resolve_object(name))
        simulator = Simulator(grasp.diagram)
        context = simulator.get_mutable_context()
        grasp.diagram.GetInputPort("action").FixValue(context, [actions.action_index("approach")])
        simulator.AdvanceTo(3.0)
        return grasp.diagram.GetOutputPort("state").Eval(context)

    config.scene.object = name
    config.scene.object_yaw_rad = yaw
    config.scene.palm_start_xyz_m = [0.0, 0.0, 0.3]
    state = landed(config)
    under = config.controller.pinch_point_m if narrow else config.controller.grasp_centre_m
    np.testing.assert_allclose(state[:2], under, atol=0.003)
    gap = state[STATE_NAMES.index("gap_PO_z")]
    on_top = hand.PALM_HALF_THICKNESS_M + config.controller.approach_clearance_m
    if name == "rod" and narrow:
        # The rod's centre of mass 1 cm under its top (gap_PO_z: from the palm's centre).
        assert state[2] == pytest.approx(config.controller.low_pinch_depth_m, abs=0.003)
        assert gap == pytest.approx(config.controller.low_pinch_depth_m - 0.01, abs=0.003)
        config.controller.low_pinch_depth_m = 0.0
        state = landed(config)
        np.testing.assert_allclose(state[:2], config.controller.grasp_centre_m, atol=0.003)
        assert state[STATE_NAMES.index("gap_PO_z")] == pytest.approx(on_top, abs=0.003)
    else:
        assert gap == pytest.approx(on_top, abs=0.003)
    tall = name in ("thin_cylinder", "bottle")  # controller.tall_height_m being 12.5 cm
    if name == "bottle":
        assert state[STATE_NAMES.index("e_PO_x")] == pytest.approx(0.013, abs=0.001)
        config.scene.reach_depth_m = 0.0  # the whole bottle: its body's reach
        state = landed(config)
        assert state[STATE_NAMES.index("e_PO_x")] == pytest.approx(0.035, abs=0.001)
        np.testing.assert_allclose(state[:2], config.controller.tall_grasp_centre_m, atol=0.003)
    config.controller.narrow_reach_m = 0.0  # never: the grasp centre for every object (the
    # 15 cm cylinder's and the bottle's a tall object's)
    centre = config.controller.tall_grasp_centre_m if tall else config.controller.grasp_centre_m
    np.testing.assert_allclose(landed(config)[:2], centre, atol=0.003)


def test_an_object_goes_under_the_pinch_if_thin_across_its_least_width_and_the_fingers():
    # Footprints worked by hand, seen from a palm at wrist 0 (its y axis along -y of the
    # world), narrow_reach_m 1.8 cm: a 25 x 2 cm rod reaches 1 cm across its long axis; a
    # 2.4 cm square at most 1.2 (|cos| + |sin|) <= 1.7 cm along the palm's axes.
    R_WP = hand.palm_pose([0.0, 0.0, 0.3, 0.0]).rotation()
    com = np.zeros(3)

    def under(length, width, angle, across=True):
        return actions.under_the_pinch(R_WP, _rectangle(length, width, angle), com, 0.018, across)

    assert under(0.25, 0.02, np.pi / 2)  # across the fingers
    assert under(0.25, 0.02, np.pi / 2 + 0.3)  # 0.3 rad off: within THIN_ACROSS_RAD, 0.35
    assert not under(0.25, 0.02, np.pi / 2 + 0.4)
    assert not under(0.25, 0.02, 0.0)  # along the fingers
    assert not under(0.25, 0.04, np.pi / 2)  # 2 cm across: not under 1.8
    for angle in (0.0, 0.7, 2.0):  # a 2.4 cm square, a pen standing: any way round
        assert under(0.024, 0.024, angle)
    assert not under(0.04, 0.04, 0.0)
    assert not under(0.25, 0.02, np.pi / 2, across=False)  # without the low pinch: as before
    assert under(0.024, 0.024, 0.7, across=False)
    assert not actions.under_the_pinch(R_WP, _rectangle(0.25, 0.02, np.pi / 2), com, 0.0)


def test_the_quick_width_bound_never_calls_a_thin_footprint_wide():
    def xy(length, width, angle):
        return _rectangle(length, width, angle)[:, :2]

    # Worked by hand (the bound: the least reach over 32 sampled directions, less π/64 of the
    # farthest corner's distance): the 6 cm box, 3 − 4.24 π/64 = 2.79 cm clear of 1.8; a
    # 4 x 3.9 cm footprint, 1.95 − 2.80 π/64 = 1.81 cm, just clear; a 3.8 cm square, 1.9 −
    # 2.69 π/64 = 1.77 cm, not clear (wide, but left to the least width); a rod never.
    assert actions._surely_wide(xy(0.06, 0.06, 0.3), 0.018)
    assert actions._surely_wide(xy(0.04, 0.039, 0.0), 0.018)
    assert not actions._surely_wide(xy(0.038, 0.038, 0.0), 0.018)
    assert not actions._surely_wide(xy(0.25, 0.02, 1.0), 0.018)
    # Against the least width itself, on footprints of every shape and size about 1.8 cm.
    rng = np.random.default_rng(3)
    quick = 0
    for _ in range(3000):
        points = rng.normal(size=(int(rng.integers(3, 40)), 2)) * rng.uniform(0.005, 0.06, 2)
        _, across, _ = least_width_axes(points)
        wide = np.abs(points @ across).max() >= 0.018
        if actions._surely_wide(points, 0.018):
            quick += 1
            assert wide
    assert 1000 < quick < 3000  # the bound decides most, and not all


def _palm_above_landing_after_approach(config, seconds):
    """How far the palm face is above its landing height (m), and the grasp centre from over
    the box's centre of mass, after `seconds` of `approach` from the far corner of the
    evaluation's start ranges (3 cm across on x and y, 2 cm higher than the middle)."""
    e = config.evaluation
    config.scene.palm_start_from_top_m = [e.palm_start_from_top_m[0] + e.palm_across_m,
                                          e.palm_start_from_top_m[1] + e.palm_across_m,
                                          e.palm_start_from_top_m[2] + e.palm_height_m]
    grasp = make_grasp_diagram(config)
    simulator = Simulator(grasp.diagram)
    context = simulator.get_mutable_context()
    grasp.diagram.GetInputPort("action").FixValue(context, [actions.action_index("approach")])
    simulator.AdvanceTo(seconds)
    state = grasp.diagram.GetOutputPort("state").Eval(context)
    landed_z = 0.05 + hand.PALM_HALF_THICKNESS_M + config.controller.approach_clearance_m
    return state[2] - landed_z, np.linalg.norm(state[:2] - config.controller.grasp_centre_m)


def test_the_learner_alones_approach_lands_in_one_decision_from_the_far_corner(config):
    # The learner alone decides every 0.5 s and approaches at 0.24 m/s: one `approach` brings
    # the palm onto the top (4.2 cm across, then down, with the servo's lag).
    assert config.demo.alone_decision_period_s == 0.5
    config.controller.approach_speed_m_per_s = config.demo.alone_approach_speed_m_per_s
    height, across = _palm_above_landing_after_approach(config, 0.5)
    assert abs(height) < 0.004 and across < 0.004
    # At the controller's own speed (the other palm moves', 0.12 m/s) it is still up there.
    config.controller.approach_speed_m_per_s = config.controller.palm_speed_m_per_s
    height, _ = _palm_above_landing_after_approach(config, 0.5)
    assert height > 0.015


def test_action_input_must_name_a_basis_action(config):
    grasp = make_grasp_diagram(config)
    simulator = Simulator(grasp.diagram)
    grasp.diagram.GetInputPort("action").FixValue(simulator.get_mutable_context(), [99.0])
    with pytest.raises(ValueError, match="action input must be an integer"):
        simulator.AdvanceTo(0.02)
    with pytest.raises(actions.UnknownActionError, match="wiggle"):
        actions.action_index("wiggle")


def test_a_turn_climbs_to_its_clearance_above_an_object_beside_the_palm(config):
    """A 10 cm box on the table (its top at 0.1 m) 10 cm beside the palm's centre, beyond the
    palm's 4.5 cm half-side, turned at 1.5 rad/s for one 20 ms period: the wrist target turns
    0.03 rad; with `turn_clearance_m` 4.5 cm the palm target climbs at the palm's speed (2.4 mm)
    toward 0.1 + 0.045 + 0.0125 m (the palm's half-thickness), and stops there. Under the
    palm, or with no clearance, the turn leaves the palm where it was."""
    corners = np.array([(x, y, z) for x in (-0.03, 0.03) for y in (-0.03, 0.03)
                        for z in (0.0, 0.1)])
    box_state = np.zeros(13)
    box_state[0] = 1.0  # upright, its frame at the table's surface
    box_state[4] = 0.10  # 10 cm along x from the palm, which the measured state puts at 0
    c = config.controller
    c.turn_clearance_m = 0.045
    laws = actions.make_action_laws(c, corners, np.array([0.0, 0.0, 0.05]))
    q_d = np.zeros(24)
    q_d[2] = 0.14  # the palm 2.75 cm above the box's top
    q = laws["turn_cw"](q_d, np.zeros(48), lambda: box_state, 0.02)
    assert q[3] == pytest.approx(-1.5 * 0.02)
    assert q[2] == pytest.approx(0.14 + c.palm_speed_m_per_s * 0.02)
    safe = 0.1 + 0.045 + hand.PALM_HALF_THICKNESS_M
    q_d[2] = safe - 0.001  # a millimetre short: it climbs that millimetre, not the whole step
    assert laws["turn_ccw"](q_d, np.zeros(48), lambda: box_state, 0.02)[2] == pytest.approx(safe)
    q_d[2] = 0.2  # above it: the turn does not lower the palm
    assert laws["turn_ccw"](q_d, np.zeros(48), lambda: box_state, 0.02)[2] == 0.2
    q_d[2] = 0.14
    under = box_state.copy()
    under[4] = 0.04  # its centre of mass within the palm's face
    assert laws["turn_cw"](q_d, np.zeros(48), lambda: under, 0.02)[2] == 0.14
    c.turn_clearance_m = 0.0
    plain = actions.make_action_laws(c, corners, np.zeros(3))["turn_cw"]
    assert np.array_equal(np.delete(plain(q_d, np.zeros(48), lambda: box_state, 0.02), 3),
                          np.delete(q_d, 3))


def test_close_drives_a_wide_objects_thumb_to_the_wide_posture(config):
    """With `wide_close_width_m` 7.5 cm, `close` moves the thumb toward `close_wide`'s angles
    on an object 8 cm across its footprint's least width, the fingers toward `close`'s as
    always; on one 7 cm across, toward `close`'s, as with the option off. The footprint's
    least width, worked by hand on a box 10 cm along x, 6 along y, 10 tall: 6 cm, whatever
    its turn about the vertical; stood on its side (a quarter turn about x) 10 × 10 cm, so
    10; turned an eighth of a turn about x, 10 cm along x and (6 + 10)/√2 = 11.3 across."""
    box = WIDE_TEST_BOX
    assert footprint_least_width(RotationMatrix(), box) == pytest.approx(0.06)
    assert footprint_least_width(RotationMatrix.MakeZRotation(0.7), box) == pytest.approx(0.06)
    assert footprint_least_width(RotationMatrix.MakeXRotation(np.pi / 2), box) == \
        pytest.approx(0.10)
    assert footprint_least_width(RotationMatrix.MakeXRotation(np.pi / 4), box) == \
        pytest.approx(0.10)
    assert footprint_least_width(RotationMatrix(), np.zeros((8, 3))) == 0.0
    c = config.controller
    c.wide_close_width_m = 0.075
    thumb_joints = [f"thumb_{j}" for j in ("abd", "flex1", "flex2", "flex3")]
    thumb = [J[j] for j in thumb_joints]
    index = [J[f"index_flex{k}"] for k in (1, 2, 3)]

    def closed(least_width_m):  # 2 s: every joint reaches its goal
        return driven(actions.make_action_laws(c, box, np.zeros(3), least_width_m)["close"],
                      100)

    goals_wide = [c.postures["close_wide"][j] for j in thumb_joints]
    goals_close = [c.postures["close"][j] for j in thumb_joints]
    assert goals_wide != goals_close
    np.testing.assert_allclose(closed(0.08)[thumb], goals_wide, atol=1e-12)
    np.testing.assert_allclose(closed(0.08)[index], [1.2, 1.4, 1.0], atol=1e-12)
    np.testing.assert_allclose(closed(0.07)[thumb], goals_close, atol=1e-12)
    c.wide_close_width_m = 0.0
    np.testing.assert_allclose(closed(0.08)[thumb], goals_close, atol=1e-12)


def test_the_reach_is_read_from_the_geometries_near_the_top():
    """`objects.top_part_corners`, worked by hand on a bottle of two boxes: a body 7 × 7 cm,
    14 cm tall, and on it a neck 2.6 × 2.6 cm, 6 cm tall (tops at 14 and 20 cm). Within 5.3 cm
    of the top only the neck reaches: its box alone, 1.3 cm from the axis; within 7 cm both,
    3.5 cm, as with a depth of 0 (every geometry). Laid on its side (a quarter turn about x),
    the body's top at 3.5 cm and the neck's at 1.3 cm: both within 5.3 cm."""
    from grasp.objects import bounding_box_corners, top_part_corners

    def box(half_x, half_y, z0, z1):
        return bounding_box_corners(np.array([(-half_x, -half_y, z0), (half_x, half_y, z1)]))

    obb = np.vstack([box(0.035, 0.035, 0.0, 0.14), box(0.013, 0.013, 0.14, 0.20)])
    upright = RotationMatrix()
    np.testing.assert_allclose(top_part_corners(obb, upright, 0.053),
                               box(0.013, 0.013, 0.14, 0.20))
    for depth in (0.07, 0.0):
        np.testing.assert_allclose(top_part_corners(obb, upright, depth),
                                   box(0.035, 0.035, 0.0, 0.20))
    np.testing.assert_allclose(top_part_corners(obb, RotationMatrix.MakeXRotation(np.pi / 2),
                                                0.053), box(0.035, 0.035, 0.0, 0.20))
    # The state reads the reach from them: the palm 30 cm up, wrist at 0, the bottle upright.
    from grasp.state import grasp_state
    x = np.zeros(13)
    x[0] = 1.0
    state = grasp_state(np.r_[0.0, 0.0, 0.3, np.zeros(45)], x, np.array([0.0, 0.0, 0.07]), box(
        0.035, 0.035, 0.0, 0.20), reach_corners_B=top_part_corners(obb, upright, 0.053))
    np.testing.assert_allclose(state[-2:], [0.013, 0.013], atol=1e-12)


def test_a_geometry_reaching_below_the_depth_is_cut_where_that_narrows_it():
    """`objects.top_part_corners` with the geometries' hull points, worked by hand. A cone of
    24 sides, 8 cm across and 10 cm tall (the test set's mesh): cut 3 cm under its tip, its
    edges from the tip to the base's vertices on x and y cross the cut 4 × 3/10 = 1.2 cm from
    the axis. An upright cylinder cut is as wide as whole: its own box, exactly. A ball 9 cm
    across cut 3 cm under its top: a circle of √(4.5² − 1.5²) = 4.243 cm (its points sampled
    every 7.5°: within 0.5%). Without hull points each counts whole, as before."""
    from grasp.objects import (_circle_points, _sphere_points, bounding_box_corners,
                               top_part_corners)

    def box(half_x, half_y, z0, z1):
        return bounding_box_corners(np.array([(-half_x, -half_y, z0), (half_x, half_y, z1)]))

    upright = RotationMatrix()
    cone = np.vstack([_circle_points(0.04, 0.0, count=24), [(0.0, 0.0, 0.10)]])
    cone_box = box(0.04, 0.04, 0.0, 0.10)
    np.testing.assert_allclose(top_part_corners(cone_box, upright, 0.03, [cone]),
                               box(0.012, 0.012, 0.07, 0.10), atol=1e-12)
    np.testing.assert_array_equal(top_part_corners(cone_box, upright, 0.03), cone_box)
    cylinder = np.vstack([_circle_points(0.02, z) for z in (0.0, 0.15)])
    cylinder_box = box(0.02, 0.02, 0.0, 0.15)
    np.testing.assert_array_equal(top_part_corners(cylinder_box, upright, 0.03, [cylinder]),
                                  cylinder_box)
    ball, ball_box = 0.045 * _sphere_points(), box(0.045, 0.045, -0.045, 0.045)
    cut = top_part_corners(ball_box, upright, 0.03, [ball])
    np.testing.assert_allclose(cut.max(axis=0)[:2], [0.04243] * 2, rtol=0.005)
    np.testing.assert_allclose(cut[:, 2].min(), 0.015, atol=1e-12)
    # Cut 5 cm under its top the ball is cut below its equator: as wide as whole.
    np.testing.assert_array_equal(top_part_corners(ball_box, upright, 0.05, [ball]), ball_box)
    # Turned in its link, its box's corners reach 4.5·√3 = 7.8 cm up, but the ball 4.5 cm:
    # the cut is taken under the ball's own top (its points: within their spacing).
    turned = RotationMatrix(RollPitchYaw(0.3, 0.5, 0.2)).matrix()
    cut = top_part_corners(ball_box @ turned.T, upright, 0.03, [ball @ turned.T])
    np.testing.assert_allclose(cut.max(axis=0)[:2], [0.04243] * 2, rtol=0.01)
    np.testing.assert_allclose(cut[:, 2].min(), 0.015, atol=2e-4)
    # A flat square (a sheet on edge, 4 cm wide and tall), cut 1 cm under its top: its
    # corners' pairs, no hull to take, give the cut's box, as wide as whole: whole.
    sheet = np.array([(-0.02, 0.0, 0.0), (0.02, 0.0, 0.0), (-0.02, 0.0, 0.04), (0.02, 0.0, 0.04)])
    sheet_box = bounding_box_corners(sheet)
    np.testing.assert_array_equal(top_part_corners(sheet_box, upright, 0.01, [sheet]), sheet_box)
    # ... and a flat triangle, its tip up, 4 cm wide and tall: 1 cm wide 1 cm under its tip.
    triangle = np.array([(-0.02, 0.0, 0.0), (0.02, 0.0, 0.0), (0.0, 0.0, 0.04)])
    np.testing.assert_allclose(top_part_corners(bounding_box_corners(triangle), upright, 0.01,
                                                [triangle])[:, 0], [-0.005] * 4 + [0.005] * 4,
                               atol=1e-12)
    # The cone and a cap 1 cm across on it (from 10.5 to 11.5 cm): the cap, wholly within 3 cm
    # of the top, counts whole; the cone is cut 1.5 cm under its tip, 4 × 1.5/10 = 0.6 cm from
    # its axis, wider than the cap.
    cap = box(0.005, 0.005, 0.105, 0.115)
    both = top_part_corners(np.vstack([cone_box, cap]), upright, 0.03, [cone, cap])
    np.testing.assert_allclose(both, box(0.006, 0.006, 0.085, 0.115), atol=1e-12)


def test_each_shapes_hull_points_span_its_own_box():
    """`objects.collision_hull_points` for each shape a user's SDF may hold, posed in its link:
    they lie within the geometry's own oriented box, in the body frame; a box's are its box's
    corners, and a mesh's the vertices of Drake's hull of it."""
    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
    from pydrake.systems.framework import DiagramBuilder

    from grasp import test_set
    from grasp.objects import (add_package, collision_hull_points, collision_obb_corners,
                               package_url)

    shapes = ["<box><size>0.02 0.04 0.06</size></box>",
              "<cylinder><radius>0.02</radius><length>0.1</length></cylinder>",
              "<sphere><radius>0.03</radius></sphere>",
              "<capsule><radius>0.01</radius><length>0.05</length></capsule>",
              "<ellipsoid><radii>0.01 0.02 0.03</radii></ellipsoid>",
              f"<mesh><uri>{package_url(test_set.FOLDER + '/cone.obj')}</uri></mesh>"]
    collisions = "".join(f"<collision name='c{k}'><pose>0.1 {k * 0.1} 0 0.3 0.2 0.1</pose>"
                         f"<geometry>{shape}</geometry></collision>"
                         for k, shape in enumerate(shapes))
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.001)
    parser = Parser(plant)
    add_package(parser)
    parser.AddModelsFromString(f"<sdf version='1.9'><model name='m'><link name='l'>{collisions}"
                               "</link></model></sdf>", "sdf")
    plant.Finalize()
    body = plant.GetBodyByName("l")
    points = collision_hull_points(plant, scene_graph, body)
    boxes = collision_obb_corners(plant, scene_graph, body).reshape(-1, 8, 3)
    assert len(points) == len(shapes) == len(boxes)
    for shape, p, b in zip(shapes, points, boxes):
        # The box's corners in the body frame bound the turned shape's points...
        lo, hi = b.min(axis=0), b.max(axis=0)
        assert (p.min(axis=0) >= lo - 1e-9).all() and (p.max(axis=0) <= hi + 1e-9).all(), shape
    # ... and a box's points are its box's corners, the cone's the 25 vertices of its mesh's
    # hull (the mesh's 26 less the base's centre, which lies in the base).
    np.testing.assert_allclose(np.sort(points[0], axis=0), np.sort(boxes[0], axis=0),
                               atol=1e-12)
    assert len(points[5]) == 25


def test_pinch_drives_a_thin_uprights_digits_to_the_firm_pinch(config):
    """With `firm_pinch_width_m` 4.5 cm, `pinch` moves the thumb's and the index's first joints
    and the index's second toward `pinch_firm`'s angles on an object whose footprint is no
    wider than that in any direction, the other joints toward `pinch`'s; on a wider one, and
    with the option off, toward `pinch`'s. The footprint's greatest width, worked by hand: a
    pen's box 1.2 × 1.2 cm, 14 cm tall, standing, its diagonal 1.2√2 = 1.70 cm whatever its
    turn about the vertical; laid on its side (a quarter turn about x), 14.05 cm, the diagonal
    of 1.2 × 14; the box above, √(10² + 6²) = 11.66 cm."""
    pen = np.array([(x, y, z) for x in (-0.006, 0.006) for y in (-0.006, 0.006)
                    for z in (0.0, 0.14)])
    assert footprint_greatest_width(RotationMatrix(), pen) == pytest.approx(0.012 * np.sqrt(2))
    assert footprint_greatest_width(RotationMatrix.MakeZRotation(0.7), pen) == \
        pytest.approx(0.012 * np.sqrt(2))
    assert footprint_greatest_width(RotationMatrix.MakeXRotation(np.pi / 2), pen) == \
        pytest.approx(np.hypot(0.012, 0.14))
    assert footprint_greatest_width(RotationMatrix(), WIDE_TEST_BOX) == \
        pytest.approx(np.hypot(0.10, 0.06))
    c = config.controller
    c.firm_pinch_width_m = 0.045
    joints = [f"thumb_{j}" for j in ("abd", "flex1", "flex2", "flex3")] + \
        [f"index_flex{k}" for k in (1, 2, 3)] + ["middle_flex1"]

    def pinched(greatest_width_m):  # 2 s: every joint reaches its goal
        law = actions.make_action_laws(c, pen, np.zeros(3), 0.012, 0.14, greatest_width_m)
        return driven(law["pinch"], 100)[[J[j] for j in joints]]

    firm = {**c.postures["pinch"], **c.postures["pinch_firm"]}
    goals_firm = [firm[j] for j in joints]
    goals_pinch = [c.postures["pinch"][j] for j in joints]
    # Only the thumb's flex1 and the index's flex1, flex2 differ (0.5 → 0.7, 0.9 → 1.1, 1.0).
    assert [j for j, a, b in zip(joints, goals_firm, goals_pinch) if a != b] == \
        ["thumb_flex1", "index_flex1", "index_flex2"]
    np.testing.assert_allclose(pinched(0.017), goals_firm, atol=1e-12)
    np.testing.assert_allclose(pinched(0.045), goals_firm, atol=1e-12)  # the threshold counts
    np.testing.assert_allclose(pinched(0.046), goals_pinch, atol=1e-12)
    c.firm_pinch_width_m = 0.0
    np.testing.assert_allclose(pinched(0.017), goals_pinch, atol=1e-12)


def test_the_approach_lands_on_a_wide_objects_top_pressed(config):
    """`approach` brings the palm down until its face is `approach_clearance_m` above the
    object's top; on a wide object (`wide_close_width_m`), `wide_press_m` lower. Worked by
    hand on the box above, 10 cm tall, at rest at the origin: the palm's height (its frame at
    the middle of its thickness) ends at 0.10 + 0.004 + 0.0125 = 0.1165 m, and 1 cm lower,
    0.1065 m, pressed, where the box counts as wide."""
    box = WIDE_TEST_BOX
    c = config.controller
    c.approach_clearance_m, c.wide_close_width_m, c.wide_press_m = 0.004, 0.075, 0.01
    assert hand.PALM_HALF_THICKNESS_M == 0.0125

    def landed(least_width_m):  # 8 s: across, then down, 2.4 mm a step
        return driven(actions.make_action_laws(c, box, np.zeros(3), least_width_m)["approach"],
                      400, palm_z=0.3)

    wide, narrow = landed(0.08), landed(0.07)
    assert wide[actions.PALM_Z] == pytest.approx(0.1065, abs=1e-12)
    assert narrow[actions.PALM_Z] == pytest.approx(0.1165, abs=1e-12)
    # Only its height differs: the grasp centre is brought over the object's centre either way.
    np.testing.assert_allclose(wide[:2], narrow[:2], atol=1e-12)
    c.wide_press_m = 0.0
    assert landed(0.08)[actions.PALM_Z] == pytest.approx(0.1165, abs=1e-12)


def test_the_approach_brings_a_tall_object_nearer_the_thumb(config):
    """`approach` brings the grasp centre over the object's centre of mass: on an object at
    least `tall_height_m` tall, `tall_grasp_centre_m`'s. Worked by hand on a box 6 × 6 cm
    across and 20 cm tall, its base at the origin, the wrist unturned (the palm's x along the
    world's): the palm's centre ends 6 cm behind the object's, at x = -0.06 m, or 5 cm,
    x = -0.05 m, where it counts as tall; its face 4 mm above the top either way, at
    0.20 + 0.004 + 0.0125 = 0.2165 m."""
    box = np.array([(x, y, z) for x in (-0.03, 0.03) for y in (-0.03, 0.03) for z in (0.0, 0.2)])
    c = config.controller
    c.approach_clearance_m, c.grasp_centre_m = 0.004, [0.06, 0.0]
    c.tall_height_m, c.tall_grasp_centre_m = 0.125, [0.05, 0.0]

    def landed(height_m):
        return driven(actions.make_action_laws(c, box, np.array([0.0, 0.0, 0.1]), 0.06,
                                               height_m)["approach"], 500, palm_z=0.4)

    tall, short = landed(0.20), landed(0.11)  # q[0], q[1]: the palm's x and y
    assert tall[0] == pytest.approx(-0.05, abs=1e-12)
    assert short[0] == pytest.approx(-0.06, abs=1e-12)
    for q in (tall, short):
        assert q[1] == pytest.approx(0.0, abs=1e-12)
        assert q[actions.PALM_Z] == pytest.approx(0.2165, abs=1e-12)
    assert actions.object_grasp_centre_m(c, 0.125) == [0.05, 0.0]  # the threshold counts
    c.tall_height_m = 0.0
    assert landed(0.20)[0] == pytest.approx(-0.06, abs=1e-12)


def test_close_drives_a_tall_objects_fingers_at_their_own_speed(config):
    """With `tall_finger_speed_rad_per_s` 1.5 rad/s, `close` moves the four fingers' joints
    1.5 × 0.02 = 0.03 rad a control period on an object at least `tall_height_m` tall, and
    3 × 0.02 = 0.06 rad on a shorter one (`finger_speed_rad_per_s`); the thumb's at its own
    6 × 0.02 = 0.12 rad either way. Both end at the close posture's goals. A narrow upright
    (its footprint's corners less than 2√2 `narrow_reach_m` = 5.09 cm apart), however tall,
    and the other finger actions keep the fingers' speed."""
    c = config.controller
    c.finger_speed_rad_per_s, c.thumb_speed_rad_per_s = 3.0, 6.0
    c.tall_height_m, c.tall_finger_speed_rad_per_s = 0.125, 1.5
    c.narrow_reach_m = 0.018
    box = np.array([(x, y, z) for x in (-0.03, 0.03) for y in (-0.03, 0.03) for z in (0.0, 0.2)])
    fingers = [J[f"{d}_flex{k}"] for d in hand.FINGERS for k in (1, 2, 3)]
    thumb = [J["thumb_flex1"], J["thumb_flex2"]]

    def closing(height_m, periods, action="close", greatest_width_m=0.085):
        return driven(actions.make_action_laws(c, box, np.zeros(3), 0.06, height_m,
                                               greatest_width_m)[action], periods)

    np.testing.assert_allclose(closing(0.20, 1)[fingers], 0.03, atol=1e-12)
    np.testing.assert_allclose(closing(0.125, 1)[fingers], 0.03, atol=1e-12)  # the threshold
    np.testing.assert_allclose(closing(0.11, 1)[fingers], 0.06, atol=1e-12)
    np.testing.assert_allclose(closing(0.20, 1, greatest_width_m=0.0509)[fingers], 0.06,
                               atol=1e-12)  # a narrow upright
    np.testing.assert_allclose(closing(0.20, 1, greatest_width_m=0.0510)[fingers], 0.03,
                               atol=1e-12)
    for height_m in (0.20, 0.11):
        np.testing.assert_allclose(closing(height_m, 1)[thumb], 0.12, atol=1e-12)
        goals = [c.postures["close"][name] for name in np.array(hand.HAND_JOINTS)[fingers]]
        np.testing.assert_allclose(closing(height_m, 100)[fingers], goals, atol=1e-12)
    # `pinch` on the tall object: the index at the fingers' speed, as on any object.
    assert closing(0.20, 1, "pinch")[J["index_flex1"]] == pytest.approx(0.06, abs=1e-12)
    c.tall_finger_speed_rad_per_s = 0.0  # off: the fingers' speed on every object
    np.testing.assert_allclose(closing(0.20, 1)[fingers], 0.06, atol=1e-12)


def test_a_basis_action_steps_the_command_and_bounds_the_palms_lead(config):
    """`lift` at 0.12 m/s for one 20 ms period raises the palm target 2.4 mm; a target that
    would run more than the lead limit ahead of the measured palm is held back to it."""
    laws = actions.make_action_laws(config.controller, np.zeros((8, 3)), np.zeros(3))
    lower, upper = np.full(24, -10.0), np.full(24, 10.0)
    lift = actions.BasisAction("lift", laws["lift"], 0.02, lower, upper, max_palm_lead_m=0.01)
    command = np.zeros(48)
    command[2] = 0.1  # palm z target
    hand_state = np.zeros(48)
    hand_state[2] = 0.1  # the palm is where its target is
    step = config.controller.palm_speed_m_per_s * 0.02
    next_command = lift.next_command(command, hand_state, object_state=None)
    assert next_command[2] == pytest.approx(0.1 + step)
    assert next_command[26] == pytest.approx(step / 0.02)  # v_d of palm z
    assert np.array_equal(np.delete(next_command, [2, 26]), np.zeros(46))
    hand_state[2] = 0.095  # the palm lags 5 mm: the target may lead it by 10 mm at most
    command[2] = 0.104
    assert lift.next_command(command, hand_state, None)[2] == pytest.approx(0.105)
    with pytest.raises(ValueError, match="basis actions must be hold, open"):
        actions.HandCommander([lift], 0.02, np.zeros(24), np.zeros(4), np.ones(24))


def test_state_matches_an_object_pose_and_velocity_set_by_hand(config):
    grasp = make_grasp_diagram(config)  # the box
    p_BoBcm = grasp.object_body.default_com()
    plant = grasp.plant
    context = grasp.diagram.CreateDefaultContext()
    pc = grasp.plant_context(context)
    q = np.zeros(24)
    q[:4] = [0.1, 0.2, 0.3, np.pi / 2]  # palm at (0.1, 0.2, 0.3), turned 90° left
    q[FLEX] = np.linspace(0.1, 1.5, 15)
    q[[J[f"{d}_abd"] for d in hand.DIGITS]] = [0.5, -0.1, 0.0, 0.1, 0.2]
    plant.SetPositions(pc, grasp.hand_instance, q)
    # Worked by hand: R_WP = Rz(90°) Rx(180°) has columns x_P = y_W, y_P = x_W, z_P = -z_W.
    R_WP = np.array([[0, 1, 0], [1, 0, 0], [0, 0, -1]], dtype=float)
    # The angles are taken in the heading frame H = Rz(90°): the object tilted by roll 0.2 and
    # pitch -0.1 and turned 0.3 rad beyond the hand's heading.
    R_WO = RotationMatrix.MakeZRotation(np.pi / 2) @ RollPitchYaw(0.2, -0.1, 0.3).ToRotationMatrix()
    p_WO = np.array([0.1 + 0.02, 0.2 + 0.03, 0.3 - 0.05])  # centre of mass
    p_WBo = p_WO - R_WO.multiply(p_BoBcm)
    plant.SetFreeBodyPose(pc, grasp.object_body, RigidTransform(R_WO, p_WBo))
    v_WO = np.array([0.1, -0.2, 0.3])
    plant.SetFreeBodySpatialVelocity(pc, grasp.object_body,
                                     SpatialVelocity(w=[0, 0, 0], v=v_WO))
    state = grasp.diagram.GetOutputPort("state").Eval(context)
    names = dict(zip(STATE_NAMES, state))
    # p_PO = R_PW (p_WO - p_WP): world (0.02, 0.03, -0.05) -> palm (0.03, 0.02, 0.05).
    np.testing.assert_allclose(state[:3], [0.03, 0.02, 0.05], atol=1e-12)
    np.testing.assert_allclose(state[3:6], [-0.2, 0.1, -0.3], atol=1e-12)
    np.testing.assert_allclose(state[6:9], [0.2, -0.1, 0.3], atol=1e-9)
    np.testing.assert_allclose(state[9:24], np.linspace(0.1, 1.5, 15), atol=1e-12)
    np.testing.assert_allclose(state[24:29], [0.5, -0.1, 0.0, 0.1, 0.2], atol=1e-12)
    assert names["q_thumb_1"] == pytest.approx(0.1) and names["f_thumb"] == pytest.approx(0.5)
    # Upright and turned 1 rad in the world, with the hand turned 90°: yaw_HO = 1 − π/2, and a
    # hair of tilt either way leaves roll near 0 (in P itself it would jump between ±π).
    for tilt in (1e-6, -1e-6):
        R_WO = RotationMatrix.MakeZRotation(1.0) @ RotationMatrix.MakeXRotation(tilt)
        plant.SetFreeBodyPose(pc, grasp.object_body, RigidTransform(R_WO, p_WBo))
        state = grasp.diagram.GetOutputPort("state").Eval(context)
        np.testing.assert_allclose(state[6:9], [tilt, 0.0, 1.0 - np.pi / 2], atol=1e-9)
    # gap_PO_z, the palm's height above the object's top: the box is 6 x 6 x 10 cm about its
    # centre of mass; 8 cm below the palm, upright its top is 5 cm above the centre (gap 3
    # cm, at any yaw), on its side 3 cm (gap 5 cm).
    for R_WO, gap in ((RotationMatrix.MakeZRotation(1.0), 0.03),
                      (RotationMatrix.MakeZRotation(0.4) @ RotationMatrix.MakeXRotation(np.pi / 2),
                       0.05)):
        p_WO = np.array([0.12, 0.23, 0.3 - 0.08])
        plant.SetFreeBodyPose(pc, grasp.object_body,
                              RigidTransform(R_WO, p_WO - R_WO.multiply(p_BoBcm)))
        state = grasp.diagram.GetOutputPort("state").Eval(context)
        assert names.keys() == set(STATE_NAMES) and STATE_NAMES[29] == "gap_PO_z"
        assert state[2] == pytest.approx(0.08) and state[29] == pytest.approx(gap, abs=1e-9)
        if gap == 0.03:
            # e_PO_x, e_PO_y: upright, its 6 cm square turned 1 - π/2 rad from the hand's
            # heading reaches 3 cm (|cos| + |sin|) along both palm axes.
            turn = 1.0 - np.pi / 2
            reach = 0.03 * (abs(np.cos(turn)) + abs(np.sin(turn)))
            np.testing.assert_allclose(state[30:32], [reach, reach], atol=1e-9)


@pytest.mark.parametrize("wrist", [0.0, -0.7, 0.7, 2.5])
def test_the_palm_frame_formula_is_the_model_at_any_wrist_angle(config, wrist):
    # Every law and the state compute the palm's pose as hand.palm_pose; the SDF must agree.
    grasp = make_grasp_diagram(config)
    context = grasp.diagram.CreateDefaultContext()
    grasp.set_hand_start(context, np.array([0.1, 0.2, 0.3]), wrist, "open")
    pc = grasp.plant_context(context)
    X_WP = grasp.plant.EvalBodyPoseInWorld(pc, grasp.plant.GetBodyByName("palm"))
    q = grasp.plant.GetPositions(pc, grasp.hand_instance)
    np.testing.assert_allclose(X_WP.GetAsMatrix4(), hand.palm_pose(q[:4]).GetAsMatrix4(),
                               atol=1e-8)  # the SDF writes π to 9 digits
    # Counter-clockwise from above for a positive angle: x_P turns from +x_W toward +y_W.
    assert np.sign(X_WP.rotation().matrix()[1, 0]) == np.sign(np.sin(wrist))


def test_the_fingertip_pinch_config_carries_the_shipped_rules_but_its_landing_window():
    # tip_pinch.yaml repeats the rules list (a YAML list replaces the default's): it must stay
    # the shipped one, the windows at the pinch point (the narrow upright's and the rod's
    # landing, ± 1 cm, and the rod's pinch kept, ± 1.5 cm) moved with its pinch point.
    from grasp.config import CONFIG_DIR, load_config

    config = load_config()
    shipped = config.learner.strategies
    tip = load_config(CONFIG_DIR / "tip_pinch.yaml")
    pairs = list(zip(tip.learner.strategies, shipped))
    assert len(tip.learner.strategies) == len(shipped)

    def window(x, half):
        return f"p_PO_x > {x - half:.3f} and p_PO_x < {x + half:.3f}"

    x, ours = tip.controller.pinch_point_m[0], config.controller.pinch_point_m[0]
    moved = [(rule, shipped_rule) for rule, shipped_rule in pairs if rule != shipped_rule]
    assert len(moved) == 3
    for rule, shipped_rule in moved:
        half = 0.01 if window(ours, 0.01) in shipped_rule.where else 0.015
        assert rule.where == shipped_rule.where.replace(window(ours, half), window(x, half))


def _rectangle(length, width, angle=0.0):
    """The corners (x, y, z) of a length x width footprint whose long side lies at `angle`
    from the x axis, 3 cm tall."""
    c, s = np.cos(angle), np.sin(angle)
    xy = [(sx * length / 2 * c - sy * width / 2 * s, sx * length / 2 * s + sy * width / 2 * c)
          for sx in (-1, 1) for sy in (-1, 1)]
    return np.array([(x, y, z) for x, y in xy for z in (0.0, 0.03)])


def test_shape_turn_reads_the_long_axis_of_a_footprint():
    # The turn from the y axis to the long axis, in (−π/2, π/2]: a 20 x 5 cm bar along x needs
    # a quarter turn, along y none, at 30° from x it is 30° − 90°, at −30° from x −120° + 180°.
    assert shape_turn(_rectangle(0.20, 0.05), 2.0) == np.pi / 2
    assert shape_turn(_rectangle(0.20, 0.05, np.pi / 2), 2.0) == 0.0
    assert shape_turn(_rectangle(0.20, 0.05, np.pi / 6), 2.0) == pytest.approx(-np.pi / 3)
    assert shape_turn(_rectangle(0.20, 0.05, -np.pi / 6), 2.0) == pytest.approx(np.pi / 3)
    # Half a degree off an axis is that axis, exactly (a footprint's rounding, not a turn).
    assert shape_turn(_rectangle(0.20, 0.05, np.radians(90.5)), 2.0) == 0.0
    # 15 x 10 cm is 1.5 times as long as wide: elongated at a ratio of 1.4, not at 2; a square
    # only at a ratio of 1; a ratio of 0 finds no long axis anywhere.
    assert shape_turn(_rectangle(0.15, 0.10), 2.0) == 0.0
    assert shape_turn(_rectangle(0.15, 0.10), 1.4) == np.pi / 2
    assert shape_turn(_rectangle(0.06, 0.06), 1.0) in (0.0, np.pi / 2)
    assert shape_turn(_rectangle(0.06, 0.06), 1.01) == 0.0
    assert shape_turn(_rectangle(0.20, 0.05), 0.0) == 0.0


# A bar 16 x 3 x 3 cm with a 2 cm nub on one side, so that a half turn shows: along the body's
# y, and the same drawn a quarter turn on, along its x (what the first has at (x, y) the
# second has at (−y, x)). Both frames at the centre of mass, 0.15 kg.
_BAR = ("<collision name='{name}'><pose>{x} {y} 0 0 0 0</pose><geometry><box><size>{sx} {sy} "
        "0.03</size></box></geometry></collision>")


def _bar_sdf(along_x, nub=True):
    pieces = [("bar", 0.0, 0.0, 0.03, 0.16)] + ([("nub", 0.02, 0.0, 0.02, 0.02)] if nub else [])
    if along_x:
        pieces = [(n, -y, x, sy, sx) for n, x, y, sx, sy in pieces]
    ixx, iyy = (4e-5, 3.3e-4) if along_x else (3.3e-4, 4e-5)
    collisions = "".join(_BAR.format(name=n, x=x, y=y, sx=sx, sy=sy)
                         for n, x, y, sx, sy in pieces)
    return f"""<?xml version="1.0"?>
<sdf version="1.9"><model name="bar"><link name="bar">
  <inertial><mass>0.15</mass><inertia><ixx>{ixx}</ixx><iyy>{iyy}</iyy><izz>3.6e-4</izz>
  <ixy>0</ixy><ixz>0</ixz><iyz>0</iyz></inertia></inertial>{collisions}
</link></model></sdf>"""


@pytest.mark.parametrize("elongated_ratio, alike", [(2.0, True), (0.0, False)])
def test_an_elongated_object_reads_alike_whichever_way_its_author_drew_its_axes(
        tmp_path, elongated_ratio, alike):
    from grasp.config import load_config
    from grasp.objects import resolve_object

    states = []
    for along_x in (False, True):
        path = tmp_path / f"bar_{along_x}.sdf"
        path.write_text(_bar_sdf(along_x))
        config = load_config()
        config.scene.elongated_ratio = elongated_ratio
        grasp = make_grasp_diagram(config, resolve_object(str(path)))
        context = grasp.diagram.CreateDefaultContext()
        pc = grasp.plant_context(context)
        grasp.set_hand_start(context, [0.01, -0.02, 0.12], 0.4, "open")
        # The same bar in the world, turned 1 rad and tilted a little: the second's body frame
        # is the first's turned back a quarter turn.
        R_WB = (RotationMatrix.MakeZRotation(1.0)
                @ RollPitchYaw(0.05, -0.03, 0.0).ToRotationMatrix())
        if along_x:
            R_WB = R_WB @ RotationMatrix.MakeZRotation(-np.pi / 2)
        grasp.plant.SetFreeBodyPose(pc, grasp.object_body, RigidTransform(R_WB, [0, 0, 0.03]))
        states.append(grasp.diagram.GetOutputPort("state").Eval(context))
    first, second = states
    angles = [STATE_NAMES.index(n) for n in ("roll_HO", "pitch_HO", "yaw_HO")]
    others = [i for i in range(len(STATE_NAMES)) if i not in angles]
    np.testing.assert_allclose(first[others], second[others], atol=1e-9)
    # In its long axis's frame the bar reads its turn beyond the hand's heading, 1 − 0.4 rad.
    assert first[angles[2]] == pytest.approx(1.0 - 0.4, abs=0.01)
    assert bool(np.allclose(first[angles], second[angles], atol=1e-9)) is alike
    if not alike:  # each read in its author's frame: about a quarter turn apart
        assert second[angles[2]] - first[angles[2]] == pytest.approx(-np.pi / 2, abs=0.01)


def _bar(tmp_path, half_turn):
    """The diagram of the bar drawn along its y, without its nub: the same either way round."""
    from grasp.config import load_config
    from grasp.objects import resolve_object

    path = tmp_path / "bar.sdf"
    path.write_text(_bar_sdf(False, nub=False))
    config = load_config()
    config.scene.elongated_half_turn = config.scene.symmetric_half_turn = half_turn
    return make_grasp_diagram(config, resolve_object(str(path)))


def _bar_state(grasp, yaw_rad, tilt=(0.05, -0.03)):
    """The state of the bar turned `yaw_rad` in the world and tilted, the hand's heading
    0.4 rad; and the context it was read from."""
    context = grasp.diagram.CreateDefaultContext()
    grasp.set_hand_start(context, [0.01, -0.02, 0.12], 0.4, "open")
    R_WB = (RotationMatrix.MakeZRotation(yaw_rad)
            @ RollPitchYaw(tilt[0], tilt[1], 0.0).ToRotationMatrix())
    grasp.plant.SetFreeBodyPose(grasp.plant_context(context), grasp.object_body,
                                RigidTransform(R_WB, [0, 0, 0.03]))
    return grasp.diagram.GetOutputPort("state").Eval(context), context


@pytest.mark.parametrize("half_turn", [True, False])
def test_an_elongated_object_turned_a_half_turn_reads_its_turn_modulo_a_half_turn(
        tmp_path, half_turn):
    turned = [STATE_NAMES.index(n) for n in ("roll_HO", "pitch_HO", "yaw_HO")]
    others = [i for i in range(len(STATE_NAMES)) if i not in turned]
    grasp = _bar(tmp_path, half_turn)
    first, _ = _bar_state(grasp, 1.0)
    second, _ = _bar_state(grasp, 1.0 + np.pi)
    # The bar's place, speed, reach and the hand's joints read the same either way round.
    np.testing.assert_allclose(first[others], second[others], atol=1e-9)
    assert first[turned] == pytest.approx([0.05, -0.03, 1.0 - 0.4], abs=1e-9)
    if half_turn:
        # Read in its frame turned a half turn: 0.6 rad beyond the hand's heading again, its
        # tilt about that frame's x and y the other way.
        assert second[turned] == pytest.approx([-0.05, 0.03, 1.0 - 0.4], abs=1e-9)
    else:  # over the whole circle: 0.6 + π, that is 0.6 − π
        assert second[turned] == pytest.approx([0.05, -0.03, 1.0 - 0.4 - np.pi], abs=1e-9)


def test_the_judge_reads_the_turn_an_elongated_object_made_across_the_quarter_turn(tmp_path):
    from grasp.evaluation import _object_in_palm, _pose_change

    # yaw_HO 1.55 rad, then 1.60, which reads 1.60 − π: the bar turned 0.05 rad, not π − 0.05.
    grasp = _bar(tmp_path, True)
    before, context = _bar_state(grasp, 0.4 + 1.55, tilt=(0.0, 0.0))
    after, later = _bar_state(grasp, 0.4 + 1.60, tilt=(0.0, 0.0))
    yaw = STATE_NAMES.index("yaw_HO")
    assert before[yaw] == pytest.approx(1.55) and after[yaw] == pytest.approx(1.60 - np.pi)
    p_ref, R_ref = _object_in_palm(grasp, context)
    shift, turn = _pose_change(grasp, later, p_ref, R_ref)
    assert shift == pytest.approx(0.0, abs=1e-9) and turn == pytest.approx(0.05, abs=1e-9)


def test_only_a_footprint_the_same_either_way_round_reads_its_turn_modulo_a_half_turn():
    from grasp.state import reads_modulo_half_turn

    identity, centre = RotationMatrix(), np.zeros(3)
    bar = _rectangle(0.20, 0.05, 0.3)
    assert reads_modulo_half_turn(identity, bar, centre, 2.0)
    # Its centre of mass 3 cm toward one end (a hammer's): held either way round it is not
    # the same grasp; nor is a bar with a nub on one side; a square has no long axis.
    assert not reads_modulo_half_turn(identity, bar, [0.03 * np.cos(0.3), 0.03 * np.sin(0.3),
                                                      0.0], 2.0)
    nub = _rectangle(0.02, 0.02) + [0.0, 0.035, 0.0]
    assert not reads_modulo_half_turn(identity, np.vstack([_rectangle(0.20, 0.05), nub]),
                                      centre, 2.0)
    assert not reads_modulo_half_turn(identity, _rectangle(0.06, 0.06), centre, 2.0)
    assert not reads_modulo_half_turn(identity, bar, centre, 0.0)
    # Any footprint the same turned a half turn, elongated or not: the square, turned or
    # not, and the bar; not the bar with its centre of mass off its middle or with a nub,
    # nor a square whose centre of mass lies 2 mm off its middle (its half turn 4 mm away,
    # past 2% of its 8.5 cm span).
    for footprint in (_rectangle(0.06, 0.06), _rectangle(0.06, 0.06, 0.7), bar):
        assert reads_modulo_half_turn(identity, footprint, centre, 2.0, any_footprint=True)
    assert not reads_modulo_half_turn(identity, bar, [0.03 * np.cos(0.3), 0.03 * np.sin(0.3),
                                                      0.0], 2.0, any_footprint=True)
    assert not reads_modulo_half_turn(identity, np.vstack([_rectangle(0.20, 0.05), nub]),
                                      centre, 2.0, any_footprint=True)
    assert not reads_modulo_half_turn(identity, _rectangle(0.06, 0.06), [0.002, 0.0, 0.0],
                                      2.0, any_footprint=True)
    # Of the shipped and test objects: the box, the rod and the round tin; not the mug, its
    # handle on one side, nor the curved banana. With scene.symmetric_half_turn off, the rod
    # alone (elongated_half_turn).
    from grasp.config import load_config
    from grasp.objects import resolve_object

    names = ("box", "mug", "banana", "rod", "tin")
    plain = load_config()
    plain.scene.symmetric_half_turn = False
    read = {name: make_grasp_diagram(load_config(), resolve_object(name)).object_half_turn
            for name in names}
    assert read == {"box": True, "mug": False, "banana": False, "rod": True, "tin": True}
    read = {name: make_grasp_diagram(plain, resolve_object(name)).object_half_turn
            for name in names}
    assert read == {"box": False, "mug": False, "banana": False, "rod": True, "tin": False}


def _object_diagram(config, name):
    from grasp.objects import resolve_object

    return make_grasp_diagram(config, resolve_object(name))


def _turned_state(grasp, yaw_rad):
    """The state of the diagram's object standing turned `yaw_rad` in the world, the hand's
    heading 0.4 rad; and the context it was read from."""
    context = grasp.diagram.CreateDefaultContext()
    grasp.set_hand_start(context, [0.01, -0.02, 0.25], 0.4, "open")
    grasp.plant.SetFreeBodyPose(grasp.plant_context(context), grasp.object_body,
                                RigidTransform(RotationMatrix.MakeZRotation(yaw_rad), [0, 0, 0]))
    return grasp.diagram.GetOutputPort("state").Eval(context), context


def test_a_square_footprint_reads_its_turn_modulo_a_quarter_turn_with_the_option():
    from grasp.config import load_config

    yaw = STATE_NAMES.index("yaw_HO")
    others = [i for i in range(len(STATE_NAMES)) if STATE_NAMES[i] not in
              ("roll_HO", "pitch_HO", "yaw_HO")]
    config = load_config()
    config.scene.symmetric_quarter_turn = True
    box = _object_diagram(config, "box")
    # Against the hand's heading, turned 1.0 (read 1.0 − π/2), 2.0 (a half turn off: −1.14,
    # then a quarter: 0.43), 0.5 and −2.9 (a half turn off: 0.24, within ±π/4).
    for turned, read in ((1.0, 1.0 - np.pi / 2), (2.0, 2.0 - np.pi / 2), (0.5, 0.5),
                         (-2.9, np.pi - 2.9)):
        state, _ = _turned_state(box, 0.4 + turned)
        assert state[yaw] == pytest.approx(read, abs=1e-9)
    # The square box turned a quarter turn is the same everywhere else in the state too.
    first, _ = _turned_state(box, 0.4 + 0.3)
    second, _ = _turned_state(box, 0.4 + 0.3 + np.pi / 2)
    np.testing.assert_allclose(first[others], second[others], atol=1e-9)
    assert second[yaw] == pytest.approx(first[yaw], abs=1e-9)
    # Off (the default), a half turn only; the mug never (its handle on one side).
    state, _ = _turned_state(_object_diagram(load_config(), "box"), 0.4 + 1.0)
    assert state[yaw] == pytest.approx(1.0, abs=1e-9)
    mug = _object_diagram(config, "mug")
    state, _ = _turned_state(mug, 0.4 + 1.0)
    assert not mug.object_quarter_turn and state[yaw] == pytest.approx(1.0, abs=1e-9)


def test_only_a_footprint_the_same_turned_a_quarter_turn_reads_modulo_a_quarter_turn():
    from grasp.config import load_config
    from grasp.objects import resolve_object
    from grasp.state import reads_modulo_quarter_turn

    identity, centre = RotationMatrix(), np.zeros(3)
    octagon = np.array([(0.03 * np.cos(a), 0.03 * np.sin(a), z)
                        for a in np.pi / 4 * np.arange(8) for z in (0.0, 0.05)])
    hexagon = np.array([(0.03 * np.cos(a), 0.03 * np.sin(a), z)
                        for a in np.pi / 3 * np.arange(6) for z in (0.0, 0.05)])
    assert reads_modulo_quarter_turn(identity, _rectangle(0.06, 0.06, 0.7), centre)
    assert reads_modulo_quarter_turn(identity, octagon, centre)
    # Not a 6 x 5 cm footprint, a bar, a hexagon (a sixth of a turn, not a quarter), nor a
    # square whose centre of mass lies 3 mm off its middle (its quarter turn 4.2 mm away,
    # past 2% of its 8.5 cm span).
    assert not reads_modulo_quarter_turn(identity, _rectangle(0.06, 0.05), centre)
    assert not reads_modulo_quarter_turn(identity, _rectangle(0.20, 0.05, 0.3), centre)
    assert not reads_modulo_quarter_turn(identity, hexagon, centre)
    assert not reads_modulo_quarter_turn(identity, _rectangle(0.06, 0.06), [0.003, 0.0, 0.0])
    config = load_config()
    config.scene.symmetric_quarter_turn = True
    names = ("box", "mug", "banana", "rod", "tin", "hex_prism")
    read = {name: make_grasp_diagram(config, resolve_object(name)).object_quarter_turn
            for name in names}
    assert read == {"box": True, "mug": False, "banana": False, "rod": False, "tin": True,
                    "hex_prism": False}


def test_the_judge_reads_the_turn_a_square_object_made_across_the_eighth_turn():
    from grasp.config import load_config
    from grasp.evaluation import _object_in_palm, _pose_change

    # yaw_HO 0.77 rad, then 0.80, which reads 0.80 − π/2: the box turned 0.03 rad.
    config = load_config()
    config.scene.symmetric_quarter_turn = True
    grasp = _object_diagram(config, "box")
    before, context = _turned_state(grasp, 0.4 + 0.77)
    after, later = _turned_state(grasp, 0.4 + 0.80)
    yaw = STATE_NAMES.index("yaw_HO")
    assert before[yaw] == pytest.approx(0.77) and after[yaw] == pytest.approx(0.80 - np.pi / 2)
    p_ref, R_ref = _object_in_palm(grasp, context)
    shift, turn = _pose_change(grasp, later, p_ref, R_ref)
    assert shift == pytest.approx(0.0, abs=1e-9) and turn == pytest.approx(0.03, abs=1e-9)


def test_a_flat_ring_is_told_by_its_hole_and_its_radius_worked_by_hand():
    """`objects.flat_ring_radius`, on point sets made by hand. Twelve balls 2 cm across on a
    circle of 4 cm, lying: the band they cover seen from above runs from 3 to 5 cm from the
    centre, so the radius is 4 cm. One ball taken out leaves a gap of 60° − 2·asin(1/4) = 31°
    (a ring still); three, 91°, past the 60° allowed (an arc, as a banana is, read as no
    ring). Not rings either: a disc (its hull covers the centre), a ring whose hole is 1.5 cm
    from its centre (the thumb's tip needs 2), one with a ball raised 5 cm (4 cm tall at
    most), and a square frame 10 cm across of bars 1 cm wide, whose band runs from 4 cm (the
    bars' inner edges) to 7.07 cm (the corners): wider than 3 cm."""
    import math

    from grasp.objects import _circle_points, _sphere_points, flat_ring_radius

    lying = RotationMatrix()

    def balls(count, radius, skip=(), raised=()):
        return [_sphere_points() * 0.01 + [radius * math.cos(2 * math.pi * k / count),
                                           radius * math.sin(2 * math.pi * k / count),
                                           0.01 + (0.05 if k in raised else 0.0)]
                for k in range(count) if k not in skip]

    centre = [0.0, 0.0, 0.01]
    assert flat_ring_radius(lying, balls(12, 0.04), centre) == pytest.approx(0.04, abs=1e-12)
    assert flat_ring_radius(lying, balls(12, 0.04, skip=(0,)), centre) == \
        pytest.approx(0.04, abs=1e-12)
    assert flat_ring_radius(lying, balls(12, 0.04, skip=(0, 1, 2)), centre) == 0.0
    assert flat_ring_radius(lying, balls(12, 0.025), centre) == 0.0
    assert flat_ring_radius(lying, balls(12, 0.04, raised=(3,)), centre) == 0.0
    disc = np.vstack([_circle_points(0.05, z) for z in (0.0, 0.02)])
    assert flat_ring_radius(lying, [disc], centre) == 0.0

    def bar(x0, x1, y0, y1):
        return np.array([(x, y, z) for x in (x0, x1) for y in (y0, y1) for z in (0.0, 0.01)])

    frame = [bar(0.04, 0.05, -0.05, 0.05), bar(-0.05, -0.04, -0.05, 0.05),
             bar(-0.05, 0.05, 0.04, 0.05), bar(-0.05, 0.05, -0.05, -0.04)]
    assert flat_ring_radius(lying, frame, centre) == 0.0
    # The frame's bars 2 mm narrower across the band (inner edges at 4.2 cm, the band 2.87
    # cm): a ring, its radius the band's middle, (4.2 + 5·√2) / 2.
    frame = [bar(0.042, 0.05, -0.05, 0.05), bar(-0.05, -0.042, -0.05, 0.05),
             bar(-0.05, 0.05, 0.042, 0.05), bar(-0.05, 0.05, -0.05, -0.042)]
    assert flat_ring_radius(lying, frame, centre) == \
        pytest.approx((0.042 + 0.05 * math.sqrt(2)) / 2, abs=1e-12)


def test_the_approach_brings_a_rings_rim_under_the_pinch_point(config):
    """On a flat ring (`ring_radius_m`), `approach` brings its centre `ring_radius_m` from the
    pinch point toward the wrist, and the palm's face `rim_pinch_height_m` above its centre
    of mass; `pinch` drives the firm pinch's joints. Worked by hand: a ring of radius 4 cm,
    its centre of mass at (0, 0, 0.01), the wrist unturned (x_P = x_W, y_P = −y_W), the
    pinch point at (3.55, −3.7) cm: its centre goes to (−0.45, −3.7) cm in P, the palm to
    x = 0.0045, y = −0.037 m, its height 0.01 + 0.058 + 0.0125 = 0.0805 m. With the option
    at 0 the ring is landed on as any object: the grasp centre over it, x = −0.06 m, the
    palm's face 4 mm above its top, 0.02 + 0.004 + 0.0125 = 0.0365 m, and the plain pinch."""
    c = config.controller
    c.pinch_point_m, c.grasp_centre_m, c.approach_clearance_m = [0.0355, -0.037], [0.06, 0.0], \
        0.004
    c.rim_pinch_height_m, c.firm_pinch_width_m = 0.058, 0.045
    ring = np.array([(x, y, z) for x in (-0.05, 0.05) for y in (-0.05, 0.05) for z in (0.0, 0.02)])

    def laws():
        return actions.make_action_laws(c, ring, np.array([0.0, 0.0, 0.01]), 0.0, 0.02, 0.14,
                                        ring_radius_m=0.04)

    landed = driven(laws()["approach"], 500, palm_z=0.3)
    np.testing.assert_allclose(landed[:3], [0.0045, -0.037, 0.0805], atol=1e-12)
    pinched = driven(laws()["pinch"], 100)
    assert pinched[J["index_flex1"]] == pytest.approx(c.postures["pinch_firm"]["index_flex1"])
    c.rim_pinch_height_m = 0.0
    landed = driven(laws()["approach"], 500, palm_z=0.3)
    np.testing.assert_allclose(landed[:3], [-0.06, 0.0, 0.0365], atol=1e-12)
    pinched = driven(laws()["pinch"], 100)
    assert pinched[J["index_flex1"]] == pytest.approx(c.postures["pinch"]["index_flex1"])
