"""Target objects: shipped ones by name, or any SDF file with exactly one free body.

Shipped models put their model frame at the object's lowest point with z up, stand flat bases
on small feet and carry `drake:` contact properties. A user's model need do none of that: it
is checked before any simulation (a positive mass, a physically valid inertia, finite poses,
collision geometry of non-zero size that the hand can span), placed with its lowest collision
point on the table, given the project's object contact properties where its SDF names none,
and given feet under a flat base (a box or an upright cylinder at its lowest level), so that
it lies still under point contact.
"""

import math
import re
import xml.etree.ElementTree as ElementTree
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from pydrake.geometry import (AddRigidHydroelasticProperties, Box, Capsule, Convex, Cylinder,
                              Ellipsoid, Mesh, ProximityProperties, RoleAssign, SceneGraph,
                              Sphere)
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import (AddMultibodyPlantSceneGraph, CoulombFriction,
                                     MultibodyPlant)
from pydrake.multibody.tree import RotationalInertia
from pydrake.systems.framework import DiagramBuilder
from scipy.spatial import ConvexHull, QhullError

from grasp.atomic import atomic_output
from grasp.model_generator import FOOT_DROP_M, FOOT_RADIUS_M, MODELS_DIR, OBJECT_CONTACT

# Rigid hydroelastic objects (against the hydroelastic hand): the surface mesh of a curved
# shape is made at this resolution, finer than the hand's 1 cm capsules.
RIGID_RESOLUTION_HINT_M = 0.005

PACKAGE_NAME = "grasp_models"
SHIPPED_OBJECTS = ("box", "mug", "banana")
TEST_SET_FOLDER = "test_set"  # the project's test objects, never trained on


class ObjectModelError(ValueError):
    """An object model cannot be used: missing, unparsable, or not one free body."""


def package_url(filename: str) -> str:
    return f"package://{PACKAGE_NAME}/{filename}"


def add_package(parser: Parser) -> None:
    if not parser.package_map().Contains(PACKAGE_NAME):
        parser.package_map().AddPackageXml(str(MODELS_DIR / "package.xml"))


@dataclass(frozen=True)
class ObjectSource:
    """Where an object model comes from: a package URL or a file path."""

    name: str  # a short name for reports
    url: str = ""
    path: str = ""
    # The collision geometries of a user's model that take the project's contact defaults.
    contact_defaults: tuple = ()
    # A user's model as it travels to another machine: (name, bytes) of the SDF file and of
    # the files it names by relative URI (meshes), set by `portable_source`.
    files: tuple = ()

    def add_to(self, parser: Parser):
        add_package(parser)
        if self.url:
            return parser.AddModels(url=self.url)
        return parser.AddModels(file_name=self.path)


def test_set_names() -> tuple:
    """The objects of the project's test set (models/test_set/), by name."""
    return tuple(sorted(p.stem for p in (MODELS_DIR / TEST_SET_FOLDER).glob("*.sdf")))


def resolve_object(name_or_path: str) -> ObjectSource:
    """A shipped object's name, a test-set object's name, or a path to an SDF file; checks
    that it can be used. Test-set objects load as a user's files do."""
    if name_or_path in SHIPPED_OBJECTS:
        return ObjectSource(name=name_or_path, url=package_url(f"{name_or_path}.sdf"))
    if name_or_path in test_set_names():
        name_or_path = str(MODELS_DIR / TEST_SET_FOLDER / f"{name_or_path}.sdf")
    if not name_or_path.strip():
        raise ObjectModelError(f"an empty object name; expected one of "
                               f"{', '.join(SHIPPED_OBJECTS)} or a path to an SDF file")
    path = Path(name_or_path)
    if path.suffix.lower() != ".sdf" and not path.exists():
        raise ObjectModelError(f"unknown object {name_or_path!r}: expected one of "
                               f"{', '.join(SHIPPED_OBJECTS)}, a test-set object "
                               f"({', '.join(test_set_names())}) or a path to an SDF file")
    if path.is_dir():
        raise ObjectModelError(f"{path}: is a folder; expected an SDF file")
    if not path.is_file():
        raise ObjectModelError(f"{path}: no such SDF file")
    source = ObjectSource(name=path.stem, path=str(path.resolve()))
    return check_object(source)


def portable_source(source: ObjectSource) -> ObjectSource:
    """The source with its model's files inside it, for a worker on another machine, where
    the path may not exist: the SDF and every file it names by a relative URI, each once. A
    shipped object travels by its package URL (the package is installed on every worker)."""
    if not source.path or source.files:
        return source
    sdf = Path(source.path)
    names = dict.fromkeys(uri.text.strip() for uri in _sdf_root(sdf).iter("uri") if uri.text)
    files = [(sdf.name, sdf.read_bytes())] + [
        (name, (sdf.parent / name).read_bytes()) for name in names
        if "://" not in name and (sdf.parent / name).is_file()]
    return replace(source, files=tuple(files))


def source_on_this_machine(source: ObjectSource) -> ObjectSource:
    """A portable source's files written to a folder of this machine named by their content
    (written once, shared by the runs that use them); other sources as they are."""
    if not source.files:
        return source
    import hashlib
    import tempfile

    digest = hashlib.sha256()
    for name, data in source.files:
        digest.update(name.encode() + b"\0" + data)
    folder = Path(tempfile.gettempdir()) / f"grasp-object-{digest.hexdigest()[:16]}"
    for name, data in source.files:
        target = folder / name
        if not target.is_file() or target.read_bytes() != data:
            with atomic_output(target) as f:  # workers on one machine may write it at once
                f.write(data)
    return replace(source, path=str(folder / source.files[0][0]), files=())


def resolve_objects(names) -> list:
    """Several objects (names or paths), each checked; none: the project's whole test set."""
    names = list(names) or list(test_set_names())
    sources = [resolve_object(name) for name in names]
    if len({s.name for s in sources}) < len(sources):
        raise ObjectModelError(f"two objects share a name ({', '.join(s.name for s in sources)})"
                               ": their result files would too")
    return sources


def contact_defaults_note(source: ObjectSource) -> str:
    """What to tell a user whose model names no contact properties (empty if it names them)."""
    if not source.contact_defaults:
        return ""
    c = OBJECT_CONTACT
    return (f"note: {source.path}: {len(source.contact_defaults)} collision geometr"
            f"{'y has' if len(source.contact_defaults) == 1 else 'ies have'} no drake: contact "
            f"properties; using the project's object defaults (point contact stiffness "
            f"{c['stiffness_N_per_m']:g} N/m, Hunt-Crossley dissipation "
            f"{c['dissipation_s_per_m']:g} s/m, friction {c['mu']:g} where none is given)")


def _parse_error_line(error: Exception) -> str:
    lines = [ln.strip() for ln in str(error).splitlines() if ln.strip()]
    return lines[0] if lines else type(error).__name__


# The widest an object may be, across its narrowest horizontal extent, for the hand to reach
# around it: the outer edges of the open hand's thumb and index tips, measured on
# models/hand.sdf (tests/test_models.py measures it again).
HAND_SPAN_M = 0.27
SMALLEST_OBJECT_M = 0.005  # every extent below this: nothing for the fingers to close on


def check_object(source: ObjectSource) -> ObjectSource:
    """Parses the model alone and checks what a simulation needs of it: one free body, a
    positive mass, a physically valid inertia, collision geometry of non-zero size with
    finite poses, and a size the hand can span. Returns the source, with the geometries that
    will take the project's contact defaults."""
    plant, scene_graph = AddMultibodyPlantSceneGraph(DiagramBuilder(), 0.001)
    parser = Parser(plant)
    where = source.path or source.url
    if source.path:
        # Drake's parser replaces a negative mass, an impossible inertia or a zero size with a
        # default and only warns: what the user wrote is checked first.
        _check_declared(Path(source.path))
    try:
        instances = source.add_to(parser)
    except Exception as e:  # the parser raises RuntimeError or SyntaxError-like messages
        raise ObjectModelError(f"{where}: cannot parse: {_parse_error_line(e)}") from None
    body = the_free_body(plant, instances, source)
    link = f"{where}: link {body.name()!r}"
    mass = body.default_mass()
    if not (math.isfinite(mass) and mass > 0):
        raise ObjectModelError(f"{link}: <inertial><mass> must be a positive number of kg, "
                               f"got {mass:g}")
    M = body.default_spatial_inertia()
    if not M.IsPhysicallyValid():
        moments = np.diag(M.CalcRotationalInertia().CopyToFullMatrix3())
        raise ObjectModelError(f"{link}: <inertial><inertia> is not physically valid: the "
                               "moments must be positive, each at most the sum of the other "
                               f"two, got ixx, iyy, izz = {', '.join(f'{m:g}' for m in moments)}")
    inspector = scene_graph.model_inspector()
    geometries = plant.GetCollisionGeometriesForBody(body)
    if not geometries:
        raise ObjectModelError(f"{link}: no <collision> geometry: the hand has nothing to touch")
    corners = collision_box_corners(plant, scene_graph, body)
    extent = corners.max(axis=0) - corners.min(axis=0)
    if min(extent[:2]) > HAND_SPAN_M:
        raise ObjectModelError(f"{link}: {100 * extent[0]:.1f} x {100 * extent[1]:.1f} cm "
                               f"across: the hand spans at most {100 * HAND_SPAN_M:.0f} cm")
    if max(extent) < SMALLEST_OBJECT_M:
        raise ObjectModelError(f"{link}: at most {1000 * max(extent):.1f} mm in every "
                               f"direction: the fingers need at least "
                               f"{1000 * SMALLEST_OBJECT_M:.0f} mm to close on")
    if not source.path:
        return source
    missing = [inspector.GetName(g) for g in geometries
               if not _has_contact_properties(inspector.GetProximityProperties(g))]
    return replace(source, contact_defaults=tuple(missing))


def _sdf_root(path: Path):
    """The SDF file's XML tree; `drake:` elements read without their namespace declaration,
    as Drake's parser reads them."""
    text = re.sub(r"<(/?)drake:", r"<\1drake_", path.read_text(encoding="utf-8"))
    try:
        return ElementTree.fromstring(text)
    except ElementTree.ParseError as e:
        raise ObjectModelError(f"{path}: cannot parse: {e}") from None


def _check_declared(path: Path):
    """Checks the masses, inertias, collision sizes and poses an SDF file declares."""
    root = _sdf_root(path)

    def numbers(element, tag):
        found = element.find(tag)
        if found is None or found.text is None:
            return None
        try:
            return [float(v) for v in found.text.split()]
        except ValueError:
            raise ObjectModelError(f"{path}: <{tag}> of {element.tag} {element.get('name')!r} "
                                   f"is not numbers: {found.text.strip()!r}") from None

    for link in root.iter("link"):
        where = f"{path}: link {link.get('name')!r}"
        inertial = link.find("inertial")
        if inertial is not None:
            mass = numbers(inertial, "mass")
            if mass is not None and not (math.isfinite(mass[0]) and mass[0] > 0):
                raise ObjectModelError(f"{where}: <inertial><mass> must be a positive number "
                                       f"of kg, got {mass[0]:g}")
            moments = [numbers(inertial, f"inertia/{k}") for k in
                       ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")]
            if all(m is not None for m in moments):
                moments = [m[0] for m in moments]
                if not RotationalInertia(*moments).CouldBePhysicallyValid():
                    raise ObjectModelError(
                        f"{where}: <inertial><inertia> is not physically valid: the principal "
                        "moments must be positive, each at most the sum of the other two, got "
                        f"ixx, iyy, izz = {', '.join(f'{m:g}' for m in moments[:3])}")
        for element in (link, *link.iter("collision")):
            pose = numbers(element, "pose")
            if pose is not None and not all(math.isfinite(v) for v in pose):
                raise ObjectModelError(f"{where}: the <pose> of {element.tag} "
                                       f"{element.get('name')!r} is not finite: {pose}")
        for collision in link.iter("collision"):
            geometry = collision.find("geometry")
            for shape in (geometry if geometry is not None else []):
                sizes = [v for tag in ("radius", "length", "size", "radii")
                         for v in (numbers(shape, tag) or [])]
                if shape.tag != "mesh" and not all(math.isfinite(v) and v > 0 for v in sizes):
                    raise ObjectModelError(
                        f"{where}: <collision name={collision.get('name')!r}>: every size of "
                        f"its {shape.tag} must be positive, got "
                        f"{', '.join(f'{v:g}' for v in sizes)}")


def _has_contact_properties(properties) -> bool:
    return properties is not None and (
        properties.HasProperty("material", "point_contact_stiffness")
        or properties.HasProperty("material", "hunt_crossley_dissipation"))


# What Drake's parser gives a collision whose SDF names no friction.
DRAKE_DEFAULT_FRICTION = 1.0


def prepare_user_object(plant: MultibodyPlant, scene_graph: SceneGraph, instances):
    """Before the plant is finalized: the project's contact defaults on every collision
    geometry of a user's model that names none, and feet under its flat bases."""
    inspector = scene_graph.model_inspector()
    c = OBJECT_CONTACT
    for body in _free_bodies(plant, instances):
        geometries = plant.GetCollisionGeometriesForBody(body)
        for geometry in geometries:
            given = inspector.GetProximityProperties(geometry)
            if _has_contact_properties(given):
                continue
            properties = ProximityProperties(given) if given is not None \
                else ProximityProperties()
            friction = properties.GetPropertyOrDefault("material", "coulomb_friction", None)
            if friction is None or (friction.static_friction() == DRAKE_DEFAULT_FRICTION
                                    and friction.dynamic_friction() == DRAKE_DEFAULT_FRICTION):
                properties.UpdateProperty("material", "coulomb_friction",
                                          CoulombFriction(c["mu"], c["mu"]))
            properties.UpdateProperty("material", "point_contact_stiffness",
                                      c["stiffness_N_per_m"])
            properties.UpdateProperty("material", "hunt_crossley_dissipation",
                                      c["dissipation_s_per_m"])
            scene_graph.AssignRole(plant.get_source_id(), geometry, properties,
                                   RoleAssign.kReplace)
        _add_feet(plant, scene_graph, body, geometries)


def make_rigid_hydroelastic(plant: MultibodyPlant, scene_graph: SceneGraph, instances):
    """Before the plant is finalized: every collision geometry of the objects' free bodies that
    has no hydroelastic compliance of its own becomes rigid hydroelastic, so that the compliant
    hand meets it in a contact patch (a pair with neither falls back to point contact)."""
    inspector = scene_graph.model_inspector()
    for body in _free_bodies(plant, instances):
        for geometry in plant.GetCollisionGeometriesForBody(body):
            properties = ProximityProperties(inspector.GetProximityProperties(geometry))
            if properties.HasProperty("hydroelastic", "compliance_type"):
                continue
            AddRigidHydroelasticProperties(RIGID_RESOLUTION_HINT_M, properties)
            scene_graph.AssignRole(plant.get_source_id(), geometry, properties,
                                   RoleAssign.kReplace)


def _free_bodies(plant, instances):
    """The bodies of `instances` that no joint holds (before Finalize, when the plant cannot
    yet say which are floating)."""
    held = {plant.get_joint(j).child_body().index()
            for instance in instances for j in plant.GetJointIndices(instance)}
    return [plant.get_body(b) for instance in instances for b in plant.GetBodyIndices(instance)
            if b not in held and plant.GetCollisionGeometriesForBody(plant.get_body(b))]


def _add_feet(plant, scene_graph, body, geometries):
    """Point contact reports one point per geometry pair, the deepest, so a flat base rocks on
    the table from edge to edge. Under every box, and every upright cylinder, whose bottom face
    is the body's lowest level, this adds small collision-only spheres at the face's rim (as
    the shipped box and mug stand on), reaching `FOOT_DROP_M` below it."""
    inspector = scene_graph.model_inspector()
    lowest = min(_lowest_z(inspector, g) for g in geometries)
    feet = []
    for geometry in geometries:
        shape, X_BG = inspector.GetShape(geometry), inspector.GetPoseInFrame(geometry)
        z_axis = X_BG.rotation().matrix()[:, 2]
        if abs(z_axis[2]) < 1 - 1e-9 or _lowest_z(inspector, geometry) > lowest + 1e-4:
            continue  # tilted, or above the lowest level: not a base the body stands on
        inset = FOOT_RADIUS_M
        if isinstance(shape, Box):
            hx, hy = shape.width() / 2 - inset, shape.depth() / 2 - inset
            rim = [(sx * hx, sy * hy) for sx in (-1, 1) for sy in (-1, 1)]
        elif isinstance(shape, Cylinder):
            r = shape.radius() - inset
            rim = [(r * math.cos(2 * math.pi * (k + 0.5) / 8),
                    r * math.sin(2 * math.pi * (k + 0.5) / 8)) for k in range(8)]
        elif isinstance(shape, (Mesh, Convex)):
            rim = _hull_base_rim(inspector, geometry, inset)
        else:
            continue
        R_BG = X_BG.rotation().matrix()
        for x, y in rim:
            p_B = X_BG.translation() + R_BG @ [x, y, 0.0]
            feet.append([p_B[0], p_B[1], lowest - FOOT_DROP_M + FOOT_RADIUS_M])
    c = OBJECT_CONTACT
    for k, p_B in enumerate(feet):
        properties = ProximityProperties()
        properties.AddProperty("material", "coulomb_friction", CoulombFriction(c["mu"], c["mu"]))
        properties.AddProperty("material", "point_contact_stiffness", c["stiffness_N_per_m"])
        properties.AddProperty("material", "hunt_crossley_dissipation", c["dissipation_s_per_m"])
        plant.RegisterCollisionGeometry(body, RigidTransform(p_B), Sphere(FOOT_RADIUS_M),
                                        f"grasp_foot_{k}", properties)


def _hull_base_rim(inspector, geometry, inset, most=8):
    """Points (in the geometry's frame) around the flat bottom of a mesh's convex hull, which
    point contact uses: its lowest vertices, pulled in toward their centre by `inset`; none
    when the bottom is a point or an edge."""
    hull = inspector.GetConvexHull(geometry)
    vertices = np.array([hull.vertex(k) for k in range(hull.num_vertices())])
    low = vertices[vertices[:, 2] < vertices[:, 2].min() + 1e-4]
    if len(low) < 3 or np.linalg.matrix_rank(low[:, :2] - low[0, :2], tol=1e-4) < 2:
        return []
    centre = low[:, :2].mean(axis=0)
    angles = np.arctan2(*(low[:, :2] - centre).T[::-1])
    low = low[np.argsort(angles)][::max(1, math.ceil(len(low) / most))]
    rim = []
    for x, y, _ in low:
        away = np.array([x, y]) - centre
        rim.append(tuple(centre + away * max(0.0, 1 - inset / np.linalg.norm(away))))
    return rim


def _lowest_z(inspector, geometry) -> float:
    """The lowest point of a geometry's bounding box, in its body's frame."""
    corners = _obb_corners_G(inspector.GetObbInGeometryFrame(geometry))
    return float(inspector.GetPoseInFrame(geometry).multiply(corners.T)[2].min())


def the_free_body(plant: MultibodyPlant, instances, source: ObjectSource):
    """The one free body of `instances` (finalizing the plant if needed); raises otherwise."""
    if not plant.is_finalized():
        plant.Finalize()
    bodies = [plant.get_body(i) for i in plant.GetFloatingBaseBodies()
              if plant.get_body(i).model_instance() in instances]
    if len(bodies) != 1:
        names = ", ".join(b.name() for b in bodies) or "none"
        raise ObjectModelError(f"{source.path or source.url}: expected exactly one free body, "
                               f"found {len(bodies)} ({names})")
    return bodies[0]


_SIGNS = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])


def _obb_corners_G(obb):
    """The 8 corners (x 3) of an oriented bounding box, in its geometry's frame G."""
    X_GO = obb.pose()
    return (X_GO.rotation().matrix() @ (_SIGNS * obb.half_width()).T).T + X_GO.translation()


def _bounded_geometries(plant: MultibodyPlant, scene_graph: SceneGraph, body):
    """(geometry id, its oriented bounding box, X_BG) of each of the body's collision
    geometries that has a box: the one order `collision_obb_corners` and
    `collision_hull_points` give theirs in."""
    inspector = scene_graph.model_inspector()
    for geometry_id in plant.GetCollisionGeometriesForBody(body):
        obb = inspector.GetObbInGeometryFrame(geometry_id)
        if obb is not None:
            yield geometry_id, obb, inspector.GetPoseInFrame(geometry_id)


def collision_obb_corners(plant: MultibodyPlant, scene_graph: SceneGraph, body):
    """The corners (n x 3, body frame) of each collision geometry's own oriented bounding box
    (a mesh's: of the convex hull Drake uses for it)."""
    points = []
    for _, obb, X_BG in _bounded_geometries(plant, scene_graph, body):
        points.extend(X_BG.multiply(_obb_corners_G(obb).T).T)
    if not points:
        raise ObjectModelError(f"object body {body.name()!r} has no collision geometry")
    return np.array(points)


def bounding_box_corners(points):
    """Corners (8 x 3) of the box along the frame's axes that bounds `points` (n x 3)."""
    points = np.asarray(points)
    lo, hi = points.min(axis=0), points.max(axis=0)
    return np.where(_SIGNS > 0, hi, lo)


def _sphere_points(count=24):
    """Points on the unit sphere every π/count in latitude (the poles and the equator among
    them) and in longitude."""
    theta, phi = np.meshgrid(np.linspace(0.0, np.pi, count + 1),
                             np.linspace(0.0, 2 * np.pi, 2 * count, endpoint=False),
                             indexing="ij")
    return np.stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)],
                    axis=-1).reshape(-1, 3)


def _circle_points(radius, z, count=48):
    phi = np.linspace(0.0, 2 * np.pi, count, endpoint=False)
    return np.stack([radius * np.cos(phi), radius * np.sin(phi), np.full(count, z)], axis=1)


def _shape_points_G(inspector, geometry_id, obb):
    """Points (n x 3, geometry frame) whose convex hull is the geometry's, or that of a
    round shape sampled finely (a mesh: the convex hull Drake uses for it)."""
    shape = inspector.GetShape(geometry_id)
    if isinstance(shape, Box):
        return _SIGNS * np.array([shape.width(), shape.depth(), shape.height()]) / 2
    if isinstance(shape, Cylinder):
        half = shape.length() / 2
        return np.vstack([_circle_points(shape.radius(), z) for z in (-half, half)])
    if isinstance(shape, Sphere):
        return shape.radius() * _sphere_points()
    if isinstance(shape, Ellipsoid):
        return np.array([shape.a(), shape.b(), shape.c()]) * _sphere_points()
    if isinstance(shape, Capsule):
        ball, half = shape.radius() * _sphere_points(), shape.length() / 2
        return np.vstack([ball + [0, 0, -half], ball + [0, 0, half]])
    hull = inspector.GetConvexHull(geometry_id)
    if hull is not None:
        return np.array([hull.vertex(i) for i in range(hull.num_vertices())])
    return _obb_corners_G(obb)


def collision_hull_points(plant: MultibodyPlant, scene_graph: SceneGraph, body):
    """Per collision geometry (in `collision_obb_corners`' order), points in the body frame
    whose convex hull is the geometry's (round shapes finely sampled)."""
    inspector = scene_graph.model_inspector()
    return [X_BG.multiply(_shape_points_G(inspector, geometry_id, obb).T).T
            for geometry_id, obb, X_BG in _bounded_geometries(plant, scene_graph, body)]


def _slice_above(points, up, level):
    """The points of the convex hull of `points` at or above the plane up·p = level: the
    points there, and where the hull's edges cross the plane (every pair's segment for a
    flat or tiny set; the hull's edges otherwise)."""
    height = points @ up
    above = points[height >= level]
    try:
        triangles = ConvexHull(points).simplices
        pairs = np.unique(np.sort(np.vstack([triangles[:, [0, 1]], triangles[:, [1, 2]],
                                             triangles[:, [0, 2]]]), axis=1), axis=0)
    except QhullError:  # flat: every pair
        pairs = np.stack(np.triu_indices(len(points), k=1), axis=1)
    a, b = height[pairs[:, 0]], height[pairs[:, 1]]
    crossing = (a - level) * (b - level) < 0
    a, b, pairs = a[crossing], b[crossing], pairs[crossing]
    t = ((level - a) / (b - a))[:, None]
    return np.vstack([above, points[pairs[:, 0]] * (1 - t) + points[pairs[:, 1]] * t])


def top_part_corners(obb_corners_B, R_WB, depth_m, hull_points_B=None):
    """Corners (8 x 3, body frame) of the box along the body's axes that bounds what of the
    collision geometries (`collision_obb_corners`, 8 corners each) lies within `depth_m` of the
    highest of their tops, the body turned by R_WB: a bottle's neck without its body where the
    depth is less than the neck's height. A geometry reaching below counts whole, unless cut
    there it is narrower across (a cone's tip, a ball's cap; read where its `hull_points_B`,
    `collision_hull_points`, are given): then its cut counts. 0: every geometry, whole."""
    groups = np.asarray(obb_corners_B).reshape(-1, 8, 3)
    if depth_m <= 0:
        return bounding_box_corners(groups.reshape(-1, 3))
    R = R_WB.matrix()
    # Each geometry's height from its own points where given: a turned ball's box reaches
    # higher than the ball.
    hulls = [None] * len(groups) if hull_points_B is None else \
        [np.asarray(points) for points in hull_points_B]
    heights = [(groups[k] if hull is None else hull) @ R[2] for k, hull in enumerate(hulls)]
    tops = np.array([h.max() for h in heights])
    level = tops.max() - depth_m
    parts = []
    for k in np.flatnonzero(tops >= level):
        part, points = groups[k], hulls[k]
        if points is not None and heights[k].min() < level:
            cut = _slice_above(points, R[2], level)
            # Across: along the world's x and y. An upright cylinder cut is as wide as whole.
            across, whole = cut @ R[:2].T, points @ R[:2].T
            tol = 1e-9 * max(1.0, float(np.abs(whole).max()))
            if (across.max(axis=0) < whole.max(axis=0) - tol).any() or \
                    (across.min(axis=0) > whole.min(axis=0) + tol).any():
                part = cut
        parts.append(part)
    return bounding_box_corners(np.vstack(parts))


# A flat ring (`flat_ring_radius`): at most this tall lying at rest, its hole at least this far
# from its centre of mass all round (the thumb's tip goes in it), its band of material at most
# this wide, and no gap wider than this angle in it seen from the centre.
RING_MAX_HEIGHT_M = 0.04
RING_MIN_HOLE_M = 0.02
RING_MAX_BAND_M = 0.03
RING_MAX_GAP_RAD = math.pi / 3


def flat_ring_radius(R_WB, hull_points_B, p_BoBcm_B) -> float:
    """The radius (m) of a flat ring lying at rest, the body turned by R_WB: the middle of the
    band its collision geometries (`collision_hull_points`) cover seen from above, about its
    centre of mass, where the rim pinch takes it; 0 if it is not one. A ring has a hole at
    its centre of mass that no geometry's convex hull covers (a ring made of one mesh has
    none: Drake's point contact uses the mesh's convex hull), and its pieces go all round
    it (a banana's centre of mass lies off its pieces on one side)."""
    R = R_WB.matrix()
    pieces = [np.asarray(points) @ R.T for points in hull_points_B]
    if np.ptp(np.vstack(pieces)[:, 2]) > RING_MAX_HEIGHT_M:
        return 0.0
    centre = (R @ np.asarray(p_BoBcm_B, dtype=float))[:2]
    inner, outer = math.inf, 0.0
    covered = np.zeros(360, dtype=bool)  # the directions from the centre a piece lies in, by degree
    for points in pieces:
        xy = points[:, :2] - centre
        try:
            hull = ConvexHull(xy)
        except QhullError:  # flat seen from above: its points stand for it
            corners, edges = xy, []
        else:
            if (hull.equations[:, 2] <= 0).all():  # the centre, at the origin, inside it:
                return 0.0  # a disc, a plate, a mesh ring's hull
            corners = xy[hull.vertices]
            edges = zip(corners, np.roll(corners, -1, axis=0))
        inner = min(inner, min([_distance_to_segment(a, b) for a, b in edges] or
                               [np.hypot(*corners.T).min()]))
        outer = max(outer, np.hypot(*corners.T).max())
        # The centre lies outside the piece, so its directions span less than a half turn.
        mean = math.atan2(*corners.mean(axis=0)[::-1])
        turn = np.angle(np.exp(1j * (np.arctan2(corners[:, 1], corners[:, 0]) - mean)))
        first, last = np.degrees(mean + turn.min()), np.degrees(mean + turn.max())
        covered[np.arange(math.floor(first), math.ceil(last) + 1) % 360] = True
    if inner < RING_MIN_HOLE_M or outer - inner > RING_MAX_BAND_M or not covered.any():
        return 0.0
    # The widest gap, round the circle: the longest run of uncovered degrees, twice over.
    runs = np.diff(np.flatnonzero(np.concatenate([covered, covered])))
    if runs.max() - 1 > math.degrees(RING_MAX_GAP_RAD):
        return 0.0
    return float((inner + outer) / 2)


def _distance_to_segment(a, b) -> float:
    """How far the origin lies from the segment between 2-D points a and b."""
    ab = b - a
    t = np.clip(-(a @ ab) / (ab @ ab), 0.0, 1.0) if ab @ ab > 0 else 0.0
    return float(np.hypot(*(a + t * ab)))


def collision_box_corners(plant: MultibodyPlant, scene_graph: SceneGraph, body):
    """Corners (8 x 3, body frame) of a box, along the body's axes, that bounds the body's
    collision geometry.

    The approach uses it to find the object's top from its pose.
    """
    return bounding_box_corners(collision_obb_corners(plant, scene_graph, body))


def top_centre_W(X_WB: RigidTransform, corners_B) -> np.ndarray:
    """The centre of the top of a body's collision bounding box (`corners_B`) posed at X_WB:
    its horizontal centre, at its highest point."""
    corners_W = X_WB.multiply(np.asarray(corners_B).T).T
    return np.array([*corners_W[:, :2].mean(axis=0), corners_W[:, 2].max()])


def place_object(plant: MultibodyPlant, body, X_MB: RigidTransform, xy, yaw,
                 lift_m=0.0) -> None:
    """Sets the free body's default pose so that the model frame is at (x, y, lift) with yaw."""
    X_WM = RigidTransform(RotationMatrix.MakeZRotation(yaw), [xy[0], xy[1], lift_m])
    plant.SetDefaultFloatingBaseBodyPose(body, X_WM @ X_MB)


def max_surface_distance(plant: MultibodyPlant, scene_graph: SceneGraph, body, p_BQ) -> float:
    """The largest distance from the point Q (body frame) to the body's collision geometry.

    Exact for boxes, spheres, capsules and cylinders; for other shapes the corners of the
    geometry's bounding box (an upper bound).
    """
    inspector = scene_graph.model_inspector()
    p_BQ = np.asarray(p_BQ, dtype=float)
    farthest = 0.0
    for geometry_id in plant.GetCollisionGeometriesForBody(body):
        shape = inspector.GetShape(geometry_id)
        X_BG = inspector.GetPoseInFrame(geometry_id)
        p_GQ = X_BG.inverse().multiply(p_BQ)
        if isinstance(shape, Sphere):
            distance = np.linalg.norm(p_GQ) + shape.radius()
        elif isinstance(shape, Capsule):
            half = shape.length() / 2
            distance = max(np.linalg.norm(p_GQ - [0, 0, s]) for s in (-half, half)) + \
                shape.radius()
        elif isinstance(shape, Cylinder):
            half = shape.length() / 2
            radial = np.linalg.norm(p_GQ[:2])
            distance = max(np.hypot(p_GQ[2] - s, radial + shape.radius()) for s in (-half, half))
        elif isinstance(shape, Box):
            half = np.array([shape.width(), shape.depth(), shape.height()]) / 2
            distance = np.linalg.norm(np.abs(p_GQ) + half)
        else:
            corners = _obb_corners_G(inspector.GetObbInGeometryFrame(geometry_id))
            distance = np.linalg.norm(corners - p_GQ, axis=1).max()
        farthest = max(farthest, float(distance))
    return farthest
