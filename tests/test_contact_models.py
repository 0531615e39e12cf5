"""The hand's contact models (scene.hand_contact): point contact on capsules and a box, the
same with pads, and compliant hydroelastic capsules and palm; what pads and patches change in
a held grasp, and that quality reads every pad and every patch."""

import numpy as np
import pytest
from pydrake.math import RotationMatrix
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce

from grasp.config import ConfigError, load_config, validate
from grasp.contacts import combined_friction
from grasp.diagram import plant_config
from grasp.quality import ferrari_canny
from grasp.simulate import GraspProbe
from sequences import run_on_diagram

HELD = "approach:1.5,close:0.8,lift:1.0,hold:0.3"


def held_box(hand_contact, yaw=0.7, config_path=None):
    grasp, simulator = run_on_diagram(HELD, config_path, hand_contact=hand_contact,
                                      object_yaw_rad=yaw)
    on_box = [c for c in GraspProbe(grasp).contacts(simulator.get_context()) if c.other == "box"]
    return grasp, simulator, on_box


def turn_under_twist(hand_contact, torque_Nm=0.1, seconds=0.5, config_path=None):
    """The box held by the scripted grasp, twisted about the line from the thumb's contacts to
    the fingers' (the line the grasp's contacts nearly lie on): how far it turns (rad)."""
    grasp, simulator, on_box = held_box(hand_contact, config_path=config_path)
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


def test_pads_and_patches_turn_a_twisted_box_less_than_point_contact():
    # With every digit's servo alike (the grip this was measured with); the shipped stiffer
    # thumb holds the point-contact grasp so that it turns 1.2 deg, pads 2.2, patches 1.1.
    from grasp.config import CONFIG_DIR

    even = CONFIG_DIR / "even_thumb.yaml"
    point = turn_under_twist("point", config_path=even)
    assert point > np.radians(2)  # the twist turns the box in a point-contact grip ...
    # ... and the pads' spread points resist it (measured: half), and so do the patches'
    # areas (measured: 2.0 deg against 4.6).
    assert turn_under_twist("pads", config_path=even) < 0.75 * point
    assert turn_under_twist("hydroelastic", config_path=even) < 0.75 * point


def test_the_shipped_firm_grip_turns_a_twisted_box_less_than_the_soft_grip():
    from grasp.config import CONFIG_DIR

    # Twice the torque above, where the soft grip lets the box go further (measured: 4.6 deg
    # against 9.6; at 0.1 N·m 3.1 against 4.6).
    firm = turn_under_twist("point", torque_Nm=0.2)
    soft = turn_under_twist("point", torque_Nm=0.2, config_path=CONFIG_DIR / "soft_grip.yaml")
    assert firm < 0.75 * soft


def test_quality_and_forces_read_every_hydroelastic_patch():
    grasp, simulator, on_box = held_box("hydroelastic")
    context = simulator.get_context()
    plant_context = grasp.plant.GetMyContextFromRoot(context)
    segments = [c.segment for c in on_box]
    assert len(segments) == len(set(segments)) >= 4  # one patch per touching segment
    assert all(c.patch_radius_m > 0 for c in on_box)
    # Held still, the patches' forces carry the box's weight, and every normal points into it.
    weight_W = grasp.object_body.get_mass(plant_context) * \
        grasp.plant.gravity_field().gravity_vector()
    np.testing.assert_allclose(np.sum([c.f_W for c in on_box], axis=0), -weight_W,
                               atol=0.03 * np.linalg.norm(weight_W))
    p_WOcm = grasp.plant.EvalBodyPoseInWorld(plant_context, grasp.object_body) \
        .multiply(grasp.object_body.default_com())
    assert all(np.dot(c.nhat_W, p_WOcm - c.p_WC) > 0 for c in on_box)
    # The depth read from the peak pressure is the overlap of the shapes: exact for the palm
    # (a box, meshed exactly), within the coarse capsule mesh's error for the phalanges.
    query = grasp.scene_graph.get_query_output_port().Eval(
        grasp.scene_graph.GetMyContextFromRoot(context))
    for c in on_box:
        overlap = -query.ComputeSignedDistancePairClosestPoints(c.hand_geometry,
                                                                 c.other_geometry).distance
        assert c.depth_m == pytest.approx(overlap, abs=5e-5 if c.segment == "palm" else 6e-4)
    # The diagram's epsilon is Ferrari-Canny over every patch with its torsional friction,
    # at least that of the same contacts as points.
    inspector = grasp.scene_graph.model_inspector()
    reading = grasp.quality.reading(grasp.quality.GetMyContextFromRoot(context))
    assert len(reading.contacts) == len(on_box)
    args = (np.array([c.p_WC for c in on_box]), np.array([c.nhat_W for c in on_box]), p_WOcm,
            np.array([combined_friction(inspector, c.hand_geometry, c.other_geometry)
                      for c in on_box]))
    expected = ferrari_canny(*args, length=grasp.object_length_m,
                             patch_radii=[c.patch_radius_m for c in on_box])
    epsilon = grasp.diagram.GetOutputPort("epsilon").Eval(context)[0]
    assert epsilon >= ferrari_canny(*args, length=grasp.object_length_m) > 0
    assert epsilon == pytest.approx(expected, rel=1e-9)
    assert grasp.diagram.GetOutputPort("segments_in_contact").Eval(context)[0] == \
        len([s for s in segments if s != "palm"])


def test_the_hydroelastic_hand_runs_its_plant_on_hydroelastic_with_fallback():
    config = load_config()
    config.scene.hand_contact = "hydroelastic"
    validate(config)
    assert plant_config(config).contact_model == "hydroelastic_with_fallback"
    assert config.plant.contact_model == "point"  # the config itself is left as it was
    config.scene.hand_contact = "point"
    assert plant_config(config).contact_model == "point"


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


def test_epsilon_follows_the_friction_a_trial_draws_in_the_same_context():
    """The quality keeps each contact pair's friction between decisions; a trial's draw
    (new proximity properties in the context) must be read at once, not the kept value."""
    grasp, simulator, on_box = held_box("point")
    context = simulator.get_mutable_context()
    epsilon = grasp.diagram.GetOutputPort("epsilon")
    plant_context = grasp.plant.GetMyContextFromRoot(context)
    p_WOcm = grasp.plant.EvalBodyPoseInWorld(plant_context, grasp.object_body) \
        .multiply(grasp.object_body.default_com())

    def expected():
        inspector = grasp.scene_graph.get_query_output_port().Eval(
            grasp.scene_graph.GetMyContextFromRoot(context)).inspector()
        mu = [combined_friction(inspector, c.hand_geometry, c.other_geometry) for c in on_box]
        return ferrari_canny(np.array([c.p_WC for c in on_box]),
                             np.array([c.nhat_W for c in on_box]), p_WOcm, np.array(mu),
                             length=grasp.object_length_m), mu

    before, mu_before = expected()
    assert epsilon.Eval(context)[0] == before > 0
    grasp.set_hand_object_friction(context, 0.3)
    after, mu_after = expected()
    assert mu_after == pytest.approx([0.3] * len(on_box)) and mu_before[0] > 0.3
    assert epsilon.Eval(context)[0] == after < before


def test_the_palm_rests_on_a_flat_top_at_several_points_each_pressing_by_its_depth():
    # The palm's box alone meets a flat face at one point, which jumped from edge to edge: a
    # rod pressed flat against it rocked at 2-7 rad/s, read as separating, and the palm sank
    # 7.6 mm into it at 10 N. Its face's pads (every point-contact hand) rest on a flat top at
    # several points, still, each pressing by its depth times the pair's stiffness.
    from pydrake.geometry import Sphere

    from grasp.model_generator import HAND_CONTACT, PALM_PAD_XY_M
    from grasp.test_set import TAGGED_CONTACT

    grasp, simulator = run_on_diagram("approach:1.5,lower:0.6,hold:0.5", object="tin")
    palm = grasp.plant.GetBodyByName("palm", grasp.hand_instance)
    inspector = grasp.scene_graph.model_inspector()
    spheres = [g for g in grasp.plant.GetCollisionGeometriesForBody(palm)
               if isinstance(inspector.GetShape(g), Sphere)]
    assert len(spheres) == len(PALM_PAD_XY_M) ** 2
    context = simulator.get_context()
    on_top = [c for c in GraspProbe(grasp).contacts(context)
              if c.other == "tin" and c.segment == "palm"]
    assert len(on_top) >= 4
    pair = 1.0 / (1.0 / HAND_CONTACT["stiffness_N_per_m"]
                  + 1.0 / TAGGED_CONTACT["stiffness_N_per_m"])  # the tin carries tags
    for c in on_top:
        assert float(c.f_W @ c.nhat_W) == pytest.approx(pair * c.depth_m, rel=0.25)
    plant_context = grasp.plant.GetMyContextFromRoot(context)
    spin = grasp.plant.EvalBodySpatialVelocityInWorld(plant_context, grasp.object_body)
    assert np.linalg.norm(spin.rotational()) < 0.05  # rad/s


def test_an_unknown_hand_contact_model_is_named():
    config = load_config()
    config.scene.hand_contact = "hydro"
    with pytest.raises(ConfigError, match="scene.hand_contact 'hydro': expected one of point, "
                                          "pads, hydroelastic"):
        validate(config)
