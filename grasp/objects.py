"""Target objects: shipped ones by name, or any SDF file with exactly one free body.

Convention (shipped models follow it; a user's model should): the model frame sits at the
object's lowest point with z up, so an object placed at z = 0 rests on the table.
"""

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pydrake.geometry import Box, Capsule, Cylinder, SceneGraph, Sphere
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant

MODELS_DIR = Path(__file__).resolve().parent.parent / "models"
PACKAGE_NAME = "grasp_models"
SHIPPED_OBJECTS = ("box", "mug", "banana")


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

    def add_to(self, parser: Parser):
        add_package(parser)
        if self.url:
            return parser.AddModels(url=self.url)
        return parser.AddModels(file_name=self.path)


def resolve_object(name_or_path: str) -> ObjectSource:
    """A shipped object's name, or a path to an SDF file; checks that it can be used."""
    if name_or_path in SHIPPED_OBJECTS:
        return ObjectSource(name=name_or_path, url=package_url(f"{name_or_path}.sdf"))
    if not name_or_path.strip():
        raise ObjectModelError(f"an empty object name; expected one of "
                               f"{', '.join(SHIPPED_OBJECTS)} or a path to an SDF file")
    path = Path(name_or_path)
    if path.suffix.lower() != ".sdf" and not path.exists():
        raise ObjectModelError(f"unknown object {name_or_path!r}: expected one of "
                               f"{', '.join(SHIPPED_OBJECTS)} or a path to an SDF file")
    if path.is_dir():
        raise ObjectModelError(f"{path}: is a folder; expected an SDF file")
    if not path.is_file():
        raise ObjectModelError(f"{path}: no such SDF file")
    source = ObjectSource(name=path.stem, path=str(path.resolve()))
    check_object(source)
    return source


def _parse_error_line(error: Exception) -> str:
    lines = [ln.strip() for ln in str(error).splitlines() if ln.strip()]
    return lines[0] if lines else type(error).__name__


def check_object(source: ObjectSource) -> None:
    """Parses the model alone and checks that it has exactly one free body."""
    plant = MultibodyPlant(0.001)
    parser = Parser(plant)
    try:
        instances = source.add_to(parser)
    except Exception as e:  # the parser raises RuntimeError or SyntaxError-like messages
        raise ObjectModelError(f"{source.path or source.url}: cannot parse: "
                               f"{_parse_error_line(e)}") from None
    the_free_body(plant, instances, source)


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


def collision_box_corners(plant: MultibodyPlant, scene_graph: SceneGraph, body):
    """Corners (8 x 3, body frame) of a box that bounds the body's collision geometry.

    The approach uses it to find the object's top from its pose.
    """
    inspector = scene_graph.model_inspector()
    points = []
    for geometry_id in plant.GetCollisionGeometriesForBody(body):
        obb = inspector.GetObbInGeometryFrame(geometry_id)
        if obb is None:
            continue
        X_BG = inspector.GetPoseInFrame(geometry_id)
        points.extend(X_BG.multiply(_obb_corners_G(obb).T).T)
    if not points:
        raise ObjectModelError(f"object body {body.name()!r} has no collision geometry")
    points = np.array(points)
    lo, hi = points.min(axis=0), points.max(axis=0)
    return np.where(_SIGNS > 0, hi, lo)


def place_object(plant: MultibodyPlant, body, X_MB: RigidTransform, xy, yaw) -> None:
    """Sets the free body's default pose so that the model frame is at (x, y, 0) with yaw."""
    X_WM = RigidTransform(RotationMatrix.MakeZRotation(yaw), [xy[0], xy[1], 0.0])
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
