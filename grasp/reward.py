"""The paper's reward, as a system evaluated at the decision rate.

R = wp·Rp + wc·Rc + wq·Rq − wv·Rv − we·Re for the decision step that ends now:
- Rp: the decrease, since the previous decision, of the distance from the object's centre of
  mass to the grasp centre (`controller.grasp_centre_m`, in the palm frame), m;
- Rc: the change in the number of finger segments touching the object;
- Rq: the grasp quality epsilon when a grasp is achieved (epsilon > 0), except while the object
  moves out of the palm along its normal (+z of P) faster than `transient_speed_m_per_s`;
- Rv: the object's speed (its centre of mass, in the world), m/s;
- Re: the effort, the integral over the step of Σ|τ| over the 24 actuators, from the actuation
  actually applied (PD included). The integral runs in C++ at every plant step (Drake
  primitives), so no Python acts there.

Inputs: `state`, `object_state`, `epsilon`, `segments_in_contact`, `effort` (the running
integral). Outputs: `reward_terms` (Rp, Rc, Rq, Rv, Re, unweighted) and `reward` (the total).
The outputs are computed from the current inputs and the values stored at the previous
decision, so a learner deciding at the same instant reads the reward of the step just ended.
Decisions fall at k·Δ exactly (Drake's periodic event times); a caller that stops the
simulator there (`AdvanceTo(k * decision_period_s)`) reads the same.
"""

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import (BasicVector, Diagram, DiagramBuilder, LeafSystem,
                                       ValueProducer)
from pydrake.systems.primitives import LinearSystem, Multiplexer, Saturation

from grasp.state import FREE_BODY_STATE_SIZE, STATE_SIZE, object_motion

TERM_NAMES = ("Rp", "Rc", "Rq", "Rv", "Re")
RQ = TERM_NAMES.index("Rq")


def make_effort_integrator(n_actuators: int, time_step_s: float) -> Diagram:
    """A discrete system whose output is ∫ Σ|τ_i| dt, updated at every plant step in C++.

    Built from primitives because |τ| = 2·max(τ, 0) − τ: a saturation, a multiplexer and a
    discrete linear system e[n+1] = e[n] + dt·(2·1ᵀ max(τ, 0) − 1ᵀ τ). (A symbolic system
    does the same, but evaluates its expression tree at every step and measured slower.)
    """
    builder = DiagramBuilder()
    positive = builder.AddSystem(Saturation(np.zeros(n_actuators),
                                            np.full(n_actuators, np.inf)))
    both = builder.AddSystem(Multiplexer([n_actuators, n_actuators]))
    B = time_step_s * np.concatenate([np.full(n_actuators, 2.0), np.full(n_actuators, -1.0)])
    integral = builder.AddSystem(LinearSystem(A=[[1.0]], B=B.reshape(1, -1), C=[[1.0]],
                                              D=np.zeros((1, 2 * n_actuators)),
                                              time_period=time_step_s))
    torques = builder.ExportInput(positive.get_input_port(), "joint_torques")
    builder.ConnectInput(torques, both.get_input_port(1))
    builder.Connect(positive.get_output_port(), both.get_input_port(0))
    builder.Connect(both.get_output_port(), integral.get_input_port())
    builder.ExportOutput(integral.get_output_port(), "effort")
    diagram = builder.Build()
    diagram.set_name("effort_integral")
    return diagram


def reward_total(terms, weights) -> float:
    rp, rc, rq, rv, re = terms
    return (weights.wp * rp + weights.wc * rc + weights.wq * rq - weights.wv * rv
            - weights.we * re)


class RewardSystem(LeafSystem):
    def __init__(self, reward_config, decision_period_s, p_BoBcm_B, p_PG):
        super().__init__()
        self.set_name("reward")
        self._config = reward_config
        self._p_PG = np.asarray(p_PG, dtype=float)  # the grasp centre, in the palm frame
        self._p_BoBcm_B = np.asarray(p_BoBcm_B, dtype=float)
        self._state_port = self.DeclareVectorInputPort(name="state", size=STATE_SIZE)
        self._object_port = self.DeclareVectorInputPort(name="object_state",
                                                          size=FREE_BODY_STATE_SIZE)
        self._epsilon_port = self.DeclareVectorInputPort(name="epsilon", size=1)
        self._count_port = self.DeclareVectorInputPort(name="segments_in_contact", size=1)
        self._effort_port = self.DeclareVectorInputPort(name="effort", size=1)
        # The previous decision's distance to the grasp centre, contact count and effort.
        self._previous = self.DeclareDiscreteState(BasicVector(np.zeros(3)))
        self.DeclareInitializationDiscreteUpdateEvent(self._store)
        self.DeclarePeriodicDiscreteUpdateEvent(decision_period_s, 0.0, self._store)
        self._terms = self.DeclareCacheEntry(
            "reward terms", ValueProducer(allocate=lambda: AbstractValue.Make(np.zeros(5)),
                                          calc=self._calc_terms),
            {self.all_input_ports_ticket(), self.discrete_state_ticket(self._previous)})
        self.DeclareVectorOutputPort("reward_terms", len(TERM_NAMES), self._output_terms,
                                     {self._terms.ticket()})
        self.DeclareVectorOutputPort("reward", 1, self._output_total, {self._terms.ticket()})

    def _measure(self, context):
        distance = np.linalg.norm(self._state_port.Eval(context)[:3] - self._p_PG)
        return np.array([distance, self._count_port.Eval(context)[0],
                         self._effort_port.Eval(context)[0]])

    def _store(self, context, discrete_state):
        discrete_state.set_value(self._previous, self._measure(context))

    def _calc_terms(self, context, abstract_value):
        previous = context.get_discrete_state(self._previous).get_value()
        distance, count, effort = self._measure(context)
        state = self._state_port.Eval(context)
        _, _, v_WOcm = object_motion(self._object_port.Eval(context), self._p_BoBcm_B)
        epsilon = self._epsilon_port.Eval(context)[0]
        leaving_palm = state[5] > self._config.transient_speed_m_per_s  # v_PO_z
        rq = epsilon if epsilon > 0 and not leaving_palm else 0.0
        abstract_value.set_value(np.array([
            previous[0] - distance, count - previous[1], rq, np.linalg.norm(v_WOcm),
            effort - previous[2]]))

    def terms(self, context) -> np.ndarray:
        return self._terms.Eval(context)

    def _output_terms(self, context, output):
        output.SetFromVector(self.terms(context))

    def _output_total(self, context, output):
        output.SetAtIndex(0, reward_total(self.terms(context), self._config))
