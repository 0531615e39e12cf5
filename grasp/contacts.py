"""Reading Drake's contact results: which hand segments touch the object, how hard, how deep.

The hand's geometry has no hydroelastic properties, so every contact of the hand is a point
pair, whatever the plant's contact model (hydroelastic_with_fallback falls back to points).
"""

from dataclasses import dataclass

import numpy as np
from pydrake.multibody.plant import CalcContactFrictionFromSurfaceProperties

from grasp import hand


@dataclass(frozen=True)
class HandContact:
    """One contact between a hand body and another body, in the world frame."""

    segment: str  # hand body name: palm or <digit>_<1..3>
    other: str  # the other body's name
    p_WC: np.ndarray  # contact point
    nhat_W: np.ndarray  # unit normal pointing into the other body
    f_W: np.ndarray  # force on the other body
    depth_m: float
    hand_geometry: object  # GeometryId of the hand's geometry
    other_geometry: object


def hand_contacts(plant, contact_results, hand_bodies):
    """All contacts between the hand's bodies (a {BodyIndex: name} map) and any other body."""
    contacts = []
    for i in range(contact_results.num_point_pair_contacts()):
        info = contact_results.point_pair_contact_info(i)
        a, b = info.bodyA_index(), info.bodyB_index()
        pair = info.point_pair()
        # Drake: nhat_BA_W points from B into A; the force is the force on B.
        if a in hand_bodies and b not in hand_bodies:
            contacts.append(HandContact(hand_bodies[a], plant.get_body(b).name(),
                                        np.array(info.contact_point()), -np.array(pair.nhat_BA_W),
                                        np.array(info.contact_force()), pair.depth,
                                        pair.id_A, pair.id_B))
        elif b in hand_bodies and a not in hand_bodies:
            contacts.append(HandContact(hand_bodies[b], plant.get_body(a).name(),
                                        np.array(info.contact_point()), np.array(pair.nhat_BA_W),
                                        -np.array(info.contact_force()), pair.depth,
                                        pair.id_B, pair.id_A))
    return contacts


def hand_body_map(plant, hand_instance):
    """{BodyIndex: name} of the palm and the fifteen phalanges."""
    return {plant.GetBodyByName(name, hand_instance).index(): name for name in hand.HAND_BODIES}


HAND_PARTS = ("palm",) + hand.DIGITS


def normal_force_by_part(contacts) -> dict:
    """{palm or digit: the sum of its contacts' forces along their normals (N)}, for the parts
    that touch: how hard each presses on what it touches (nhat points into the other body and
    f_W is the force on it, so pressing is positive)."""
    pressing = {}
    for c in contacts:
        part = c.segment.split("_")[0]
        pressing[part] = pressing.get(part, 0.0) + float(np.dot(c.f_W, c.nhat_W))
    return pressing


def digits_touching(contacts, other_name):
    """The set of digits (thumb, index, ...) with a segment touching `other_name`."""
    return {c.segment.split("_")[0] for c in contacts
            if c.other == other_name and c.segment != "palm"}


# What "held" means everywhere (the judge's lift, `grasp simulate`'s summary): the object at
# least this far clear of the table, touched by the thumb and at least one other digit.
MIN_CLEARANCE_M = 0.03


def holds(digits) -> bool:
    """Whether the digits touching an object hold it: the thumb and another digit."""
    return "thumb" in digits and len(digits) >= 2


def combined_friction(inspector, geometry_a, geometry_b) -> float:
    """The friction coefficient Drake uses between two geometries: their `drake:` proximity
    properties (as `inspector` sees them: a context's, when friction is set per trial) combined
    as the plant combines them; in discrete mode the dynamic coefficient only."""
    frictions = [inspector.GetProximityProperties(g).GetProperty("material", "coulomb_friction")
                 for g in (geometry_a, geometry_b)]
    return CalcContactFrictionFromSurfaceProperties(*frictions).dynamic_friction()
