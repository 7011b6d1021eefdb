"""The UR10 model against Universal Robots' DH table and published limits (docs/cell.md)."""

import math
import sys

import numpy as np
import pytest
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import JointActuatorIndex

import models

D = [0.1273, 0.0, 0.0, 0.163941, 0.1157, 0.0922]
A = [0.0, -0.612, -0.5723, 0.0, 0.0, 0.0]
ALPHA = [math.pi / 2, 0.0, 0.0, math.pi / 2, -math.pi / 2, 0.0]
JOINTS = ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint",
          "wrist_1_joint", "wrist_2_joint", "wrist_3_joint"]


def dh_transform(q):
    """Standard DH: prod_i Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i), a 4x4 matrix."""
    T = np.eye(4)
    for theta, d, a, alpha in zip(q, D, A, ALPHA):
        ct, st, ca, sa = math.cos(theta), math.sin(theta), math.cos(alpha), math.sin(alpha)
        T = T @ np.array([[ct, -st * ca, st * sa, a * ct],
                          [st, ct * ca, -ct * sa, a * st],
                          [0.0, sa, ca, d],
                          [0.0, 0.0, 0.0, 1.0]])
    return T


@pytest.fixture(scope="module")
def ur10():
    plant = MultibodyPlant(0.0)
    parser = Parser(plant)  # the model file alone, as any Drake user would load it
    (instance,) = parser.AddModels(str(models.MODELS_DIR / "ur10" / "ur10.urdf"))
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("base_link"))
    plant.Finalize()
    return plant


def test_forward_kinematics_is_the_dh_chain(ur10):
    context = ur10.CreateDefaultContext()
    base = ur10.GetFrameByName("base_link")
    tool0 = ur10.GetFrameByName("tool0")
    rng = np.random.default_rng(7)
    lower, upper = ur10.GetPositionLowerLimits(), ur10.GetPositionUpperLimits()
    for _ in range(300):
        q = rng.uniform(lower, upper)
        ur10.SetPositions(context, q)
        X = tool0.CalcPose(context, base)
        T = dh_transform(q)
        assert np.max(np.abs(X.translation() - T[:3, 3])) < 1e-9
        R_err = X.rotation().matrix().T @ T[:3, :3]
        # ||R - I||_F = 2 sqrt(2) sin(angle / 2): exact where acos loses digits.
        angle = 2 * math.asin(min(1.0, np.linalg.norm(R_err - np.eye(3)) / (2 * math.sqrt(2))))
        assert angle < 1e-9


def test_the_closed_form_ik_finds_every_configuration_of_a_pose(ur10):
    """workcell.closed_form_ik, against Drake's model: each of a pose's solutions puts
    the flange where the pose says (1e-9 m, 1e-9 rad), the configuration the pose came
    from is among them, and the one nearest a seed near it is that configuration (a
    milliradian away: near a singularity two branches can lie centiradians apart)."""
    from workcell.closed_form_ik import flange_solutions, nearest_solution

    context = ur10.CreateDefaultContext()
    base, tool0 = ur10.GetFrameByName("base_link"), ur10.GetFrameByName("tool0")
    lower, upper = ur10.GetPositionLowerLimits(), ur10.GetPositionUpperLimits()
    rng = np.random.default_rng(11)
    for _ in range(300):
        q = rng.uniform(lower, upper)
        ur10.SetPositions(context, q)
        T = tool0.CalcPose(context, base).GetAsMatrix4()
        solutions = flange_solutions(T)
        assert 1 <= len(solutions) <= 8
        for solution in solutions:
            ur10.SetPositions(context, solution)
            assert np.abs(tool0.CalcPose(context, base).GetAsMatrix4() - T).max() < 1e-9
        turns = np.remainder(solutions - q + math.pi, 2 * math.pi) - math.pi
        assert np.abs(turns).max(axis=1).min() < 1e-7
        nearest = nearest_solution(T, q + rng.uniform(-1e-3, 1e-3, 6), lower, upper)
        assert nearest is not None and np.abs(nearest - q).max() < 1e-7


def test_the_closed_form_ik_gives_nothing_out_of_reach():
    from workcell.closed_form_ik import flange_solutions

    T = np.eye(4)
    T[:3, 3] = [1.5, 0.2, 0.3]  # beyond the 1.3 m of the UR10's reach
    assert len(flange_solutions(T)) == 0


def test_zero_configuration_reach(ur10):
    """At q = 0 the arm lies stretched out: tool0 at x = a2 + a3, y = -(d4 + d6)."""
    context = ur10.CreateDefaultContext()
    p = ur10.GetFrameByName("tool0").CalcPose(context, ur10.GetFrameByName("base_link")).translation()
    np.testing.assert_allclose(p, [-1.1843, -0.256141, 0.0116], atol=1e-9)


def test_joint_limits(ur10):
    position = [2 * math.pi] * 6
    position[2] = math.pi
    velocity = [2.0944, 2.0944, math.pi, math.pi, math.pi, math.pi]
    effort = [330, 330, 150, 56, 56, 56]
    for i, name in enumerate(JOINTS):
        joint = ur10.GetJointByName(name)
        assert joint.position_lower_limits()[0] == pytest.approx(-position[i])
        assert joint.position_upper_limits()[0] == pytest.approx(position[i])
        assert joint.velocity_upper_limits()[0] == pytest.approx(velocity[i])
        assert 0 < joint.acceleration_upper_limits()[0] < 10, "documented conservative limit"
    efforts = [ur10.get_joint_actuator(JointActuatorIndex(i)).effort_limit() for i in range(6)]
    assert efforts == pytest.approx(effort)


def test_link_masses(ur10):
    masses = {"base_link": 4.0, "shoulder_link": 7.1, "upper_arm_link": 12.7,
              "forearm_link": 4.27, "wrist_1_link": 2.0, "wrist_2_link": 2.0,
              "wrist_3_link": 0.365}
    for link, mass in masses.items():
        assert ur10.GetBodyByName(link).default_mass() == pytest.approx(mass)


def test_collision_geometry_envelopes_links(ur10):
    """Every moving link has primitive collision shapes with the radii of docs/cell.md."""
    from pydrake.geometry import SceneGraph

    plant = MultibodyPlant(0.0)
    scene_graph = SceneGraph()
    plant.RegisterAsSourceForSceneGraph(scene_graph)
    Parser(plant).AddModels(str(models.MODELS_DIR / "ur10" / "ur10.urdf"))
    plant.Finalize()
    inspector = scene_graph.model_inspector()
    radii = {"shoulder_link": 0.075, "upper_arm_link": 0.075, "forearm_link": 0.06,
             "wrist_1_link": 0.05, "wrist_2_link": 0.05, "wrist_3_link": 0.045}
    for link, radius in radii.items():
        ids = plant.GetCollisionGeometriesForBody(plant.GetBodyByName(link))
        assert ids, f"{link} has no collision geometry"
        shapes = [inspector.GetShape(i) for i in ids]
        assert all(type(s).__name__ in ("Capsule", "Cylinder", "Sphere") for s in shapes)
        assert max(s.radius() for s in shapes) == pytest.approx(radius)


def test_committed_urdf_is_what_the_generator_writes():
    sys.path.insert(0, str(models.MODELS_DIR))
    try:
        import generate_ur10
    finally:
        sys.path.pop(0)
    assert generate_ur10.ur10_urdf() == (models.MODELS_DIR / "ur10" / "ur10.urdf").read_text()
