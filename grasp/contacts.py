"""Reading Drake's contact results: which hand segments touch the object, how hard, how deep.

With the point and pads hands every contact is a point pair. With the hydroelastic hand
(scene.hand_contact) a segment meets an object in a contact patch: it is read as one contact at
the patch's centroid, along its area-weighted normal, with its net force, its depth (from the
patch's peak pressure) and the radius of a disc of its area, which the grasp quality turns into
torsional friction. The hand meets the table in point pairs with every model.
"""

import math
from dataclasses import dataclass

import numpy as np
from pydrake.geometry import Box, Capsule, Cylinder, Sphere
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
    patch_radius_m: float = 0.0  # a hydroelastic patch's sqrt(area / pi); 0 for a point


def hand_contacts(plant, contact_results, hand_bodies, inspector):
    """All contacts between the hand's bodies (a {BodyIndex: name} map) and any other body;
    `inspector` (a SceneGraphInspector) tells a hydroelastic patch's bodies and depth."""
    contacts = _point_contacts(plant, contact_results, hand_bodies)
    for i in range(contact_results.num_hydroelastic_contacts()):
        contact = _patch_contact(plant, contact_results.hydroelastic_contact_info(i),
                                 hand_bodies, inspector)
        if contact is not None:
            contacts.append(contact)
    return contacts


def _point_contacts(plant, contact_results, hand_bodies):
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


def _patch_contact(plant, info, hand_bodies, inspector):
    surface = info.contact_surface()
    body_m = plant.GetBodyFromFrameId(inspector.GetFrameId(surface.id_M())).index()
    body_n = plant.GetBodyFromFrameId(inspector.GetFrameId(surface.id_N())).index()
    if (body_m in hand_bodies) == (body_n in hand_bodies):
        return None
    areas = np.array([surface.area(f) for f in range(surface.num_faces())])
    normal = areas @ np.array([surface.face_normal(f) for f in range(surface.num_faces())]) \
        if len(areas) else np.zeros(3)
    if not np.linalg.norm(normal) > 0:
        return None  # a patch of no area: no contact to read
    normal /= np.linalg.norm(normal)
    # Drake: face normals point out of N into M; F_Ac_W is the force on M's body.
    force_on_m = np.array(info.F_Ac_W().translational())
    if body_m in hand_bodies:
        hand_body, other, hand_geometry, other_geometry = body_m, body_n, surface.id_M(), \
            surface.id_N()
        nhat_W, f_W = -normal, -force_on_m
    else:
        hand_body, other, hand_geometry, other_geometry = body_n, body_m, surface.id_N(), \
            surface.id_M()
        nhat_W, f_W = normal, force_on_m
    pressure = surface.tri_e_MN() if surface.is_triangle() else surface.poly_e_MN()
    peak = max(pressure.EvaluateAtVertex(v) for v in range(surface.num_vertices()))
    return HandContact(hand_bodies[hand_body], plant.get_body(other).name(),
                       np.array(surface.centroid()), nhat_W, f_W,
                       peak * _depth_per_pascal(inspector, hand_geometry), hand_geometry,
                       other_geometry, math.sqrt(surface.total_area() / math.pi))


def _depth_per_pascal(inspector, geometry) -> float:
    """How deep a compliant geometry is pressed where its pressure is 1 Pa: Drake's pressure
    field is E d / h, h the depth of its deepest point (a capsule's radius, half a box's least
    side)."""
    modulus = inspector.GetProximityProperties(geometry).GetProperty("hydroelastic",
                                                                     "hydroelastic_modulus")
    shape = inspector.GetShape(geometry)
    if isinstance(shape, (Capsule, Cylinder, Sphere)):
        return shape.radius() / modulus
    if isinstance(shape, Box):
        return min(shape.width(), shape.depth(), shape.height()) / 2 / modulus
    raise ValueError(f"hand_contacts: no depth for a compliant {type(shape).__name__}")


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
