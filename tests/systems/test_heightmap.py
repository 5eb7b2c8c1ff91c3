"""HeightmapSystem in a real diagram: plant, scene graph, VTK renderer and RgbdSensor, no mocks."""

import math
from types import SimpleNamespace

import numpy as np
import pytest
from pydrake.geometry import (
    Box,
    ClippingRange,
    ColorRenderCamera,
    DepthRange,
    DepthRenderCamera,
    MakeRenderEngineVtk,
    RenderCameraCore,
    RenderEngineVtkParams,
)
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.multibody.tree import SpatialInertia
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.sensors import ImageDepth32F, ImageRgba8U, RgbdSensor

from drake_manip.camera import Intrinsics, Workspace
from drake_manip.systems.heightmap import HeightmapSystem

INTRINSICS = Intrinsics(640, 480, 618.6, 618.6, 319.5, 239.5)
WORKSPACE = Workspace(x_min=0.276, y_min=-0.224)
CUBE = 0.05
X_WCube = RigidTransform(RollPitchYaw(0.0, 0.0, math.radians(20.0)), [0.45, 0.03, CUBE / 2])
# Camera 0.7 m above the workspace centre, looking down, tilted 10° about its x axis.
X_WCamera = RigidTransform(RollPitchYaw(math.pi + math.radians(10.0), 0.0, 0.0), [0.5, -0.12, 0.7])


@pytest.fixture(scope="module")
def station():
    """Table, free cube, RgbdSensor and HeightmapSystem in one diagram; a context with the cube at X_WCube."""
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=0.001)
    scene_graph.AddRenderer("vtk", MakeRenderEngineVtk(RenderEngineVtkParams()))
    # Table: its top face is the plane z = 0.
    plant.RegisterVisualGeometry(plant.world_body(), RigidTransform([0.5, 0.0, -0.05]), Box(1.5, 1.5, 0.1),
                                 "table", [0.6, 0.6, 0.6, 1.0])
    cube = plant.AddRigidBody("cube", SpatialInertia.SolidCubeWithDensity(500.0, CUBE))
    plant.RegisterVisualGeometry(cube, RigidTransform(), Box(CUBE, CUBE, CUBE), "cube", [0.9, 0.1, 0.1, 1.0])
    plant.Finalize()

    core = RenderCameraCore("vtk", INTRINSICS.to_drake(), ClippingRange(0.05, 3.0), RigidTransform())
    sensor = builder.AddSystem(RgbdSensor(scene_graph.world_frame_id(), X_WCamera, ColorRenderCamera(core),
                                          DepthRenderCamera(core, DepthRange(0.1, 2.0))))
    builder.Connect(scene_graph.get_query_output_port(), sensor.query_object_input_port())
    heightmaps = builder.AddSystem(HeightmapSystem(INTRINSICS, WORKSPACE))
    builder.Connect(sensor.color_image_output_port(), heightmaps.GetInputPort("color_image"))
    builder.Connect(sensor.depth_image_32F_output_port(), heightmaps.GetInputPort("depth_image"))
    # The sensor's camera frame is its body frame (X_BC = I above), so X_WB is X_WC.
    builder.Connect(sensor.body_pose_in_world_output_port(), heightmaps.GetInputPort("X_WC"))
    diagram = builder.Build()

    context = diagram.CreateDefaultContext()
    plant.SetFreeBodyPose(plant.GetMyMutableContextFromRoot(context), cube, X_WCube)
    return SimpleNamespace(diagram=diagram, plant=plant, cube=cube, heightmaps=heightmaps,
                           context=heightmaps.GetMyContextFromRoot(context))


def cube_signed_distance() -> np.ndarray:
    """Per cell: signed distance (m, < 0 inside) from the cell centre to the cube's footprint outline."""
    rows, cols = WORKSPACE.shape
    p_WCell = WORKSPACE.pixel_to_world(*np.mgrid[:rows, :cols]).reshape(-1, 3)
    p_CubeCell = X_WCube.inverse().multiply(p_WCell.T).T.reshape(rows, cols, 3)
    q = np.abs(p_CubeCell[..., :2]) - CUBE / 2
    return np.linalg.norm(np.maximum(q, 0), axis=-1) + np.minimum(q.max(axis=-1), 0)


def test_rendered_cube_has_its_footprint_and_height(station):
    color_hm = station.heightmaps.GetOutputPort("color_heightmap").Eval(station.context)
    depth_hm = station.heightmaps.GetOutputPort("depth_heightmap").Eval(station.context)
    assert color_hm.shape == (224, 224, 3) and color_hm.dtype == np.uint8
    assert depth_hm.shape == (224, 224) and depth_hm.dtype == np.float32
    distance = cube_signed_distance()
    inside, outside = distance < -WORKSPACE.resolution, distance > WORKSPACE.resolution
    assert inside.sum() == pytest.approx((CUBE - 0.004) ** 2 / WORKSPACE.resolution**2, rel=0.05)
    np.testing.assert_allclose(depth_hm[inside], CUBE, atol=0.002)
    assert (distance[depth_hm > 0.01] < WORKSPACE.resolution).all()
    # The table is 0 everywhere else, and the colours are the cube's red and the table's grey.
    np.testing.assert_allclose(depth_hm[outside], 0.0, atol=0.002)
    red = color_hm[inside].astype(int)
    assert (red[:, 0] > 2 * red[:, 1]).all() and (red[:, 0] > 2 * red[:, 2]).all()
    seen_table = outside & (color_hm.sum(axis=-1) > 0)
    assert seen_table.sum() > 0.9 * outside.sum()
    # A few table cells just behind the cube's silhouette take anti-aliased colour from its edge.
    grey = np.ptp(color_hm[seen_table].astype(int), axis=-1) < 20
    assert grey.mean() > 0.99


def test_maps_are_cached_read_only_and_follow_the_scene(station):
    port = station.heightmaps.GetOutputPort("depth_heightmap")
    first = port.Eval(station.context)
    assert port.Eval(station.context) is first  # cached: not rebuilt while the inputs are unchanged
    assert not first.flags.writeable
    with pytest.raises(ValueError):
        first[0, 0] = 1.0
    # The default pose leaves the cube at the world origin, outside the workspace: the map is empty.
    context = station.diagram.CreateDefaultContext()
    empty = port.Eval(station.heightmaps.GetMyContextFromRoot(context))
    assert empty.max() < 0.002
    station.plant.SetFreeBodyPose(station.plant.GetMyMutableContextFromRoot(context), station.cube, X_WCube)
    np.testing.assert_allclose(port.Eval(station.heightmaps.GetMyContextFromRoot(context)), first, atol=1e-6)


def test_images_of_the_wrong_size_raise():
    system = HeightmapSystem(Intrinsics(320, 240, 309.3, 309.3, 159.5, 119.5), WORKSPACE)
    context = system.CreateDefaultContext()
    system.GetInputPort("color_image").FixValue(context, ImageRgba8U(640, 480))
    system.GetInputPort("depth_image").FixValue(context, ImageDepth32F(640, 480))
    system.GetInputPort("X_WC").FixValue(context, X_WCamera)
    with pytest.raises(ValueError, match="color_image must be 320x240 .* got 640x480"):
        system.GetOutputPort("color_heightmap").Eval(context)
