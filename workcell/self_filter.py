"""The robot's own pixels in a depth image it did not render: a real camera's, or a bag's.

The simulator knows which pixels are the robot's from its label image
(:func:`workcell.camera.capture`). For a picture from elsewhere, :func:`robot_mask`
renders the cell alone (torso, table, arms and grippers from the scenario's models, no
parts or obstacles) at the arms' joints, seen by the picture's camera (its
intrinsics and pose), and takes the robot's labels there, as the simulator's label
image gives them. Unlike the simulator's, it cannot know what stands between the camera
and the robot: such a thing is masked with the robot. (A depth test against the
rendered robot would keep it, but also keeps the flying pixels at the robot's own
edges, which the simulator's mask removes.)
"""

from __future__ import annotations

from typing import cast

import numpy as np
from pydrake.geometry import (
    ClippingRange,
    ColorRenderCamera,
    DepthRange,
    DepthRenderCamera,
    MakeRenderEngineVtk,
    RenderCameraCore,
    RenderEngineVtkParams,
)
from pydrake.math import RigidTransform
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.sensors import CameraInfo, ImageLabel16I, RgbdSensor

from workcell.camera import RENDERER_NAME, CameraModel
from workcell.cell import add_cell
from workcell.scenario import ModelFiles

__all__ = ["robot_mask"]
_CLIPPING = (0.05, 10.0)  # m, as the station's cameras


def robot_mask(models: ModelFiles, joints: dict, camera: CameraModel, shape: tuple) -> np.ndarray:
    """The robot's pixels, array shape (h, w) of bool, in a depth image of ``camera``.

    Parameters
    ----------
    models : workcell.scenario.ModelFiles
        The cell's models (a scenario's): its directives and the arms' gripper.
    joints : dict of arm -> array, shape (6,)
        Each arm's joint positions (rad) when the picture was taken.
    camera : CameraModel
        The depth camera's intrinsics and pose in the cell.
    shape : tuple
        The depth image's (h, w).
    """
    height, width = shape
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlant(MultibodyPlantConfig(time_step=0.0), builder)
    cell = add_cell(plant, models.directives, gripper_model=models.gripper_model)
    plant.Finalize()
    scene_graph.AddRenderer(RENDERER_NAME, MakeRenderEngineVtk(RenderEngineVtkParams()))
    info = CameraInfo(width=width, height=height, focal_x=camera.fx, focal_y=camera.fy, center_x=camera.cx,
                      center_y=camera.cy)
    core = RenderCameraCore(RENDERER_NAME, info, ClippingRange(*_CLIPPING), RigidTransform())
    X_WC = RigidTransform(np.asarray(camera.X_WC, dtype=float))  # type: ignore[arg-type]  # pydrake's stub: ndarray[float64[m, 1]] fits no array
    sensor = RgbdSensor(scene_graph.world_frame_id(), X_WC, ColorRenderCamera(core, show_window=False),
                        DepthRenderCamera(core, DepthRange(*_CLIPPING)))
    builder.AddSystem(sensor)
    builder.Connect(scene_graph.get_query_output_port(), sensor.query_object_input_port())
    builder.ExportOutput(sensor.label_image_output_port(), "label_image")
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    for arm, (arm_instance, _) in cell.arms.items():
        plant.SetPositions(plant_context, arm_instance, np.asarray(joints[arm], dtype=float))
    robot = [int(i) for instances in cell.arms.values() for instance in instances
             for i in plant.GetBodyIndices(instance)]
    robot.append(int(plant.GetFrameByName("camera_optical").body().index()))  # the head the camera is on
    image = cast(ImageLabel16I, diagram.GetOutputPort("label_image").Eval(context))
    labels = np.array(image.data)[:, :, 0]
    return np.isin(labels, robot)
