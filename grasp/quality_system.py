"""The grasp-quality system: Ferrari–Canny epsilon from the plant's contact results.

Inputs `contact_results` (the plant's), `object_state` (the object's q, v) and `geometry_query`
(the scene graph's, for the friction in the context: evaluation draws it per trial). It uses
only the contacts between the hand and the target object (point pairs, or hydroelastic patches
with their torsional friction), with each contact's friction as the plant combines it and the
torque scale L of the object's geometry (its largest distance from its centre of mass to its
surface). Outputs:
- `epsilon`: the quality, 0 when not force closure;
- `segments_in_contact`: how many of the 15 phalanges touch the object;
- `contact_flags`: 1 for each hand body touching the object, in hand.HAND_BODIES order (palm
  first, then thumb_1 ... little_3).
Nothing evaluates them at plant steps: the reward and the learner read them at the decision
rate. The contacts are read once per context (one cached computation), and epsilon, the
costly part, is a second cache entry on top of it: the reward's store of the contact count at
a decision reads the state after that decision's plant step (the plant's unrestricted update
comes first), where nothing asks for epsilon, so it does not pay for a hull.
"""

import copy
from dataclasses import dataclass, field

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import QueryObject, Role
from pydrake.systems.framework import LeafSystem, ValueProducer

from grasp import contacts, hand
from grasp.quality import ferrari_canny
from grasp.state import FREE_BODY_STATE_SIZE, object_motion


@dataclass
class QualityReading:
    epsilon: float = 0.0
    segments: tuple = ()  # names of the hand bodies touching the object
    contacts: list = field(default_factory=list)

    def __deepcopy__(self, memo):
        # Contexts are cloned (value iteration saves and restores them) and a clone deep-copies
        # cached Python values; a reading is never changed after it is made, and its contacts
        # hold geometry ids, which cannot be copied: share it.
        return self


class GraspQualitySystem(LeafSystem):
    def __init__(self, plant, scene_graph, hand_instance, object_body, length_m, edges=8):
        super().__init__()
        self.set_name("grasp_quality")
        self._plant = plant
        self._hand_bodies = contacts.hand_body_map(plant, hand_instance)
        self._object_name = object_body.name()
        self._p_BoBcm_B = np.asarray(object_body.default_com(), dtype=float)
        self._length = float(length_m)
        self._edges = edges
        # Each (hand geometry, object geometry) pair's friction, read once for the proximity
        # properties of `_friction_version` (a trial's draw assigns new ones, a new version):
        # a pure memo of what the inspector gives, the same for every context that shares it.
        self._friction_version, self._frictions = None, {}
        self._contact_port = self.DeclareAbstractInputPort(
            "contact_results", plant.get_contact_results_output_port().Allocate())
        self._object_port = self.DeclareVectorInputPort(name="object_state",
                                                          size=FREE_BODY_STATE_SIZE)
        self._query_port = self.DeclareAbstractInputPort("geometry_query",
                                                         AbstractValue.Make(QueryObject()))
        self._contacts = self.DeclareCacheEntry(
            "hand-object contacts", ValueProducer(
                allocate=lambda: AbstractValue.Make(QualityReading()),
                calc=self._calc_contacts),
            {self.all_input_ports_ticket()})
        self._reading = self.DeclareCacheEntry(
            "grasp quality", ValueProducer(allocate=lambda: AbstractValue.Make(QualityReading()),
                                           calc=self._calc_reading),
            {self._contacts.ticket(), self.all_input_ports_ticket()})
        self.DeclareVectorOutputPort("epsilon", 1, self._calc_epsilon,
                                     {self._reading.ticket()})
        self.DeclareVectorOutputPort("segments_in_contact", 1, self._calc_count,
                                     {self._contacts.ticket()})
        self.DeclareVectorOutputPort("contact_flags", len(hand.HAND_BODIES), self._calc_flags,
                                     {self._contacts.ticket()})

    def reading(self, context) -> QualityReading:
        return self._reading.Eval(context)

    def _calc_contacts(self, context, abstract_value):
        """The hand's contacts on the object, without epsilon (0 here)."""
        results = self._contact_port.Eval(context)
        inspector = self._query_port.Eval(context).inspector()
        on_object = [c for c in contacts.hand_contacts(self._plant, results, self._hand_bodies,
                                                       inspector)
                     if c.other == self._object_name]
        abstract_value.set_value(QualityReading(
            segments=tuple(sorted({c.segment for c in on_object})), contacts=on_object))

    def _calc_reading(self, context, abstract_value):
        touching = self._contacts.Eval(context)
        on_object = touching.contacts
        epsilon = 0.0
        if on_object:
            inspector = self._query_port.Eval(context).inspector()
            _, p_WOcm, _ = object_motion(self._object_port.Eval(context), self._p_BoBcm_B)
            epsilon = ferrari_canny(
                np.array([c.p_WC for c in on_object]), np.array([c.nhat_W for c in on_object]),
                p_WOcm, self._friction(inspector, on_object),
                edges=self._edges, length=self._length,
                patch_radii=np.array([c.patch_radius_m for c in on_object]))
        abstract_value.set_value(QualityReading(epsilon=epsilon, segments=touching.segments,
                                                contacts=on_object))

    def _friction(self, inspector, on_object) -> np.ndarray:
        """Each contact's friction as the plant combines it (contacts.combined_friction)."""
        version = inspector.geometry_version()
        if self._friction_version is None or \
                not version.IsSameAs(self._friction_version, Role.kProximity):
            self._friction_version, self._frictions = copy.copy(version), {}
        frictions = self._frictions
        values = []
        for c in on_object:
            pair = (c.hand_geometry, c.other_geometry)
            mu = frictions.get(pair)
            if mu is None:
                mu = frictions[pair] = contacts.combined_friction(inspector, *pair)
            values.append(mu)
        return np.array(values)

    def _calc_epsilon(self, context, output):
        output.SetAtIndex(0, self.reading(context).epsilon)

    def _calc_count(self, context, output):
        segments = self._contacts.Eval(context).segments
        output.SetAtIndex(0, float(sum(s != "palm" for s in segments)))

    def _calc_flags(self, context, output):
        segments = set(self._contacts.Eval(context).segments)
        output.SetFromVector([1.0 if name in segments else 0.0 for name in hand.HAND_BODIES])
