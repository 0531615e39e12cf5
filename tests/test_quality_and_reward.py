"""The grasp-quality and reward systems on the real diagram."""

import numpy as np
import pytest
from pydrake.multibody.math import SpatialVelocity
from pydrake.systems.analysis import Simulator

from grasp import actions
from grasp.config import PAPER_CONFIG, load_config
from grasp.diagram import make_grasp_diagram
from grasp.reward import TERM_NAMES, reward_total

RP, RC, RQ, RV, RE = range(5)


class Run:
    """Steps the box diagram one decision at a time and reads the reward there."""

    def __init__(self, config=None):
        self.config = config or load_config()
        self.grasp = make_grasp_diagram(self.config)
        self.simulator = Simulator(self.grasp.diagram)
        self.context = self.simulator.get_mutable_context()
        self.simulator.Initialize()
        self.dt = self.config.decision_period_s
        self.step = 0

    def output(self, name):
        return self.grasp.diagram.GetOutputPort(name).Eval(self.context).copy()

    def act(self, name, seconds):
        """Runs an action; returns the reward terms of each decision step in it."""
        self.grasp.diagram.GetInputPort("action").FixValue(
            self.context, [actions.action_index(name)])
        terms = []
        for _ in range(int(round(seconds / self.dt))):
            # Decision k happens at k·Δ exactly, as Drake times periodic events; stopping
            # there reads the reward of the step that ends at it.
            self.step += 1
            self.simulator.AdvanceTo(self.step * self.dt)
            terms.append(self.output("reward_terms"))
        return np.array(terms)


@pytest.fixture(scope="module")
def grasped():
    run = Run()
    approach = run.act("approach", 1.5)
    close = run.act("close", 0.8)
    lift = run.act("lift", 0.5)
    return run, approach, close, lift


def test_approaching_the_object_earns_positive_rp(grasped):
    _, approach, _, _ = grasped
    assert approach[:5, RP].min() > 0
    # Over the whole approach the distance fell by about the start distance.
    assert approach[:, RP].sum() > 0.05


def test_closing_on_the_object_raises_rc(grasped):
    run, _, close, _ = grasped
    assert close[:, RC].sum() >= 4  # finger segments gained
    assert close[:, RC].max() > 0
    assert run.output("segments_in_contact")[0] >= 4


def test_a_scripted_grasp_reaches_positive_epsilon_and_rq_scaled_by_wq(grasped):
    run, _, close, lift = grasped
    epsilon = run.output("epsilon")[0]
    assert epsilon > 0.005
    terms = run.output("reward_terms")
    assert terms[RQ] == pytest.approx(epsilon)
    total = run.output("reward")[0]
    assert total == pytest.approx(reward_total(terms, run.config.reward))
    assert total > run.config.reward.wq * epsilon - 1.0  # Rq dominates the other terms
    flags = run.output("contact_flags")
    assert flags.sum() >= run.output("segments_in_contact")[0]


def test_effort_is_the_integral_of_applied_torque(grasped):
    run, approach, close, lift = grasped
    assert np.all(approach[:, RE] > 0) and np.all(close[:, RE] > 0)
    # The step's effort is bounded by the actuators' limits times the step.
    limits = np.array([a.effort_limit() for a in (
        run.grasp.plant.get_joint_actuator(i)
        for i in run.grasp.plant.GetJointActuatorIndices(run.grasp.hand_instance))])
    assert close[:, RE].max() <= limits.sum() * run.dt
    assert run.output("effort")[0] == pytest.approx(
        np.concatenate([approach, close, lift])[:, RE].sum(), rel=1e-9)


def test_an_object_leaving_the_palm_along_its_axis_earns_no_rq():
    run = Run()
    run.act("approach", 1.5)
    run.act("close", 0.8)
    run.act("lift", 0.5)
    epsilon = run.output("epsilon")[0]
    assert epsilon > 0 and run.output("reward_terms")[RQ] == pytest.approx(epsilon)
    # Push the object out of the palm: along +z of P, which is down in the world.
    plant = run.grasp.plant
    plant_context = plant.GetMyMutableContextFromRoot(run.context)
    plant.SetFreeBodySpatialVelocity(plant_context, run.grasp.object_body,
                                     SpatialVelocity(w=[0, 0, 0], v=[0, 0, -0.2]))
    state = run.output("state")
    assert state[5] > 0.15  # v_PO_z: leaving the palm (which itself rises)
    terms = run.output("reward_terms")
    assert run.output("epsilon")[0] > 0 and terms[RQ] == 0.0
    assert terms[RV] == pytest.approx(0.2, abs=0.01)


def test_quality_counts_only_hand_object_contacts():
    """The box on the table, the hand pressing the table beside it: no grasp, no segments."""
    config = load_config()
    config.scene.object_xy_m = [0.25, 0.0]
    config.scene.palm_start_xyz_m = [-0.05, 0.0, 0.04]
    run = Run(config)
    run.act("lower", 0.3)
    probe_contacts = run.grasp.quality.reading(
        run.grasp.quality.GetMyContextFromRoot(run.context))
    assert probe_contacts.segments == ()
    assert run.output("epsilon")[0] == 0.0 and run.output("segments_in_contact")[0] == 0
    table = run.grasp.diagram.GetOutputPort("contact_results").Eval(run.context)
    assert table.num_point_pair_contacts() > 4  # hand-table and object-table contacts exist


def test_weights_load_from_yaml(tmp_path):
    path = tmp_path / "weights.yaml"
    path.write_text("reward: {wp: 2.0, wc: 0.0, wq: 10.0, wv: 0.0, we: 0.0}\n")
    config = load_config(path)
    assert (config.reward.wp, config.reward.wq) == (2.0, 10.0)
    # The paper's weights (grasp/configs/paper.yaml); the shipped defaults draw the palm to
    # the object harder.
    paper = load_config(PAPER_CONFIG).reward
    assert (paper.wp, paper.wc, paper.wq, paper.wv, paper.we) == (0.1, 0.5, 1000.0, 0.2, 0.001)
    assert load_config().reward.wp == 10.0
    run = Run(config)
    terms = run.act("approach", 0.3)
    # With only wp left, the reward is 2 Rp.
    assert run.output("reward")[0] == pytest.approx(2.0 * terms[-1, RP])
    assert TERM_NAMES == ("Rp", "Rc", "Rq", "Rv", "Re")


def test_contact_normals_point_into_the_object_and_forces_push_along_them(grasped):
    run, _, _, _ = grasped
    quality = run.grasp.quality
    contacts = quality.reading(quality.GetMyContextFromRoot(run.context)).contacts
    assert len(contacts) >= 4
    for c in contacts:
        assert np.linalg.norm(c.nhat_W) == pytest.approx(1.0)
        assert np.dot(c.f_W, c.nhat_W) > 0  # a contact only pushes
