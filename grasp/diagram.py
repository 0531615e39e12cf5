"""Builds the grasping diagram: plant and scene graph, hand, table, one object, basis actions.

`make_grasp_diagram` returns a `GraspDiagram` with handles to what callers need. The diagram's
exported ports, by name:
- input `action`: the index of the basis action that drives the hand (see actions.ACTION_NAMES);
- input `external_forces` (optional): forces applied to bodies, such as the judge's pushes;
- output `state`: the state in the palm frame (state.STATE_NAMES);
- outputs `contact_results`, `joint_torques` (the actuation actually applied to the hand's 24
  actuators, PD included, N or N·m), `hand_state`, `object_state`, `desired_state`,
  `feedforward`, `active_action`;
- outputs of the grasp quality (`epsilon`, `segments_in_contact`, `contact_flags`) and of the
  reward (`reward`, `reward_terms`: Rp, Rc, Rq, Rv, Re), and `effort` (∫ Σ|τ| dt since t = 0).
"""

import copy
from dataclasses import dataclass

import numpy as np
from pydrake.geometry import (Meshcat, MeshcatVisualizer, MeshcatVisualizerParams,
                              ProximityProperties, Role, RoleAssign)
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlant, CoulombFriction, MultibodyPlant
from pydrake.multibody.tree import PdControllerGains
from pydrake.systems.framework import Context, Diagram, DiagramBuilder

from grasp import actions, hand
from grasp.contacts import combined_friction
from grasp.config import GraspConfig
from grasp.objects import (ObjectSource, add_package, bounding_box_corners,
                           collision_hull_points, collision_obb_corners, flat_ring_radius,
                           top_part_corners,
                           max_surface_distance, package_url, place_object,
                           make_rigid_hydroelastic, prepare_user_object, resolve_object,
                           the_free_body, top_centre_W)
from grasp.quality_system import GraspQualitySystem
from grasp.reward import RewardSystem, make_effort_integrator
from grasp.state import (GraspStateObserver, footprint_greatest_width, footprint_least_width,
                         reading_frame, reads_modulo_half_turn, reads_modulo_quarter_turn)


@dataclass
class GraspDiagram:
    diagram: Diagram
    plant: MultibodyPlant
    scene_graph: object
    config: GraspConfig
    hand_instance: object
    object_instance: object
    object_body: object
    object_source: ObjectSource
    object_corners_B: np.ndarray  # bounding-box corners of the object's collision geometry
    commander: actions.HandCommander
    quality: GraspQualitySystem
    reward: RewardSystem
    object_length_m: float  # the torque scale L of the grasp quality
    # The state reads the object's turn modulo a half turn (state.reads_modulo_half_turn), or
    # a quarter turn (state.reads_modulo_quarter_turn).
    object_half_turn: bool = False
    object_quarter_turn: bool = False
    visualizer: object = None
    meshcat: Meshcat = None

    def plant_context(self, context: Context) -> Context:
        return self.plant.GetMyContextFromRoot(context)

    def object_top_centre(self, context: Context) -> np.ndarray:
        """Where palm starts are measured from: the centre of the top of the object's
        collision bounding box, in the world, as the object lies in `context`."""
        X_WB = self.plant.EvalBodyPoseInWorld(self.plant_context(context), self.object_body)
        return top_centre_W(X_WB, self.object_corners_B)

    def set_hand_start(self, context: Context, palm_xyz_m, wrist_rad, posture):
        """Puts the hand, at rest, at a palm position, wrist angle and finger posture, and
        makes the commander hold it there."""
        q = start_positions(self.config, palm_xyz_m, wrist_rad, posture)
        plant_context = self.plant.GetMyMutableContextFromRoot(context)
        self.plant.SetPositions(plant_context, self.hand_instance, q)
        self.plant.SetVelocities(plant_context, self.hand_instance, np.zeros(len(q)))
        self.commander.set_command(self.commander.GetMyMutableContextFromRoot(context), q)

    def hand_object_friction(self, context: Context) -> float:
        """The friction coefficient between the hand's skin and the object, in `context`."""
        inspector = self.scene_graph.get_query_output_port().Eval(
            self.scene_graph.GetMyContextFromRoot(context)).inspector()
        return combined_friction(inspector, self._skin_geometry(), self.object_geometries()[0])

    def object_geometries(self):
        return self.plant.GetCollisionGeometriesForBody(self.object_body)

    def _skin_geometry(self):
        # Every hand geometry carries the same skin properties (models/hand.sdf); the palm's.
        return self.plant.GetCollisionGeometriesForBody(
            self.plant.GetBodyByName("palm", self.hand_instance))[0]

    def set_hand_object_friction(self, context: Context, mu: float):
        """Sets the object's surface friction in `context` so that it and the hand's skin
        combine (as the plant combines them) to `mu`. Its friction with the table follows."""
        inspector = self.scene_graph.model_inspector()
        mu_hand = inspector.GetProximityProperties(self._skin_geometry()).GetProperty(
            "material", "coulomb_friction").dynamic_friction()
        # 2 a b / (a + b) = mu  =>  b = mu a / (2 a − mu); needs mu < 2 a.
        if not 0 < mu < 2 * mu_hand:
            raise ValueError(f"hand-object friction {mu} is out of reach: the hand's skin has "
                             f"{mu_hand}, so it must be in (0, {2 * mu_hand})")
        mu_object = mu * mu_hand / (2 * mu_hand - mu)
        scene_graph_context = self.scene_graph.GetMyMutableContextFromRoot(context)
        for geometry in self.object_geometries():
            properties = ProximityProperties(inspector.GetProximityProperties(geometry))
            properties.UpdateProperty("material", "coulomb_friction",
                                      CoulombFriction(mu_object, mu_object))
            self.scene_graph.AssignRole(scene_graph_context, self.plant.get_source_id(),
                                        geometry, properties, RoleAssign.kReplace)


def _posture_positions(config: GraspConfig, name: str) -> dict:
    posture = dict(config.controller.postures["open"])
    posture.update(config.controller.postures[name])
    return posture


def start_positions(config: GraspConfig, palm_xyz_m, wrist_rad=None,
                    posture=None) -> np.ndarray:
    """The hand's 24 joint positions at a start: the palm's position, and its wrist and
    finger posture (by default the config's scene start)."""
    s = config.scene
    q = np.zeros(len(hand.HAND_JOINTS))
    q[:3] = palm_xyz_m
    q[3] = s.wrist_start_rad if wrist_rad is None else wrist_rad
    for joint, angle in _posture_positions(config, posture or s.start_posture).items():
        q[hand.HAND_JOINTS.index(joint)] = angle
    return q


@dataclass
class Scene:
    """The plant's contents: hand, table and object, with what the controllers need to know."""

    plant: MultibodyPlant
    scene_graph: object
    hand_instance: object
    object_body: object
    object_source: ObjectSource
    object_corners_B: np.ndarray
    object_R_BS: object  # the frame the state reads the object's turn in (state.py), or None
    object_half_turn: bool  # its turn read modulo a half turn (state.reads_modulo_half_turn)
    object_quarter_turn: bool  # ... or a quarter turn (state.reads_modulo_quarter_turn)
    # The corners its reach is read from (e_PO_x, e_PO_y; objects.top_part_corners).
    object_reach_corners_B: np.ndarray
    object_least_width_m: float  # its footprint's least width (state.footprint_least_width)
    object_greatest_width_m: float  # ... and its top part's greatest (footprint_greatest_width)
    object_height_m: float  # its height at rest, from its collision geometry's box corners
    object_ring_radius_m: float  # a flat ring's radius (objects.flat_ring_radius), else 0
    joints: list
    actuators: list
    q_start: np.ndarray


# scene.hand_contact (grasp.config.HAND_CONTACT_MODELS): the hand's model file.
HAND_MODELS = {"point": "hand.sdf", "pads": "hand_pads.sdf",
               "hydroelastic": "hand_hydroelastic.sdf"}


def plant_config(config: GraspConfig):
    """config.plant, with the contact model the hand's contact geometry needs: a hydroelastic
    hand runs on hydroelastic_with_fallback (the table keeps point contact)."""
    if config.scene.hand_contact != "hydroelastic" or \
            config.plant.contact_model == "hydroelastic_with_fallback":
        return config.plant
    plant = copy.copy(config.plant)
    plant.contact_model = "hydroelastic_with_fallback"
    return plant


def add_scene(builder: DiagramBuilder, config: GraspConfig, object_source: ObjectSource) -> Scene:
    """Adds the plant and scene graph with hand, table and object; finalizes the plant."""
    plant, scene_graph = AddMultibodyPlant(plant_config(config), builder)
    parser = Parser(plant)
    parser.SetAutoRenaming(True)
    add_package(parser)
    (hand_instance,) = parser.AddModels(url=package_url(HAND_MODELS[config.scene.hand_contact]))
    (table_instance,) = parser.AddModels(url=package_url("table.sdf"))
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("table", table_instance))
    object_instances = object_source.add_to(parser)
    if object_source.path:  # a user's model (the shipped ones carry their own contact and feet)
        prepare_user_object(plant, scene_graph, object_instances)
    if config.scene.hand_contact == "hydroelastic":
        make_rigid_hydroelastic(plant, scene_graph, object_instances)
    if not config.scene.hand_gravity:
        plant.set_gravity_enabled(hand_instance, False)
    joints = [plant.GetJointByName(name, hand_instance) for name in hand.HAND_JOINTS]
    actuators = [plant.GetJointActuatorByName(name, hand_instance)
                 for name in hand.HAND_JOINTS]
    plant.Finalize()
    object_body = the_free_body(plant, object_instances, object_source)
    X_MB = plant.GetDefaultFloatingBaseBodyPose(object_body)
    # Each collision geometry's box corners: their bounding box, and the footprint the state
    # reads an elongated object's turn from.
    obb_corners_B = collision_obb_corners(plant, scene_graph, object_body)
    corners_B = bounding_box_corners(obb_corners_B)
    hull_points_B = collision_hull_points(plant, scene_graph, object_body)
    reach_corners_B = top_part_corners(obb_corners_B, X_MB.rotation(), config.scene.reach_depth_m,
                                       hull_points_B)
    ring_radius = flat_ring_radius(X_MB.rotation(), hull_points_B, object_body.default_com())
    R_BS = reading_frame(X_MB.rotation(), obb_corners_B, config.scene.elongated_ratio)
    half_turn = (config.scene.elongated_half_turn or config.scene.symmetric_half_turn) \
        and reads_modulo_half_turn(X_MB.rotation(), obb_corners_B, object_body.default_com(),
                                   config.scene.elongated_ratio,
                                   any_footprint=config.scene.symmetric_half_turn)
    quarter_turn = half_turn and config.scene.symmetric_quarter_turn and \
        reads_modulo_quarter_turn(X_MB.rotation(), obb_corners_B, object_body.default_com())
    least_width = footprint_least_width(X_MB.rotation(), corners_B)  # placing only yaws it
    greatest_width = footprint_greatest_width(X_MB.rotation(), reach_corners_B)
    height = float(np.ptp(X_MB.rotation().multiply(corners_B.T)[2]))
    # A user's model frame may sit anywhere: its lowest collision point goes on the table.
    lift = -float(X_MB.multiply(corners_B.T)[2].min()) if object_source.path else 0.0
    place_object(plant, object_body, X_MB, config.scene.object_xy_m,
                 config.scene.object_yaw_rad, lift)
    s = config.scene
    palm_start = s.palm_start_xyz_m or (
        top_centre_W(plant.GetDefaultFloatingBaseBodyPose(object_body), corners_B)
        + s.palm_start_from_top_m)
    q_start = start_positions(config, palm_start)
    for joint, q in zip(joints, q_start):
        joint.set_default_positions([q])
    _set_gains(plant, config, joints, actuators)
    return Scene(plant=plant, scene_graph=scene_graph, hand_instance=hand_instance,
                 object_body=object_body, object_source=object_source,
                 object_corners_B=corners_B, object_reach_corners_B=reach_corners_B,
                 object_R_BS=R_BS,
                 object_half_turn=half_turn, object_quarter_turn=quarter_turn,
                 object_least_width_m=least_width, object_greatest_width_m=greatest_width,
                 object_height_m=height, object_ring_radius_m=ring_radius, joints=joints,
                 actuators=actuators, q_start=q_start)


def make_grasp_diagram(config: GraspConfig, object_source: ObjectSource = None,
                       meshcat: Meshcat = None, learner=None) -> GraspDiagram:
    """Builds the diagram; `meshcat` is optional, so that the same builder runs headless.

    Without a `learner` the `action` input is exported; with one (a system with inputs
    `state` and `reward` and output `action`) it drives the hand and `action` is an output.
    """
    if object_source is None:
        object_source = resolve_object(config.scene.object)
    builder = DiagramBuilder()
    scene = add_scene(builder, config, object_source)
    commander = _add_hand_control(builder, config, scene)
    signals = _add_grasp_signals(builder, config, scene)
    _export_ports(builder, scene, commander, signals, learner)
    visualizer = None
    if meshcat is not None:
        visualizer = MeshcatVisualizer.AddToBuilder(
            builder, scene.scene_graph, meshcat,
            MeshcatVisualizerParams(role=Role.kIllustration))
    diagram = builder.Build()
    diagram.set_name("grasp")
    object_body = scene.object_body
    return GraspDiagram(diagram=diagram, plant=scene.plant, scene_graph=scene.scene_graph,
                        config=config, hand_instance=scene.hand_instance,
                        object_instance=object_body.model_instance(), object_body=object_body,
                        object_source=object_source, object_corners_B=scene.object_corners_B,
                        commander=commander, quality=signals.quality, reward=signals.reward,
                        object_length_m=signals.length_m,
                        object_half_turn=scene.object_half_turn,
                        object_quarter_turn=scene.object_quarter_turn,
                        visualizer=visualizer, meshcat=meshcat)


def _add_hand_control(builder, config: GraspConfig, scene: Scene) -> actions.HandCommander:
    """The basis actions and the commander that feeds the selected one to the hand's servos."""
    plant, object_body = scene.plant, scene.object_body
    c = config.controller
    q_lower = np.array([j.position_lower_limits()[0] for j in scene.joints])
    q_upper = np.array([j.position_upper_limits()[0] for j in scene.joints])
    laws = actions.make_action_laws(c, scene.object_corners_B, object_body.default_com(),
                                    scene.object_least_width_m, scene.object_height_m,
                                    scene.object_greatest_width_m, scene.object_reach_corners_B,
                                    scene.object_ring_radius_m)
    effort = np.array([a.effort_limit() for a in scene.actuators])
    palm_ki = np.array([c.palm.kp * c.palm.ki_per_s] * 3 + [c.wrist.kp * c.wrist.ki_per_s])
    # Lead limit: the palm target never runs more than this ahead of the palm (≈ 60 N at kp).
    max_lead_m = min(0.02, effort[0] / c.palm.kp)
    basis_actions = [actions.BasisAction(name, laws[name], c.control_period_s, q_lower, q_upper,
                                         max_lead_m) for name in actions.ACTION_NAMES]
    # The commander ticks one plant step after each decision instant, so that an action chosen
    # at a decision (a discrete update at that instant) drives the hand from then on.
    commander = builder.AddSystem(actions.HandCommander(basis_actions, c.control_period_s,
                                                        scene.q_start, palm_ki, effort,
                                                        offset_s=config.plant.time_step))
    builder.Connect(plant.get_state_output_port(scene.hand_instance),
                    commander.GetInputPort("hand_state"))
    builder.Connect(plant.get_state_output_port(object_body.model_instance()),
                    commander.GetInputPort("object_state"))
    builder.Connect(commander.GetOutputPort("desired_state"),
                    plant.get_desired_state_input_port(scene.hand_instance))
    builder.Connect(commander.GetOutputPort("feedforward"),
                    plant.get_actuation_input_port(scene.hand_instance))
    return commander


@dataclass
class _Signals:
    """The systems that read the scene: the state, grasp quality, effort and reward."""

    observer: GraspStateObserver
    quality: GraspQualitySystem
    effort: object
    reward: RewardSystem
    length_m: float


def _add_grasp_signals(builder, config: GraspConfig, scene: Scene) -> _Signals:
    plant, object_body = scene.plant, scene.object_body
    hand_state = plant.get_state_output_port(scene.hand_instance)
    object_state = plant.get_state_output_port(object_body.model_instance())
    observer = builder.AddSystem(GraspStateObserver(object_body.default_com(),
                                                    scene.object_corners_B,
                                                    scene.object_R_BS,
                                                    scene.object_half_turn,
                                                    scene.object_quarter_turn,
                                                    scene.object_reach_corners_B))
    builder.Connect(hand_state, observer.GetInputPort("hand_state"))
    builder.Connect(object_state, observer.GetInputPort("object_state"))

    length_m = max_surface_distance(plant, scene.scene_graph, object_body,
                                    object_body.default_com())
    quality = builder.AddSystem(GraspQualitySystem(
        plant, scene.scene_graph, scene.hand_instance, object_body, length_m,
        edges=config.reward.friction_pyramid_edges))
    builder.Connect(plant.get_contact_results_output_port(),
                    quality.GetInputPort("contact_results"))
    builder.Connect(object_state, quality.GetInputPort("object_state"))
    builder.Connect(scene.scene_graph.get_query_output_port(),
                    quality.GetInputPort("geometry_query"))
    effort = builder.AddSystem(make_effort_integrator(len(hand.HAND_JOINTS),
                                                      config.plant.time_step))
    builder.Connect(plant.get_net_actuation_output_port(scene.hand_instance),
                    effort.get_input_port())
    reward = builder.AddSystem(RewardSystem(config.reward, config.decision_period_s,
                                            object_body.default_com(),
                                            hand.grasp_centre(actions.object_grasp_centre_m(
                                                config.controller, scene.object_height_m))))
    builder.Connect(observer.GetOutputPort("state"), reward.GetInputPort("state"))
    builder.Connect(object_state, reward.GetInputPort("object_state"))
    builder.Connect(quality.GetOutputPort("epsilon"), reward.GetInputPort("epsilon"))
    builder.Connect(quality.GetOutputPort("segments_in_contact"),
                    reward.GetInputPort("segments_in_contact"))
    builder.Connect(effort.get_output_port(), reward.GetInputPort("effort"))
    return _Signals(observer=observer, quality=quality, effort=effort, reward=reward,
                    length_m=length_m)


def _export_ports(builder, scene: Scene, commander, signals: _Signals, learner):
    """The diagram's named ports (the module's docstring lists them)."""
    plant = scene.plant
    observer, quality, reward = signals.observer, signals.quality, signals.reward
    # Forces on bodies (ExternallyAppliedSpatialForce list), e.g. the judge's pushes; optional.
    builder.ExportInput(plant.get_applied_spatial_force_input_port(), "external_forces")
    if learner is None:
        builder.ExportInput(commander.GetInputPort("action"), "action")
    else:
        builder.AddSystem(learner)
        builder.Connect(observer.GetOutputPort("state"), learner.GetInputPort("state"))
        builder.Connect(reward.GetOutputPort("reward"), learner.GetInputPort("reward"))
        builder.Connect(learner.GetOutputPort("action"), commander.GetInputPort("action"))
        builder.ExportOutput(learner.GetOutputPort("action"), "action")
    builder.ExportOutput(observer.GetOutputPort("state"), "state")
    builder.ExportOutput(plant.get_contact_results_output_port(), "contact_results")
    builder.ExportOutput(plant.get_net_actuation_output_port(scene.hand_instance),
                         "joint_torques")
    builder.ExportOutput(signals.effort.get_output_port(), "effort")
    for name in ("epsilon", "segments_in_contact", "contact_flags"):
        builder.ExportOutput(quality.GetOutputPort(name), name)
    builder.ExportOutput(reward.GetOutputPort("reward"), "reward")
    builder.ExportOutput(reward.GetOutputPort("reward_terms"), "reward_terms")
    builder.ExportOutput(plant.get_state_output_port(scene.hand_instance), "hand_state")
    builder.ExportOutput(plant.get_state_output_port(scene.object_body.model_instance()),
                         "object_state")
    for name in ("desired_state", "feedforward", "active_action"):
        builder.ExportOutput(commander.GetOutputPort(name), name)


def _set_gains(plant, config: GraspConfig, joints, actuators):
    """kp from config; kd = 2 ζ sqrt(kp M) with M the joint's effective inertia at the start;
    the effort limit from config where it gives one."""
    context = plant.CreateDefaultContext()
    mass_matrix = plant.CalcMassMatrix(context)
    c = config.controller
    for joint, actuator in zip(joints, actuators):
        if joint.name() in ("palm_x", "palm_y", "palm_z"):
            gains = c.palm
        elif joint.name() == "wrist_yaw":
            gains = c.wrist
        elif joint.name().startswith("thumb"):
            gains = c.thumb
        else:
            gains = c.finger
        m = mass_matrix[joint.velocity_start(), joint.velocity_start()]
        kd = 2.0 * gains.damping_ratio * np.sqrt(gains.kp * m)
        actuator.set_controller_gains(PdControllerGains(p=gains.kp, d=kd))
        if gains.effort_limit > 0:
            actuator.set_effort_limit(gains.effort_limit)
