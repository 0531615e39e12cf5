"""Reading Drake's contact results: which hand segments touch the object, how hard, how deep.

Point contact is the default; hydroelastic contact surfaces are read too (their centroid and
net force stand for the patch), so that either plant contact model works.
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
    hand_geometry: object = None  # GeometryId of the hand's geometry
    other_geometry: object = None


def hand_contacts(plant, inspector, contact_results, hand_bodies):
    """All contacts between the hand's bodies (a {BodyIndex: name} map) and any other body.

    `inspector` is the scene graph's model inspector (it maps hydroelastic geometries to bodies).
    Hydroelastic patches report no depth (0).
    """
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
    for i in range(contact_results.num_hydroelastic_contacts()):
        info = contact_results.hydroelastic_contact_info(i)
        surface = info.contact_surface()
        # Geometry M belongs to body A; F_Ac_W is the force on A; face normals point into M.
        body_m = _body_of(plant, inspector, surface.id_M())
        body_n = _body_of(plant, inspector, surface.id_N())
        force_on_m = np.array(info.F_Ac_W().translational())
        normals = np.array([surface.area(f) * np.array(surface.face_normal(f))
                            for f in range(surface.num_faces())])
        n_into_m = normals.sum(axis=0) / max(np.linalg.norm(normals.sum(axis=0)), 1e-12)
        if body_m.index() in hand_bodies and body_n.index() not in hand_bodies:
            contacts.append(HandContact(hand_bodies[body_m.index()], body_n.name(),
                                        np.array(surface.centroid()), -n_into_m, -force_on_m,
                                        0.0, surface.id_M(), surface.id_N()))
        elif body_n.index() in hand_bodies and body_m.index() not in hand_bodies:
            contacts.append(HandContact(hand_bodies[body_n.index()], body_m.name(),
                                        np.array(surface.centroid()), n_into_m, force_on_m,
                                        0.0, surface.id_N(), surface.id_M()))
    return contacts


def _body_of(plant, inspector, geometry_id):
    return plant.GetBodyFromFrameId(inspector.GetFrameId(geometry_id))


def hand_body_map(plant, hand_instance):
    """{BodyIndex: name} of the palm and the fifteen phalanges."""
    return {plant.GetBodyByName(name, hand_instance).index(): name for name in hand.HAND_BODIES}


def digits_touching(contacts, other_name):
    """The set of digits (thumb, index, ...) with a segment touching `other_name`."""
    return {c.segment.split("_")[0] for c in contacts
            if c.other == other_name and c.segment != "palm"}


class FrictionTable:
    """The friction coefficient Drake uses for a pair of geometries, read from their
    `drake:` proximity properties and combined as the plant combines them."""

    def __init__(self, inspector):
        self._inspector = inspector
        self._cache = {}

    def mu(self, geometry_a, geometry_b) -> float:
        key = (geometry_a, geometry_b)
        if key not in self._cache:
            frictions = [self._inspector.GetProximityProperties(g).GetProperty(
                "material", "coulomb_friction") for g in key]
            combined = CalcContactFrictionFromSurfaceProperties(*frictions)
            # In discrete mode Drake uses the dynamic coefficient only.
            self._cache[key] = combined.dynamic_friction()
        return self._cache[key]
