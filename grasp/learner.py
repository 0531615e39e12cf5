"""The learner as a system in the diagram: one basis action per decision period.

Inputs `state` (state.STATE_NAMES) and `reward` (the step just ended); output `action`, held
between decisions. Every decision it finds the stored state that stands for the current one
(adding it when novel, in training), chooses an action (ε-greedy in training, greedy when
frozen) and, in training, applies the SARSA update Q(s,a) += α (r + γ Q(s',a') − Q(s,a)) to
the previous decision's state and action. Nothing runs at plant steps.

The Q-function is kept in the system, not in the context: it is what training accumulates
across episodes (and across restored contexts, in value iteration), and a growing container in
the context would be copied at every update. Random draws come from Drake's RandomGenerator.
"""

from dataclasses import dataclass

import numpy as np
from pydrake.common import RandomGenerator
from pydrake.systems.framework import BasicVector, LeafSystem

from grasp.qfunction import QFunction
from grasp.state import STATE_SIZE


@dataclass
class LearningSettings:
    training: bool = True
    exploration: float = 0.1  # ε of ε-greedy, in [0, 1]
    learning_rate: float = 0.2  # α
    discount: float = 0.9  # γ
    seed: int = 0
    # An exploratory action is kept for this many decisions on average (a geometric draw);
    # 1 is the paper's ε-greedy, a fresh draw at every decision.
    exploration_hold: float = 1.0
    # Training prefers actions little tried where it is: it adds c / sqrt(1 + tries) to each
    # value before choosing (0: the paper's ε-greedy alone).
    exploration_bonus: float = 0.0
    # The first decision of a training episode explores (a uniform action, held as above),
    # so that every action is tried from the starts, whatever the values say there.
    exploring_starts: bool = False

    def __post_init__(self):
        for name, low, high in (("exploration", 0, 1), ("learning_rate", 0, 1),
                                ("discount", 0, 1), ("exploration_hold", 1, float("inf"))):
            value = getattr(self, name)
            if not (low <= value <= high):
                raise ValueError(f"{name} must be in [{low}, {high}], got {value}")


class LearnerSystem(LeafSystem):
    def __init__(self, qfunction: QFunction, decision_period_s, settings: LearningSettings):
        super().__init__()
        self.set_name("learner")
        self.q = qfunction
        self.settings = settings
        self._random = RandomGenerator(settings.seed)
        self._state_port = self.DeclareVectorInputPort(name="state", size=STATE_SIZE)
        self._reward_port = self.DeclareVectorInputPort(name="reward", size=1)
        self._action = self.DeclareDiscreteState(BasicVector([0.0]))
        # The stored-state index the action was chosen at (-1: no decision yet).
        self._index = self.DeclareDiscreteState(BasicVector([-1.0]))
        # An action imposed from outside (-1: none), for a test run on a copy of the context
        # (training's grasp test lifts the hand): then the learner neither records nor learns.
        self._forced = self.DeclareNumericParameter(BasicVector([-1.0]))
        # Decisions left of the exploratory action now held (0: none).
        self._exploring = self.DeclareDiscreteState(BasicVector([0.0]))
        self.DeclareStateOutputPort("action", self._action)
        self.DeclarePeriodicDiscreteUpdateEvent(decision_period_s, 0.0, self._decide)
        self.updates = 0
        # With `recording`, every decision is kept as (state, action, reward received then;
        # None at the first), for training to replay.
        self.recording = False
        self.decisions = []

    def reseed(self, seed):
        self._random = RandomGenerator(seed)

    def _uniform(self):
        return self._random() / 2.0**32  # mt19937 draws 32-bit integers

    def choose(self, values, previous_action=0, exploring=0, first=False):
        """(action, exploratory decisions left) in training: ε-greedy, an exploratory action
        held for a geometric number of decisions (mean `exploration_hold`), and ties among the
        best broken at random, so that a new region of equal values is not met with the first
        action alone. (Frozen, the learner acts by QFunction.greedy.)"""
        if exploring > 0:
            return int(previous_action), exploring - 1
        if (first and self.settings.exploring_starts) or \
                self._uniform() < self.settings.exploration:
            action = int(self._random() % len(values))
            hold, stop = 1, 1.0 / self.settings.exploration_hold
            while self._uniform() >= stop:
                hold += 1
            return action, hold - 1
        best = np.flatnonzero(values == values.max())
        return int(best[self._random() % len(best)]) if len(best) > 1 else int(best[0]), 0

    def force_action(self, context, action):
        """From the next decision on, the learner in this (root) context outputs `action`
        (an index; -1 gives it back its choice)."""
        self.GetMyMutableContextFromRoot(context).get_mutable_numeric_parameter(
            self._forced).SetAtIndex(0, float(action))

    def _decide(self, context, discrete_state):
        forced = context.get_numeric_parameter(self._forced).GetAtIndex(0)
        if forced >= 0:
            discrete_state.set_value(self._action, [forced])
            discrete_state.set_value(self._index, [-1.0])
            return
        state = self._state_port.Eval(context)
        previous_action = context.get_discrete_state(self._action).get_value()[0]
        previous_index = context.get_discrete_state(self._index).get_value()[0]
        if self.settings.training:
            index, _ = self.q.index_for(state)  # within h of it, or stored now
            # Read once: the choice adds the rules to it, the update bootstraps from it alone.
            learned, tries = self.q.learned_and_tries(index, state)
            values = learned + self.q.rule_bonus(state)
            if self.settings.exploration_bonus > 0:
                values = values + self.settings.exploration_bonus / np.sqrt(1.0 + tries)
        else:
            index, _ = self.q.nearest(state)
        exploring = context.get_discrete_state(self._exploring).get_value()[0]
        if self.settings.training:
            action, exploring = self.choose(values, previous_action, int(exploring),
                                            first=previous_index < 0)
        else:  # frozen: the greedy action, as a frozen policy outside the diagram reads it
            action, exploring = self.q.greedy(state), 0
        discrete_state.set_value(self._exploring, [float(exploring)])
        reward = self._reward_port.Eval(context)[0] if previous_index >= 0 else None
        if self.recording:
            self.decisions.append((state.copy(), action, reward))
        if self.settings.training and previous_index >= 0:
            # Bootstrapped from the learned value alone (see QFunction.update).
            target = reward + self.settings.discount * learned[action]
            self.q.update(int(previous_index), int(previous_action), target,
                          self.settings.learning_rate)
            self.updates += 1
        discrete_state.set_value(self._action, [float(action)])
        discrete_state.set_value(self._index, [float(index)])
