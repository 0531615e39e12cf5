"""The project's test set: objects a user might bring, kept apart from the three shipped ones
and never trained on (models/test_set/, written by `python -m grasp.model_generator`).

They are written the way a user writes an SDF file: one link of primitives (or an OBJ mesh),
an inertia from the shape's formula, the link frame at the object's centre or at its base,
and `drake:` contact properties on some and not on others, so that evaluating them exercises
what the project does for a user's model (its lowest point on the table, contact defaults,
feet under flat bases, starts from its top).
"""

import math
from dataclasses import dataclass

FOLDER = "test_set"  # under models/ (grasp.objects.TEST_SET_FOLDER)


@dataclass(frozen=True)
class TestObject:
    name: str
    kind: str  # cylinder, sphere, box, bottle, ring, cone (mesh), hex_prism (mesh)
    size_m: tuple  # cylinder (r, h); sphere (r,); box (x, y, z); bottle (r, h, neck r, neck h);
    # ring (ring radius, tube radius, pieces); cone (r, h); hex_prism (circumradius, h)
    mass_kg: float
    drake_tags: bool
    centred: bool = True  # the link frame at the object's centre (else at its base)


TEST_OBJECTS = (
    TestObject("can", "cylinder", (0.033, 0.11), 0.30, False),
    TestObject("tall_can", "cylinder", (0.030, 0.22), 0.45, True, centred=False),
    TestObject("thin_cylinder", "cylinder", (0.012, 0.15), 0.06, False),
    TestObject("small_ball", "sphere", (0.025,), 0.08, True),
    TestObject("large_ball", "sphere", (0.045,), 0.30, False),
    TestObject("small_cube", "box", (0.04, 0.04, 0.04), 0.07, False),
    TestObject("large_cube", "box", (0.08, 0.08, 0.08), 0.45, True, centred=False),
    TestObject("rod", "box", (0.25, 0.02, 0.02), 0.12, False),
    TestObject("bottle", "bottle", (0.035, 0.14, 0.013, 0.06), 0.35, True, centred=False),
    TestObject("tin", "cylinder", (0.05, 0.03), 0.20, True),
    TestObject("ring", "ring", (0.045, 0.008, 10), 0.10, False),
    TestObject("cone", "cone", (0.04, 0.10), 0.15, False, centred=False),
    TestObject("hex_prism", "hex_prism", (0.035, 0.08), 0.20, True, centred=False),
)

# The contact of the objects that carry `drake:` tags: their own, other than the defaults a
# user's untagged object gets (grasp.model_generator.OBJECT_CONTACT).
TAGGED_CONTACT = dict(stiffness_N_per_m=8.0e4, dissipation_s_per_m=20.0, mu=0.7)


def _f(*values):
    return " ".join(f"{v:.6g}" for v in values)


def _height(o: TestObject) -> float:
    if o.kind in ("cylinder", "cone", "hex_prism"):
        return o.size_m[1]
    if o.kind == "sphere":
        return 2 * o.size_m[0]
    if o.kind == "box":
        return o.size_m[2]
    if o.kind == "bottle":
        return o.size_m[1] + o.size_m[3]
    return 2 * o.size_m[1]  # ring


def _inertia(o: TestObject):
    """(centre of mass height above the base, (ixx, iyy, izz) about it) of a uniform solid."""
    m = o.mass_kg
    if o.kind == "cylinder":
        r, h = o.size_m
        return h / 2, (m * (3 * r * r + h * h) / 12,) * 2 + (m * r * r / 2,)
    if o.kind == "sphere":
        r = o.size_m[0]
        return r, (2 * m * r * r / 5,) * 3
    if o.kind == "box":
        x, y, z = o.size_m
        return z / 2, (m * (y * y + z * z) / 12, m * (x * x + z * z) / 12,
                       m * (x * x + y * y) / 12)
    if o.kind == "bottle":
        r, h, rn, hn = o.size_m
        v_body, v_neck = r * r * h, rn * rn * hn
        m_body, m_neck = m * v_body / (v_body + v_neck), m * v_neck / (v_body + v_neck)
        z_body, z_neck = h / 2, h + hn / 2
        com = (m_body * z_body + m_neck * z_neck) / m
        ixx = sum(mi * (3 * ri * ri + hi * hi) / 12 + mi * (zi - com) ** 2
                  for mi, ri, hi, zi in ((m_body, r, h, z_body), (m_neck, rn, hn, z_neck)))
        return com, (ixx, ixx, m_body * r * r / 2 + m_neck * rn * rn / 2)
    if o.kind == "ring":
        R, a, _ = o.size_m  # a torus
        izz = m * (R * R + 3 * a * a / 4)
        return a, (m * (R * R / 2 + 5 * a * a / 8),) * 2 + (izz,)
    if o.kind == "cone":
        r, h = o.size_m
        return h / 4, (m * (3 * r * r / 20 + 3 * h * h / 80),) * 2 + (3 * m * r * r / 10,)
    a, h = o.size_m  # hex prism: circumradius a
    return h / 2, (m * (5 * a * a / 24 + h * h / 12),) * 2 + (5 * m * a * a / 12,)


def _collisions(o: TestObject, base_z: float) -> list:
    """(name, pose xyz rpy, geometry xml) of the collision and visual shapes."""
    if o.kind == "cylinder":
        r, h = o.size_m
        return [("body", (0, 0, base_z + h / 2, 0, 0, 0),
                 f"<cylinder><radius>{r:.6g}</radius><length>{h:.6g}</length></cylinder>")]
    if o.kind == "sphere":
        r = o.size_m[0]
        return [("body", (0, 0, base_z + r, 0, 0, 0), f"<sphere><radius>{r:.6g}</radius></sphere>")]
    if o.kind == "box":
        return [("body", (0, 0, base_z + o.size_m[2] / 2, 0, 0, 0),
                 f"<box><size>{_f(*o.size_m)}</size></box>")]
    if o.kind == "bottle":
        r, h, rn, hn = o.size_m
        return [("body", (0, 0, base_z + h / 2, 0, 0, 0),
                 f"<cylinder><radius>{r:.6g}</radius><length>{h:.6g}</length></cylinder>"),
                ("neck", (0, 0, base_z + h + hn / 2, 0, 0, 0),
                 f"<cylinder><radius>{rn:.6g}</radius><length>{hn:.6g}</length></cylinder>")]
    if o.kind == "ring":
        R, a, n = o.size_m
        length = 2 * R * math.sin(math.pi / n)
        shapes = []
        for k in range(n):
            angle = 2 * math.pi * (k + 0.5) / n
            # A capsule along the ring's tangent, lying on the table.
            shapes.append((f"piece_{k}", (R * math.cos(angle), R * math.sin(angle), base_z + a,
                                          math.pi / 2, 0, angle),
                           f"<capsule><radius>{a:.6g}</radius><length>{length:.6g}</length>"
                           "</capsule>"))
        return shapes
    return [("body", (0, 0, base_z, 0, 0, 0),
             f"<mesh><uri>{o.name}.obj</uri></mesh>")]


def sdf(o: TestObject) -> str:
    # Imported here: grasp.model_generator imports this module as it loads.
    from grasp.model_generator import contact_props

    com_height, (ixx, iyy, izz) = _inertia(o)
    height = _height(o)
    # A centred frame sits at half the height: the base is below it.
    base_z = -height / 2 if o.centred else 0.0
    shapes = []
    for name, pose, geometry in _collisions(o, base_z):
        contact = "\n" + contact_props(**TAGGED_CONTACT).rstrip() if o.drake_tags else ""
        shapes.append(f"""      <collision name="{name}">
        <pose>{_f(*pose)}</pose>
        <geometry>{geometry}</geometry>{contact}
      </collision>
      <visual name="{name}_visual">
        <pose>{_f(*pose)}</pose>
        <geometry>{geometry}</geometry>
      </visual>
""")
    return f"""<?xml version="1.0"?>
<!-- Generated by grasp/model_generator.py (grasp/test_set.py); a test object, never trained on. -->
<sdf version="1.9">
  <model name="{o.name}">
    <link name="{o.name}">
      <inertial>
        <pose>{_f(0, 0, base_z + com_height, 0, 0, 0)}</pose>
        <mass>{o.mass_kg:.6g}</mass>
        <inertia><ixx>{ixx:.6g}</ixx><iyy>{iyy:.6g}</iyy><izz>{izz:.6g}</izz>
          <ixy>0</ixy><ixz>0</ixz><iyz>0</iyz></inertia>
      </inertial>
{"".join(shapes)}    </link>
  </model>
</sdf>
"""


def obj(o: TestObject) -> str:
    """An OBJ mesh with its base at z = 0: a cone (24 sides) or a hexagonal prism."""
    if o.kind == "cone":
        r, h = o.size_m
        n = 24
        vertices = [(r * math.cos(2 * math.pi * k / n), r * math.sin(2 * math.pi * k / n), 0.0)
                    for k in range(n)] + [(0.0, 0.0, 0.0), (0.0, 0.0, h)]
        faces = [(n + 1, (k + 1) % n + 1, k + 1) for k in range(n)]  # the base, facing down
        faces += [(k + 1, (k + 1) % n + 1, n + 2) for k in range(n)]  # the sides, outward
    else:
        a, h = o.size_m
        ring = [(a * math.cos(math.pi * k / 3), a * math.sin(math.pi * k / 3)) for k in range(6)]
        vertices = [(x, y, 0.0) for x, y in ring] + [(x, y, h) for x, y in ring]
        faces = [(1, 6, 5, 4, 3, 2), (7, 8, 9, 10, 11, 12)]
        faces += [(k + 1, (k + 1) % 6 + 1, (k + 1) % 6 + 7, k + 7) for k in range(6)]
    lines = [f"# {o.name}: a test object's mesh, generated by grasp/model_generator.py"]
    lines += [f"v {_f(*v)}" for v in vertices]
    lines += ["f " + " ".join(str(i) for i in face) for face in faces]
    return "\n".join(lines) + "\n"


def generators() -> dict:
    """{path under models/: a function writing it} for every test object's files."""
    out = {}
    for o in TEST_OBJECTS:
        out[f"{FOLDER}/{o.name}.sdf"] = lambda o=o: sdf(o)
        if o.kind in ("cone", "hex_prism"):
            out[f"{FOLDER}/{o.name}.obj"] = lambda o=o: obj(o)
    return out
