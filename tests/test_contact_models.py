"""The hand's contact models (scene.hand_contact): point contact on capsules and a box, and
the same with pads; what the pads change in a held grasp, and that quality reads every pad."""

import numpy as np
import pytest
from pydrake.math import RotationMatrix
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce

from grasp.config import ConfigError, load_config, validate
from grasp.contacts import combined_friction
from grasp.quality import ferrari_canny
from grasp.simulate import GraspProbe
from sequences import run_on_diagram

HELD = "approach:1.5,close:0.8,lift:1.0,hold:0.3"


def held_box(hand_contact, yaw=0.7):
    grasp, simulator = run_on_diagram(HELD, hand_contact=hand_contact, object_yaw_rad=yaw)
    on_box = [c for c in GraspProbe(grasp).contacts(simulator.get_context()) if c.other == "box"]
    return grasp, simulator, on_box


def turn_under_twist(hand_contact, torque_Nm=0.1, seconds=0.5):
    """The box held by the scripted grasp, twisted about the line from the thumb's contacts to
    the fingers' (the line the grasp's contacts nearly lie on): how far it turns (rad)."""
    grasp, simulator, on_box = held_box(hand_contact)
    thumb = np.mean([c.p_WC for c in on_box if c.segment.startswith("thumb")], axis=0)
    fingers = np.mean([c.p_WC for c in on_box if c.segment.split("_")[0] in
                       ("index", "middle", "ring", "little")], axis=0)
    axis = (fingers - thumb) / np.linalg.norm(fingers - thumb)
    context = simulator.get_mutable_context()
    plant_context = grasp.plant.GetMyContextFromRoot(context)
    before = grasp.plant.EvalBodyPoseInWorld(plant_context, grasp.object_body).rotation()
    twist = ExternallyAppliedSpatialForce()
    twist.body_index = grasp.object_body.index()
    twist.p_BoBq_B = grasp.object_body.default_com()
    twist.F_Bq_W = SpatialForce(tau=torque_Nm * axis, f=[0, 0, 0])
    grasp.diagram.GetInputPort("external_forces").FixValue(context, [twist])
    simulator.AdvanceTo(context.get_time() + seconds)
    after = grasp.plant.EvalBodyPoseInWorld(plant_context, grasp.object_body).rotation()
    return RotationMatrix(before.inverse() @ after).ToAngleAxis().angle()


def test_pads_turn_a_twisted_box_less_than_point_contact():
    point, pads = turn_under_twist("point"), turn_under_twist("pads")
    assert point > np.radians(2)  # the twist turns the box in a point-contact grip ...
    assert pads < 0.75 * point  # ... and the pads' spread points resist it (measured: half)


def test_quality_reads_every_pad_contact():
    grasp, simulator, on_box = held_box("pads")
    context = simulator.get_context()
    per_segment = {}
    for c in on_box:
        per_segment[c.segment] = per_segment.get(c.segment, 0) + 1
    assert max(per_segment.values()) >= 2  # some segment touches at more than one point
    # The diagram's epsilon is the Ferrari-Canny epsilon of every hand-object point.
    inspector = grasp.scene_graph.model_inspector()
    reading = grasp.quality.reading(grasp.quality.GetMyContextFromRoot(context))
    assert len(reading.contacts) == len(on_box)
    plant_context = grasp.plant.GetMyContextFromRoot(context)
    p_WOcm = grasp.plant.EvalBodyPoseInWorld(plant_context, grasp.object_body) \
        .multiply(grasp.object_body.default_com())
    expected = ferrari_canny(np.array([c.p_WC for c in on_box]),
                             np.array([c.nhat_W for c in on_box]), p_WOcm,
                             np.array([combined_friction(inspector, c.hand_geometry,
                                                         c.other_geometry) for c in on_box]),
                             length=grasp.object_length_m)
    epsilon = grasp.diagram.GetOutputPort("epsilon").Eval(context)[0]
    assert epsilon > 0 and epsilon == pytest.approx(expected, rel=1e-9)
    # Segments and flags count bodies, not points.
    phalanges = [s for s in per_segment if s != "palm"]
    assert grasp.diagram.GetOutputPort("segments_in_contact").Eval(context)[0] == len(phalanges)
    assert grasp.diagram.GetOutputPort("contact_flags").Eval(context).sum() == len(per_segment)


def test_an_unknown_hand_contact_model_is_named():
    config = load_config()
    config.scene.hand_contact = "hydro"
    with pytest.raises(ConfigError, match="scene.hand_contact 'hydro': expected one of point, "
                                          "pads"):
        validate(config)
