"""Writes the SDF models in models/ from the dimensions below.

The SDF files are committed; this module is their source. After changing a dimension, run
`python -m grasp.model_generator` and commit the regenerated files (a test checks that the
committed files match).

Units: metres, kilograms, radians. Frames follow Drake's monogram notation.
"""

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

_PACKAGE_DIR = Path(__file__).resolve().parent
# The models: inside the package where a wheel was installed (pyproject.toml puts models/
# there), else models/ beside it, in the source tree (a clone, an editable install).
MODELS_DIR = _PACKAGE_DIR / "models" if (_PACKAGE_DIR / "models" / "package.xml").is_file() \
    else _PACKAGE_DIR.parent / "models"

DENSITY_KG_PER_M3 = 1100.0  # soft tissue and bone, roughly water
# Point contact. Drake combines two bodies' stiffnesses in series (k1 k2 / (k1 + k2)): the
# hand at 120,000 N/m and an object at 100,000 make 54,500 N/m in a contact, where a closed
# grip presses each digit's servos at their limit (README, "How deep it sinks"). Hunt-Crossley
# dissipation d scales a contact's force by 1 - d x its separation speed: at 15 s/m a contact
# whose normal jumps to another feature of a convex piece, and so reads as separating for a
# step or two, keeps some of its force, where at 20 s/m the palm sank 3.4 mm into the banana
# (README, "What is left past 2 mm"). The table (a wooden top) stays at 100,000 N/m, 20 s/m.
HAND_CONTACT = dict(stiffness_N_per_m=1.2e5, dissipation_s_per_m=15.0, mu=1.0)
OBJECT_CONTACT = dict(stiffness_N_per_m=1.0e5, dissipation_s_per_m=15.0, mu=0.8)
TABLE_CONTACT = dict(stiffness_N_per_m=1.0e5, dissipation_s_per_m=20.0, mu=0.5)
# Compliant hydroelastic (hand_hydroelastic.sdf): each capsule and the palm a soft volume
# whose pressure grows with depth, against rigid objects, so that a contact is a patch with
# an area, a pressure field and a torsional resistance. Drake's pressure in a capsule at depth
# d is E d / r, so a 1 cm capsule pressing 10 N on a face sinks about 1 mm at E = 5 MPa (as
# point contact does). The hint (1 cm, a capsule's radius) was chosen by measurement: a 5 mm
# hint resisted a twist a little better (1.5 against 2.0 deg) at half the speed (README).
# The point-contact values stay for the table, which is not hydroelastic (the plant falls
# back to point contact there).
HAND_HYDROELASTIC = dict(HAND_CONTACT, modulus_Pa=5.0e6, resolution_hint_m=0.01)

DIGITS = ("thumb", "index", "middle", "ring", "little")

# The palm: a box, x from wrist to finger roots, y from thumb side (-y) to little-finger side,
# z out of the palm's grasping face. With the hand above the table, palm facing down,
# P is the world frame turned 180 degrees about x.
PALM_SIZE_M = (0.090, 0.090, 0.025)
PALM_MASS_KG = 0.20


@dataclass(frozen=True)
class DigitGeometry:
    """One digit: a base frame on the palm, three phalanges along +x of that frame.

    In the base frame D the digit points along +x, flexion curls it toward +z and abduction
    turns it about +z. The universal joint at the base is abduction (about z of D), then
    flexion (about -y of the knuckle), on intersecting orthogonal axes.
    """

    name: str
    p_PD: tuple  # base position in the palm frame
    rpy_PD: tuple  # base orientation in the palm frame
    lengths_m: tuple  # proximal, middle, distal (joint to joint; the distal to the tip centre)
    radii_m: tuple
    abduction_limits_rad: tuple
    flexion_limits_rad: tuple  # three (lower, upper) pairs


def _deg(*values):
    return tuple(math.radians(v) for v in values)


def _finger(name, y_m, scale):
    return DigitGeometry(
        name=name,
        p_PD=(0.045, y_m, 0.004),
        rpy_PD=(0.0, 0.0, 0.0),
        lengths_m=tuple(scale * v for v in (0.045, 0.025, 0.020)),
        radii_m=tuple(scale * v for v in (0.0095, 0.0090, 0.0085)),
        abduction_limits_rad=_deg(-20, 20),
        flexion_limits_rad=(_deg(-20, 90), _deg(0, 105), _deg(0, 80)),
    )


# The thumb's base D_thumb: x along the palm normal (+z_P), z toward the fingers (+x_P), so
# that flexion curls the thumb toward the fingers and positive abduction swings it out to the
# radial side (-y_P), into the palm plane. rpy below makes x_D = z_P, y_D = -y_P, z_D = x_P.
THUMB = DigitGeometry(
    name="thumb",
    p_PD=(-0.042, -0.025, 0.006),
    rpy_PD=(math.pi, -math.pi / 2, 0.0),
    lengths_m=(0.035, 0.027, 0.021),
    radii_m=(0.0105, 0.0100, 0.0090),
    abduction_limits_rad=_deg(-30, 95),
    flexion_limits_rad=(_deg(-60, 80), _deg(0, 80), _deg(0, 80)),
)

HAND_DIGITS = (
    THUMB,
    _finger("index", -0.0315, 1.00),
    _finger("middle", -0.0105, 1.05),
    _finger("ring", 0.0105, 0.97),
    _finger("little", 0.0315, 0.82),
)

PALM_TRAVEL_M = (-0.5, 0.5)
PALM_Z_TRAVEL_M = (0.0, 0.6)
WRIST_LIMITS_RAD = _deg(-180, 180)
EFFORT = dict(palm_N=60.0, wrist_Nm=10.0, finger_Nm=1.5)


def _fmt(values):
    return " ".join(f"{v:.6g}" for v in values)


def _inertial(mass, ixx, iyy, izz, pose=(0, 0, 0, 0, 0, 0), ixy=0.0, ixz=0.0, iyz=0.0):
    return f"""      <inertial>
        <pose>{_fmt(pose)}</pose>
        <mass>{mass:.6g}</mass>
        <inertia><ixx>{ixx:.6g}</ixx><iyy>{iyy:.6g}</iyy><izz>{izz:.6g}</izz>
          <ixy>{ixy:.6g}</ixy><ixz>{ixz:.6g}</ixz><iyz>{iyz:.6g}</iyz></inertia>
      </inertial>
"""


def contact_props(stiffness_N_per_m, dissipation_s_per_m, mu, modulus_Pa=None,
                  resolution_hint_m=None):
    """A collision's `drake:proximity_properties` block (point contact; compliant hydroelastic
    where a modulus is given): the shipped models' and the test set's tagged objects'."""
    hydroelastic = "" if modulus_Pa is None else f"""            <drake:compliant_hydroelastic/>
            <drake:hydroelastic_modulus>{modulus_Pa:.6g}</drake:hydroelastic_modulus>
            <drake:mesh_resolution_hint>{resolution_hint_m:.6g}</drake:mesh_resolution_hint>
"""
    return f"""          <drake:proximity_properties>
{hydroelastic}            <drake:point_contact_stiffness>{stiffness_N_per_m:.6g}</drake:point_contact_stiffness>
            <drake:hunt_crossley_dissipation>{dissipation_s_per_m:.6g}</drake:hunt_crossley_dissipation>
            <drake:mu_dynamic>{mu:.6g}</drake:mu_dynamic>
            <drake:mu_static>{mu:.6g}</drake:mu_static>
          </drake:proximity_properties>
"""


def box_inertia(mass, size):
    x, y, z = size
    return (mass * (y * y + z * z) / 12, mass * (x * x + z * z) / 12, mass * (x * x + y * y) / 12)


def capsule_mass_inertia(radius, length):
    """Mass and inertia about the centre of a capsule whose axis is x (cylinder length L)."""
    r, L = radius, length
    m_cyl = DENSITY_KG_PER_M3 * math.pi * r * r * L
    m_hemi = DENSITY_KG_PER_M3 * 2.0 / 3.0 * math.pi * r**3
    mass = m_cyl + 2 * m_hemi
    i_axis = m_cyl * r * r / 2 + 2 * m_hemi * 2 * r * r / 5
    d = L / 2 + 3 * r / 8  # hemisphere centroid distance from the centre
    i_hemi_own = 83.0 / 320.0 * m_hemi * r * r
    i_perp = m_cyl * (3 * r * r + L * L) / 12 + 2 * (i_hemi_own + m_hemi * d * d)
    return mass, (i_axis, i_perp, i_perp)


def _capsule_geometry(name, radius, length, pose, contact, color, collide=True):
    geom = f"<capsule><radius>{radius:.6g}</radius><length>{length:.6g}</length></capsule>"
    out = f"""      <visual name="{name}_visual">
        <pose>{_fmt(pose)}</pose>
        <geometry>{geom}</geometry>
        <material><diffuse>{_fmt(color)}</diffuse></material>
      </visual>
"""
    if collide:
        out += f"""      <collision name="{name}_collision">
        <pose>{_fmt(pose)}</pose>
        <geometry>{geom}</geometry>
{contact_props(**contact)}      </collision>
"""
    return out


def _box_geometry(name, size, pose, contact, color, visual=True):
    geom = f"<box><size>{_fmt(size)}</size></box>"
    out = ""
    if visual:
        out += f"""      <visual name="{name}_visual">
        <pose>{_fmt(pose)}</pose>
        <geometry>{geom}</geometry>
        <material><diffuse>{_fmt(color)}</diffuse></material>
      </visual>
"""
    out += f"""      <collision name="{name}_collision">
        <pose>{_fmt(pose)}</pose>
        <geometry>{geom}</geometry>
{contact_props(**contact)}      </collision>
"""
    return out


def _joint(name, jtype, parent, child, axis, limits, effort, damping, pose=None):
    pose_xml = f"      <pose relative_to='{parent}'>{_fmt(pose)}</pose>\n" if pose else ""
    return f"""    <joint name="{name}" type="{jtype}">
{pose_xml}      <parent>{parent}</parent>
      <child>{child}</child>
      <axis>
        <xyz>{_fmt(axis)}</xyz>
        <limit><lower>{limits[0]:.6g}</lower><upper>{limits[1]:.6g}</upper><effort>{effort:.6g}</effort></limit>
        <dynamics><damping>{damping:.6g}</damping></dynamics>
      </axis>
    </joint>
"""


SKIN = (0.87, 0.70, 0.58, 1.0)
SKIN_DARK = (0.80, 0.62, 0.50, 1.0)


# Pads: point contact reports one point per geometry pair, so a segment on a face touches it
# at one point, with no torsional friction. Small collision-only spheres standing slightly
# proud of the capsule or box (as the pads of Drake's own gripper models do) give a segment
# several points, spread along it, that resist a twist.
# The palm's face carries a grid of them on every point-contact hand (hand.sdf and
# hand_pads.sdf). Its box alone met a flat face at one point that jumped from edge to edge:
# a rod pressed flat against the palm rocked about its long axis at 2-7 rad/s, its contact
# read as separating, so Hunt-Crossley's dissipation all but cancelled the force, and the palm
# sank 7.6 mm into it at 10 N (README, "The hand"). The grid's pitch is under the width of a
# 2 cm rod, so a rod across the palm always rests on a row.
# hand_pads.sdf adds pads on each phalanx; their layout was chosen by measurement (README,
# "The hand"): of six tried, it halved the turn of a held box under a twist about the line of
# its contacts.
PAD_RADIUS_M = 0.003
PAD_PROUD_M = 0.0015  # how far a pad stands out of the capsule's or palm's surface
PAD_ALONG = (0.5, 1.0)  # rows on each phalanx, as fractions of its length from its joint
PAD_AROUND_RAD = (math.radians(-45), 0.0, math.radians(45))  # each row, around from palmar
PALM_PAD_XY_M = (-0.036, -0.018, 0.0, 0.018, 0.036)  # a 5 x 5 grid on the palm's face


def _pad(name, xyz):
    return f"""      <collision name="{name}_collision">
        <pose>{_fmt(tuple(xyz) + (0, 0, 0))}</pose>
        <geometry><sphere><radius>{PAD_RADIUS_M:.6g}</radius></sphere></geometry>
{contact_props(**HAND_CONTACT)}      </collision>
"""


def _phalanx_pads(link, radius, length):
    """Rows along the phalanx (its x axis; 1.0 is the tip's centre), each around its palmar
    side (+z: flexion curls toward it) toward either flank (±y)."""
    d = radius - PAD_RADIUS_M + PAD_PROUD_M
    return "".join(_pad(f"{link}_pad{i}{j}", (f * length, d * math.sin(a), d * math.cos(a)))
                   for i, f in enumerate(PAD_ALONG) for j, a in enumerate(PAD_AROUND_RAD))


def _palm_pads():
    z = PALM_SIZE_M[2] / 2 - PAD_RADIUS_M + PAD_PROUD_M  # the grasping face is +z of P
    return "".join(_pad(f"palm_pad{i}{j}", (x, y, z)) for i, x in enumerate(PALM_PAD_XY_M)
                   for j, y in enumerate(PALM_PAD_XY_M))


def hand_sdf(pads=False, contact=HAND_CONTACT, palm_pads=True):
    """The hand: `pads` on each phalanx as well (hand_pads.sdf), `palm_pads` on the palm's face
    (every point-contact hand; a compliant hydroelastic palm meets a face in a patch)."""
    links, joints, members = [], [], []
    light = (1e-3, 1e-8)  # mass and inertia of the carriage and knuckle links
    for name in ("carriage_x", "carriage_y", "carriage_z"):
        links.append(f"""    <link name="{name}">
{_inertial(light[0], light[1], light[1], light[1])}    </link>
""")
    joints.append(_joint("palm_x", "prismatic", "world", "carriage_x", (1, 0, 0),
                         PALM_TRAVEL_M, EFFORT["palm_N"], 0.0))
    joints.append(_joint("palm_y", "prismatic", "carriage_x", "carriage_y", (0, 1, 0),
                         PALM_TRAVEL_M, EFFORT["palm_N"], 0.0))
    joints.append(_joint("palm_z", "prismatic", "carriage_y", "carriage_z", (0, 0, 1),
                         PALM_Z_TRAVEL_M, EFFORT["palm_N"], 0.0))
    # The palm frame P hangs palm-down under the carriage: 180 degrees about x.
    links.append(f"""    <link name="palm">
      <pose relative_to="carriage_z">0 0 0 {math.pi:.9g} 0 0</pose>
{_inertial(PALM_MASS_KG, *box_inertia(PALM_MASS_KG, PALM_SIZE_M))}{_box_geometry(
        "palm", PALM_SIZE_M, (0, 0, 0, 0, 0, 0), contact, SKIN)}{
        _palm_pads() if palm_pads else ""}    </link>
""")
    members.append("palm")
    # The wrist turns the palm about the world's vertical, counter-clockwise seen from above
    # for a positive angle (X_WP = Rz(yaw) Rx(pi), grasp/hand.py). The axis is given in the
    # palm's frame, whose z points down: hence -z.
    joints.append(_joint("wrist_yaw", "revolute", "carriage_z", "palm", (0, 0, -1),
                         WRIST_LIMITS_RAD, EFFORT["wrist_Nm"], 0.0))
    for digit in HAND_DIGITS:
        d = digit.name
        knuckle = f"{d}_knuckle"
        links.append(f"""    <link name="{knuckle}">
      <pose relative_to="palm">{_fmt(digit.p_PD + digit.rpy_PD)}</pose>
{_inertial(light[0], light[1], light[1], light[1])}    </link>
""")
        joints.append(_joint(f"{d}_abd", "revolute", "palm", knuckle, (0, 0, 1),
                             digit.abduction_limits_rad, EFFORT["finger_Nm"], 2e-4))
        parent = knuckle
        offset = 0.0
        for k, (length, radius, limits) in enumerate(
                zip(digit.lengths_m, digit.radii_m, digit.flexion_limits_rad), start=1):
            link = f"{d}_{k}"
            mass, inertia = capsule_mass_inertia(radius, length)
            pose = (length / 2, 0, 0, 0, math.pi / 2, 0)
            color = SKIN if k % 2 else SKIN_DARK
            links.append(f"""    <link name="{link}">
      <pose relative_to="{parent}">{_fmt((offset, 0, 0, 0, 0, 0))}</pose>
{_inertial(mass, *inertia, pose=(length / 2, 0, 0, 0, 0, 0))}{_capsule_geometry(
                link, radius, length, pose, contact, color)}{
                _phalanx_pads(link, radius, length) if pads else ""}    </link>
""")
            # Flexion about -y curls the digit toward +z of its base (the palm side).
            joints.append(_joint(f"{d}_flex{k}", "revolute", parent, link, (0, -1, 0),
                                 limits, EFFORT["finger_Nm"], 2e-4))
            members.append(link)
            parent = link
            offset = length
    member_xml = "\n".join(f"      <drake:member>{m}</drake:member>" for m in members)
    palm = "a box palm with a grid of pads on its face" if palm_pads else "a box palm"
    return f"""<?xml version="1.0"?>
<!-- Generated by grasp/model_generator.py; edit that file, not this one. -->
<!-- A human-like right hand: {palm}, five digits of three capsule phalanges. The digit
     base is a universal joint built as two revolute joints (abduction, then flexion) on
     intersecting orthogonal axes with a light knuckle link between them. The palm rides on
     actuated x, y, z prismatic joints and a wrist rotation about the vertical. -->
<sdf version="1.9">
  <model name="hand">
{''.join(links)}{''.join(joints)}    <drake:collision_filter_group name="hand_self">
{member_xml}
      <drake:ignored_collision_filter_group>hand_self</drake:ignored_collision_filter_group>
    </drake:collision_filter_group>
  </model>
</sdf>
"""


class _Parts:
    """Collects primitive parts of an object and sums their inertia (mass spread by volume)."""

    def __init__(self):
        self.xml = []
        self.parts = []  # (volume, centre, inertia_per_mass_about_centre as 3x3 in object frame)

    def add_box(self, name, size, xyz, yaw, color):
        x, y, z = size
        c, s = math.cos(yaw), math.sin(yaw)
        R = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
        J = np.diag(box_inertia(1.0, size))
        self.parts.append((x * y * z, np.array(xyz), R @ J @ R.T))
        self.xml.append(_box_geometry(name, size, tuple(xyz) + (0, 0, yaw), OBJECT_CONTACT, color))

    def add_cylinder(self, name, radius, length, xyz, color):
        v = math.pi * radius * radius * length
        J = np.diag([(3 * radius**2 + length**2) / 12] * 2 + [radius**2 / 2])
        self.parts.append((v, np.array(xyz), J))
        geom = f"<cylinder><radius>{radius:.6g}</radius><length>{length:.6g}</length></cylinder>"
        self.xml.append(f"""      <visual name="{name}_visual">
        <pose>{_fmt(tuple(xyz) + (0, 0, 0))}</pose>
        <geometry>{geom}</geometry>
        <material><diffuse>{_fmt(color)}</diffuse></material>
      </visual>
      <collision name="{name}_collision">
        <pose>{_fmt(tuple(xyz) + (0, 0, 0))}</pose>
        <geometry>{geom}</geometry>
{contact_props(**OBJECT_CONTACT)}      </collision>
""")

    def add_capsule(self, name, radius, length, xyz, rpy, color):
        """A capsule whose axis is the z axis of the pose (SDF convention)."""
        mass, (i_axis, i_perp, _) = capsule_mass_inertia(radius, length)
        v = mass / DENSITY_KG_PER_M3
        R = _rpy_matrix(rpy)
        J = R @ np.diag([i_perp, i_perp, i_axis]) @ R.T / mass
        self.parts.append((v, np.array(xyz), J))
        self.xml.append(_capsule_geometry(name, radius, length, tuple(xyz) + tuple(rpy),
                                          OBJECT_CONTACT, color))

    def add_foot(self, name, radius, xyz):
        """A small collision-only sphere under a flat base (no mass, no visual).

        Point contact between two boxes (or a cylinder and a box) reports one point, the
        deepest, so a box resting on the table rocks from corner to corner at every step. Feet
        at the base's corners give it several points to stand on, as Drake's own manipulation
        examples do for bricks.
        """
        self.xml.append(f"""      <collision name="{name}_collision">
        <pose>{_fmt(tuple(xyz) + (0, 0, 0))}</pose>
        <geometry><sphere><radius>{radius:.6g}</radius></sphere></geometry>
{contact_props(**OBJECT_CONTACT)}      </collision>
""")

    def mass_properties(self, mass):
        volume = sum(p[0] for p in self.parts)
        com = sum(p[0] * p[1] for p in self.parts) / volume
        inertia = np.zeros((3, 3))
        for v, c, J in self.parts:
            m = mass * v / volume
            d = c - com
            inertia += m * J + m * (np.dot(d, d) * np.eye(3) - np.outer(d, d))
        return com, inertia


def _rpy_matrix(rpy):
    r, p, y = rpy
    Rx = np.array([[1, 0, 0], [0, math.cos(r), -math.sin(r)], [0, math.sin(r), math.cos(r)]])
    Ry = np.array([[math.cos(p), 0, math.sin(p)], [0, 1, 0], [-math.sin(p), 0, math.cos(p)]])
    Rz = np.array([[math.cos(y), -math.sin(y), 0], [math.sin(y), math.cos(y), 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def _finish(name, description, parts, mass):
    com, inertia = parts.mass_properties(mass)
    xml = "".join(parts.xml)
    inertial = _inertial(mass, inertia[0, 0], inertia[1, 1], inertia[2, 2],
                         pose=tuple(com) + (0, 0, 0), ixy=inertia[0, 1], ixz=inertia[0, 2],
                         iyz=inertia[1, 2])
    return f"""<?xml version="1.0"?>
<!-- Generated by grasp/model_generator.py; edit that file, not this one. -->
<!-- {description} The model frame is at the object's lowest point, z up. -->
<sdf version="1.9">
  <model name="{name}">
    <link name="{name}">
{inertial}{xml}    </link>
  </model>
</sdf>
"""


BOX_SIZE_M = (0.06, 0.06, 0.10)
BOX_MASS_KG = 0.15
FOOT_RADIUS_M = 0.002
FOOT_DROP_M = 0.0002  # the feet reach this far below the flat base, which never touches


def box_sdf():
    parts = _Parts()
    parts.add_box("box", BOX_SIZE_M, (0, 0, FOOT_DROP_M + BOX_SIZE_M[2] / 2), 0.0,
                  (0.85, 0.35, 0.20, 1.0))
    inset = FOOT_RADIUS_M
    for k, (sx, sy) in enumerate(((1, 1), (1, -1), (-1, 1), (-1, -1))):
        parts.add_foot(f"foot_{k}", FOOT_RADIUS_M,
                       (sx * (BOX_SIZE_M[0] / 2 - inset), sy * (BOX_SIZE_M[1] / 2 - inset),
                        FOOT_RADIUS_M))
    return _finish("box", "Training object: a 6 x 6 x 10 cm box, 0.15 kg.", parts, BOX_MASS_KG)


MUG = dict(outer_radius_m=0.034, wall_m=0.006, height_m=0.090, base_m=0.008, segments=12,
           mass_kg=0.25, handle_radius_m=0.006)


def mug_sdf():
    """A mug: a ring of wall boxes (the opening is real), a disk base and a capsule handle."""
    parts = _Parts()
    color = (0.25, 0.45, 0.80, 1.0)
    r_out, wall, h, n = MUG["outer_radius_m"], MUG["wall_m"], MUG["height_m"], MUG["segments"]
    r_mid = r_out - wall / 2
    # Each segment's outer face is a chord; widen it slightly so that the ring has no gaps.
    chord = 2 * r_out * math.tan(math.pi / n) * 1.02
    for k in range(n):
        yaw = 2 * math.pi * k / n
        parts.add_box(f"wall_{k}", (wall, chord, h - MUG["base_m"]),
                      (r_mid * math.cos(yaw), r_mid * math.sin(yaw),
                       FOOT_DROP_M + MUG["base_m"] + (h - MUG["base_m"]) / 2), yaw, color)
    base_radius = r_out - wall / 2
    parts.add_cylinder("base", base_radius, MUG["base_m"],
                       (0, 0, FOOT_DROP_M + MUG["base_m"] / 2), color)
    for k in range(8):
        angle = 2 * math.pi * (k + 0.5) / 8
        parts.add_foot(f"foot_{k}", FOOT_RADIUS_M,
                       ((base_radius - FOOT_RADIUS_M) * math.cos(angle),
                        (base_radius - FOOT_RADIUS_M) * math.sin(angle), FOOT_RADIUS_M))
    # Handle on +x: two horizontal capsules and a vertical one, 2.5 cm out from the wall.
    hr, reach = MUG["handle_radius_m"], 0.025
    z_lo, z_hi = 0.025, 0.070
    for label, z in (("low", z_lo), ("high", z_hi)):
        parts.add_capsule(f"handle_{label}", hr, reach, (r_out + reach / 2 - 0.002, 0, z),
                          (0, math.pi / 2, 0), color)
    parts.add_capsule("handle_side", hr, z_hi - z_lo, (r_out + reach - 0.002, 0, (z_lo + z_hi) / 2),
                      (0, 0, 0), color)
    return _finish("mug", "Unseen test object: a mug, 6.8 cm across and 9 cm tall with a handle, "
                   "0.25 kg. Its wall is a ring of boxes, so the opening and the handle's hole are "
                   "real in contact.", parts, MUG["mass_kg"])


BANANA = dict(arc_radius_m=0.14, arc_angle_rad=math.radians(70), pieces=6, mass_kg=0.12,
              radii_m=(0.012, 0.016, 0.018, 0.018, 0.016, 0.012))


def banana_sdf():
    """A banana: capsules along an arc about 19 cm end to end, lying on its curved side.

    The arc is drawn in a horizontal plane, bulging toward -x; the banana then rolls about its
    long axis (y) until it rests on its thick middle and both tips, as a real one does. The
    model is built in that rest pose, so it starts still.
    """
    parts = _Parts()
    color = (0.95, 0.85, 0.20, 1.0)
    R, phi, n = BANANA["arc_radius_m"], BANANA["arc_angle_rad"], BANANA["pieces"]
    radii = BANANA["radii_m"]
    r_mid, r_tip = max(radii), radii[0]
    angles = [-phi / 2 + phi * (k + 0.5) / n for k in range(n)]
    seg_len = 2 * R * math.sin(phi / (2 * n))
    # Roll: the tip end-spheres (at x_tip) and the middle come to the same lowest height.
    x_tip = R * (1 - math.cos(phi / 2))
    roll = math.asin((r_mid - r_tip) / x_tip)
    R_roll = _rpy_matrix((0.0, roll, 0.0))
    pieces = []
    for a, r in zip(angles, radii):
        centre = R_roll @ np.array([R * (1 - math.cos(a)), R * math.sin(a), r_mid])
        # The capsule's axis along the arc's tangent (sin a, cos a), then rolled.
        rotation = R_roll @ _rpy_matrix((0.0, math.pi / 2, math.pi / 2 - a))
        pieces.append((centre, rotation, r))
    # The lowest point of any end sphere comes to z = 0.
    lowest = min(min((c + s * seg_len / 2 * Rm[:, 2])[2] for s in (-1, 1)) - r
                 for c, Rm, r in pieces)
    for k, (centre, rotation, r) in enumerate(pieces):
        parts.add_capsule(f"piece_{k}", r, seg_len, tuple(centre - [0, 0, lowest]),
                          _matrix_rpy(rotation), color)
    return _finish("banana", "Unseen test object: a banana, six capsules on an arc about 19 cm "
                   "end to end, 0.12 kg, resting on its curved side.", parts, BANANA["mass_kg"])


def _matrix_rpy(R):
    """Roll-pitch-yaw (SDF's fixed-axis x-y-z) of a rotation matrix, away from gimbal lock."""
    pitch = math.asin(-max(-1.0, min(1.0, R[2, 0])))
    roll = math.atan2(R[2, 1], R[2, 2])
    yaw = math.atan2(R[1, 0], R[0, 0])
    return (roll, pitch, yaw)


TABLE_SIZE_M = (1.2, 1.2, 0.05)


def table_sdf():
    xml = _box_geometry("top", TABLE_SIZE_M, (0, 0, -TABLE_SIZE_M[2] / 2, 0, 0, 0), TABLE_CONTACT,
                        (0.55, 0.45, 0.35, 1.0))
    return f"""<?xml version="1.0"?>
<!-- Generated by grasp/model_generator.py; edit that file, not this one. -->
<!-- The table: its top surface is at z = 0 of the model frame. Welded to the world. -->
<sdf version="1.9">
  <model name="table">
    <link name="table">
{_inertial(10.0, 1.0, 1.0, 1.0)}{xml}    </link>
  </model>
</sdf>
"""


GENERATORS = {
    "hand.sdf": hand_sdf,
    "hand_pads.sdf": lambda: hand_sdf(pads=True),
    "hand_hydroelastic.sdf": lambda: hand_sdf(contact=HAND_HYDROELASTIC, palm_pads=False),
    "box.sdf": box_sdf,
    "mug.sdf": mug_sdf,
    "banana.sdf": banana_sdf,
    "table.sdf": table_sdf,
}


def _with_test_set(generators):
    from grasp.test_set import generators as test_set_generators

    return {**generators, **test_set_generators()}


GENERATORS = _with_test_set(GENERATORS)


def main():
    for filename, make in GENERATORS.items():
        (MODELS_DIR / filename).parent.mkdir(parents=True, exist_ok=True)
        (MODELS_DIR / filename).write_text(make())
        print(f"wrote models/{filename}")


if __name__ == "__main__":
    main()
