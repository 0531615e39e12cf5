"""The hand and object models: structure, joints, masses, and the committed files."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from pydrake.geometry import Capsule
from pydrake.multibody.tree import RevoluteJoint

from grasp import hand, model_generator
from grasp.config import load_config
from grasp.diagram import make_grasp_diagram
from grasp.objects import MODELS_DIR


def test_committed_models_match_their_generator():
    for filename, make in model_generator.GENERATORS.items():
        assert (MODELS_DIR / filename).read_text() == make(), (
            f"models/{filename} is stale: run python -m grasp.model_generator")


def test_hand_has_five_digits_of_three_capsules(box_diagram):
    plant, inspector = box_diagram.plant, box_diagram.scene_graph.model_inspector()
    for digit in hand.DIGITS:
        for k in (1, 2, 3):
            body = plant.GetBodyByName(f"{digit}_{k}", box_diagram.hand_instance)
            geometries = plant.GetCollisionGeometriesForBody(body)
            assert len(geometries) == 1
            assert isinstance(inspector.GetShape(geometries[0]), Capsule)
    palm = plant.GetBodyByName("palm", box_diagram.hand_instance)
    size = inspector.GetShape(plant.GetCollisionGeometriesForBody(palm)[0]).size()
    np.testing.assert_allclose(size, [0.09, 0.09, 0.025])


def test_each_digit_base_is_a_universal_joint(box_diagram):
    """Abduction then flexion: two revolute axes that intersect and are orthogonal."""
    plant = box_diagram.plant
    context = plant.CreateDefaultContext()
    for digit in hand.DIGITS:
        abd = plant.GetJointByName(f"{digit}_abd")
        flex = plant.GetJointByName(f"{digit}_flex1")
        assert isinstance(abd, RevoluteJoint) and isinstance(flex, RevoluteJoint)
        assert abd.child_body() == flex.parent_body()  # the knuckle link between them
        digit_mass = sum(plant.GetBodyByName(f"{digit}_{k}").default_mass() for k in (1, 2, 3))
        assert abd.child_body().default_mass() < 0.1 * digit_mass
        X_WA = abd.frame_on_child().CalcPoseInWorld(context)
        X_WF = flex.frame_on_child().CalcPoseInWorld(context)
        axis_abd = X_WA.rotation().multiply(abd.revolute_axis())
        axis_flex = X_WF.rotation().multiply(flex.revolute_axis())
        assert np.linalg.norm(X_WA.translation() - X_WF.translation()) < 1e-9
        assert abs(np.dot(axis_abd, axis_flex)) < 1e-9


def test_hand_mass_and_joint_limits_are_human_like(box_diagram):
    plant = box_diagram.plant
    mass = sum(plant.GetBodyByName(name).default_mass() for name in hand.HAND_BODIES)
    assert 0.3 < mass < 0.5
    for digit in hand.FINGERS:
        lower, upper = (plant.GetJointByName(f"{digit}_flex1").position_lower_limits()[0],
                        plant.GetJointByName(f"{digit}_flex1").position_upper_limits()[0])
        assert -0.5 < lower < 0 and np.radians(80) < upper < np.radians(100)
    wrist = plant.GetJointByName("wrist_yaw")
    assert wrist.position_lower_limits()[0] <= -np.pi / 2
    assert wrist.position_upper_limits()[0] >= np.pi / 2
    assert plant.num_actuators() == 24


@pytest.mark.parametrize("name", ["box", "mug", "banana"])
def test_objects_rest_at_z_zero_with_realistic_mass(name):
    """Placed at z = 0 the object touches the table, without sinking into it."""
    from grasp.config import load_config
    from grasp.diagram import make_grasp_diagram
    from grasp.simulate import GraspProbe
    config = load_config()
    config.scene.object = name
    grasp = make_grasp_diagram(config)
    assert 0.05 <= grasp.object_body.default_mass() <= 0.3
    context = grasp.diagram.CreateDefaultContext()
    assert abs(GraspProbe(grasp).object_clearance(context)) < 2e-5


def test_mug_collision_geometry_is_not_its_convex_hull(config):
    """A point in the mug's opening, and one in the handle's hole, are outside its geometry."""
    from grasp.diagram import make_grasp_diagram
    config.scene.object = "mug"  # placed at the origin, unturned
    grasp = make_grasp_diagram(config)
    context = grasp.diagram.CreateDefaultContext()
    sg_context = grasp.scene_graph.GetMyContextFromRoot(context)
    query = grasp.scene_graph.get_query_output_port().Eval(sg_context)
    mug = model_generator.MUG
    inside_opening = [0.0, 0.0, 0.06]
    inside_handle_hole = [mug["outer_radius_m"] + 0.010, 0.0, 0.047]
    mug_geometries = set(grasp.plant.GetCollisionGeometriesForBody(grasp.object_body))
    for point in (inside_opening, inside_handle_hole):
        distances = [d.distance for d in query.ComputeSignedDistanceToPoint(point)
                     if d.id_G in mug_geometries]
        assert min(distances) > 0.004, point
    # ... while the wall itself is solid.
    on_wall = [mug["outer_radius_m"] - mug["wall_m"] / 2, 0.0, 0.05]
    assert min(d.distance for d in query.ComputeSignedDistanceToPoint(on_wall)
               if d.id_G in mug_geometries) < 0


def test_the_hand_span_that_objects_are_checked_against_is_the_models():
    from grasp.objects import HAND_SPAN_M, _obb_corners_G

    config = load_config()
    grasp = make_grasp_diagram(config)
    context = grasp.diagram.CreateDefaultContext()  # the open posture
    query = grasp.scene_graph.get_query_output_port().Eval(
        grasp.scene_graph.GetMyContextFromRoot(context))

    def points(*bodies):
        return np.vstack([query.GetPoseInWorld(g).multiply(
            _obb_corners_G(query.inspector().GetObbInGeometryFrame(g)).T).T
            for body in bodies
            for g in grasp.plant.GetCollisionGeometriesForBody(grasp.plant.GetBodyByName(body))])

    thumb, index = points("thumb_2", "thumb_3"), points("index_2", "index_3")
    span = np.linalg.norm(thumb[:, None, :] - index[None, :, :], axis=2).max()
    assert abs(span - HAND_SPAN_M) < 0.005, span


def test_an_installed_wheel_carries_the_models_and_runs_from_anywhere(tmp_path):
    """`pip install .` (not editable) puts models/ inside the package: the shipped objects and
    the test set load with no source tree beside it."""
    source = tmp_path / "source"
    root = Path(__file__).resolve().parent.parent
    skip = shutil.ignore_patterns("__pycache__", "*.egg-info", "build")
    source.mkdir()
    for part in ("pyproject.toml", "README.md"):
        shutil.copy(root / part, source / part)
    for part in ("grasp", "models"):
        shutil.copytree(root / part, source / part, ignore=skip)
    pip = [sys.executable, "-m", "pip", "-q"]
    subprocess.run(pip + ["wheel", "--no-deps", "--no-build-isolation", str(source), "-w",
                          str(tmp_path / "wheel")], check=True, capture_output=True)
    wheel = next((tmp_path / "wheel").glob("grasp-*.whl"))
    subprocess.run(pip + ["install", "--no-deps", "--target", str(tmp_path / "site"),
                          str(wheel)], check=True, capture_output=True)
    env = {**os.environ, "PYTHONPATH": str(tmp_path / "site")}
    where = subprocess.run([sys.executable, "-c", "import grasp.model_generator as m; "
                            "print(m.MODELS_DIR)"], cwd=tmp_path, env=env,
                           capture_output=True, text=True, check=True)
    assert Path(where.stdout.strip()) == tmp_path / "site" / "grasp" / "models"
    run = subprocess.run([sys.executable, "-m", "grasp", "simulate", "--object", "tall_can",
                          "--actions", "approach:0.05"], cwd=tmp_path, env=env,
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    assert "plant steps" in run.stdout
