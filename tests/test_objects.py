"""Tests of drake_manip.objects with real Drake plants: parsing, mass properties, the adversarial
generator, settling drops on a table, and the drop box."""

import hashlib
import re
import time
from pathlib import Path
from urllib.parse import urlparse

import numpy as np
import pytest
import trimesh

from pydrake.geometry import AddContactMaterial, AddRigidHydroelasticProperties, Box, ProximityProperties
from pydrake.math import RigidTransform
from pydrake.multibody.plant import AddMultibodyPlant, CoulombFriction, MultibodyPlantConfig
from pydrake.multibody.tree import SpatialInertia
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from drake_manip.robots import offline_parser
from drake_manip.objects import (
    DENSITY_KG_M3, OBJECT_SETS, TOY_BLOCK_KINDS, add_objects, drop_box_sdf, hold_drop_box, perturbation_rng, perturbed,
    PARK_SPACING, make_objects, object_body, p_WPark0, remove_drop_box, sample_drop_poses, settle, toy_block,
)


@pytest.fixture(autouse=True, scope="module")
def mesh_cache(tmp_path_factory):
    """Keep generated meshes in a temporary cache, not the user's."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("DRAKE_MANIP_CACHE", str(tmp_path_factory.mktemp("cache")))
        yield


def _mesh_paths(sdf: str) -> list[Path]:
    """The mesh files an SDFormat model refers to."""
    return [Path(urlparse(uri).path) for uri in re.findall(r"<uri>(.*?)</uri>", sdf)]


def _load_mesh(path: Path) -> trimesh.Trimesh:
    """An OBJ as one closed mesh (its flat-shading normals otherwise split the vertices)."""
    mesh = trimesh.load(path, force="mesh")
    mesh.merge_vertices(merge_norm=True)
    return mesh


def _table_plant(time_step=0.002):
    """A SAP plant with a welded 1 m table box whose top is at z = 0 (rigid hydroelastic)."""
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlant(
        MultibodyPlantConfig(time_step=time_step, discrete_contact_approximation="sap"), builder)
    table = plant.AddRigidBody("table", SpatialInertia.SolidBoxWithDensity(1.0, 1.0, 1.0, 0.1))
    plant.WeldFrames(plant.world_frame(), table.body_frame(), RigidTransform([0, 0, -0.05]))
    properties = ProximityProperties()
    AddContactMaterial(friction=CoulombFriction(0.9, 0.8), properties=properties)
    properties.AddProperty("material", "relaxation_time", 0.1)
    AddRigidHydroelasticProperties(properties)
    plant.RegisterCollisionGeometry(table, RigidTransform(), Box(1.0, 1.0, 0.1), "table", properties)
    return builder, plant


def test_every_set_parses_with_valid_mass_properties():
    for object_set in OBJECT_SETS:
        specs = make_objects(object_set, 9, np.random.default_rng(1))
        assert len(specs) == 9
        assert len({s.name for s in specs}) == 9
        _, plant = _table_plant()
        instances = add_objects(plant, specs)
        plant.Finalize()
        for spec, instance in zip(specs, instances):
            body = object_body(plant, instance)
            assert plant.GetModelInstanceName(instance) == spec.name
            assert spec.mass > 0 and spec.half_height > 0 and spec.radius > 0
            M = body.default_spatial_inertia()
            assert M.get_mass() == pytest.approx(spec.mass, rel=1e-6)
            assert M.IsPhysicallyValid()
            assert M.Shift(M.get_com()).CalcRotationalInertia().CouldBePhysicallyValid()
            assert len(plant.GetCollisionGeometriesForBody(body)) >= 1
        assert plant.num_positions() == 7 * len(specs)


def test_toy_blocks_cover_all_kinds_with_convex_pieces():
    specs = make_objects("toy_blocks", 8, np.random.default_rng(2))
    assert sorted(s.kind for s in specs) == sorted(TOY_BLOCK_KINDS)
    for spec in specs:
        meshes = spec.sdf.count("<drake:declare_convex/>")
        assert meshes == len(re.findall(r"<collision.*?<mesh>", spec.sdf))
        for path in set(_mesh_paths(spec.sdf)):
            mesh = _load_mesh(path)
            assert mesh.is_watertight and mesh.is_convex
    by_kind = {s.kind: s for s in specs}
    assert by_kind["arch"].sdf.count("<collision") > 1
    # Exact inertia of the 10 x 5 x 2.5 cm slab at the toy-block density.
    slab = by_kind["flat_slab"]
    m = DENSITY_KG_M3["toy_blocks"] * 0.10 * 0.05 * 0.025
    assert slab.mass == pytest.approx(m)
    ixx = re.search(r"<ixx>(.*?)</ixx>", slab.sdf).group(1)
    assert float(ixx) == pytest.approx(m / 12 * (0.05**2 + 0.025**2), rel=1e-6)
    assert slab.half_height == pytest.approx(0.0125 + 0.001)


def test_household_sizes_fit_the_gripper():
    for spec in make_objects("household", 30, np.random.default_rng(3)):
        assert spec.kind in ("box", "cylinder", "sphere")
        smallest_width = 2 * min(spec.half_height, spec.radius) - 0.002
        assert 0.0199 <= smallest_width <= 0.0801


def test_invalid_arguments_raise():
    with pytest.raises(ValueError, match="toy_blocks, cubes, household, adversarial"):
        make_objects("marbles", 3, np.random.default_rng(0))
    with pytest.raises(ValueError, match="positive"):
        make_objects("cubes", 0, np.random.default_rng(0))
    with pytest.raises(ValueError, match="arch"):
        toy_block("bridge", "bridge_0")


def _mesh_digest(specs) -> str:
    digest = hashlib.sha256()
    for spec in specs:
        for path in _mesh_paths(spec.sdf):
            digest.update(path.read_bytes())
    return digest.hexdigest()


def test_adversarial_is_deterministic_per_seed():
    a = make_objects("adversarial", 3, np.random.default_rng(7), difficulty=0.7)
    b = make_objects("adversarial", 3, np.random.default_rng(7), difficulty=0.7)
    c = make_objects("adversarial", 3, np.random.default_rng(8), difficulty=0.7)
    assert [s.sdf for s in a] == [s.sdf for s in b]
    assert _mesh_digest(a) == _mesh_digest(b)
    assert _mesh_digest(a) != _mesh_digest(c)


def test_adversarial_difficulty_adds_pieces_and_lowers_convexity():
    def stats(difficulty):
        specs = make_objects("adversarial", 8, np.random.default_rng(4), difficulty=difficulty)
        pieces, ratios, sizes = [], [], []
        for spec in specs:
            p_BV = np.vstack([_load_mesh(p).vertices for p in set(_mesh_paths(spec.sdf))])
            volume = spec.mass / DENSITY_KG_M3["adversarial"]
            ratios.append(volume / trimesh.convex.convex_hull(p_BV).volume)
            pieces.append(spec.sdf.count("<collision"))
            sizes.append(np.ptp(p_BV, axis=0).max())
        assert 0.04 <= min(sizes) and max(sizes) <= 0.10
        return np.mean(pieces), np.mean(ratios)

    (n0, r0), (n5, r5), (n1, r1) = stats(0.0), stats(0.5), stats(1.0)
    assert n0 == 1 and r0 == pytest.approx(1.0, abs=0.03)
    assert n0 < n5 < n1
    assert r0 > r5 > r1


def test_drop_poses_do_not_overlap():
    specs = make_objects("toy_blocks", 12, np.random.default_rng(5))
    for layers, tilt in [(True, False), (True, True), (False, False)]:
        lo, hi = ((-0.15, -0.15), (0.15, 0.15)) if layers else ((-0.5, -0.5), (0.5, 0.5))
        poses = sample_drop_poses(specs, lo, hi, 0.0, np.random.default_rng(6),
                                  layers=layers, random_tilt=tilt)
        boxes = []  # (p_WO, footprint radius, half height)
        for spec, X_WO in zip(specs, poses):
            r = np.hypot(spec.half_height, spec.radius) if tilt else spec.radius
            h = np.hypot(spec.half_height, spec.radius) if tilt else spec.half_height
            p = X_WO.translation()
            assert p[2] - h >= 0.0
            assert np.all(p[:2] - r >= np.array(lo) - 1e-9) and np.all(p[:2] + r <= np.array(hi) + 1e-9)
            boxes.append((p, r, h))
        for i, (p, r, h) in enumerate(boxes):
            for q, s, g in boxes[:i]:
                apart_xy = np.linalg.norm(p[:2] - q[:2]) >= r + s
                apart_z = abs(p[2] - q[2]) >= h + g
                assert apart_xy or apart_z
        if tilt:  # twelve tilted blocks do not all fit on a 30 cm square: some are layered
            assert max(p[2] - h for p, _, h in boxes) > 0.05
    with pytest.raises(ValueError, match="layers"):
        sample_drop_poses(specs, (0, 0), (0.1, 0.1), 0.0, np.random.default_rng(0), layers=False)


def _simulate_drop(specs, seed, region, *, random_tilt=False, drop_box=None):
    """A table plant with `specs` at sampled drop poses over `region` (and an optional drop box)."""
    builder, plant = _table_plant()
    instances = add_objects(plant, specs)
    box = offline_parser(plant).AddModelsFromString(drop_box, "sdf")[0] if drop_box else None
    plant.Finalize()
    simulator = Simulator(builder.Build())
    plant_context = plant.GetMyMutableContextFromRoot(simulator.get_mutable_context())
    poses = sample_drop_poses(specs, *region, 0.0, np.random.default_rng(seed), random_tilt=random_tilt)
    for instance, X_WO in zip(instances, poses):
        plant.SetFreeBodyPose(plant_context, object_body(plant, instance), X_WO)
    if box is not None:
        hold_drop_box(plant, plant_context, box)
    simulator.Initialize()
    return simulator, plant, plant_context, instances, box


def _positions(plant, plant_context, instances):
    """p_WO of every object, one row each."""
    return np.array([plant.EvalBodyPoseInWorld(plant_context, object_body(plant, instance)).translation()
                     for instance in instances])


@pytest.mark.parametrize("object_set", OBJECT_SETS)
def test_ten_objects_settle_on_the_table(object_set):
    specs = make_objects(object_set, 10, np.random.default_rng(11))
    region = (-0.15, -0.15), (0.15, 0.15)
    simulator, plant, plant_context, instances, _ = _simulate_drop(specs, 12, region, random_tilt=True)
    start = time.perf_counter()
    t = settle(simulator, plant, instances, max_time=4.0)
    wall = time.perf_counter() - start
    print(f"settle {object_set}: {t:.2f} s sim in {wall:.2f} s wall")
    assert t < 4.0
    p_WO = _positions(plant, plant_context, instances)
    assert np.all(np.isfinite(p_WO))
    assert np.all(p_WO[:, 2] > 0.0)
    assert np.all(np.abs(p_WO[:, :2]) < 0.5)


def test_an_object_off_the_table_is_parked_one_through_it_fails():
    """Rolling off the 1 m table is part of play (the object is parked and locked); sinking below
    the top inside its footprint is a physics failure."""
    specs = make_objects("cubes", 2, np.random.default_rng(3))
    builder, plant = _table_plant()
    instances = add_objects(plant, specs)
    plant.Finalize()
    simulator = Simulator(builder.Build())
    plant_context = plant.GetMyMutableContextFromRoot(simulator.get_mutable_context())
    plant.SetFreeBodyPose(plant_context, object_body(plant, instances[0]), RigidTransform([0.0, 0.0, 0.03]))
    plant.SetFreeBodyPose(plant_context, object_body(plant, instances[1]), RigidTransform([0.7, 0.0, 0.03]))
    simulator.Initialize()
    table_xy = (np.array([-0.5, -0.5]), np.array([0.5, 0.5]))
    settle(simulator, plant, instances, max_time=2.0, table_xy=table_xy)
    fallen = object_body(plant, instances[1])
    assert fallen.is_locked(plant_context)
    assert plant.EvalBodyPoseInWorld(plant_context, fallen).translation() == pytest.approx(p_WPark0 + [0, PARK_SPACING, 0])
    resting = plant.EvalBodyPoseInWorld(plant_context, object_body(plant, instances[0])).translation()
    assert not object_body(plant, instances[0]).is_locked(plant_context) and resting[2] == pytest.approx(0.025, abs=2e-3)
    plant.SetFreeBodyPose(plant_context, object_body(plant, instances[0]), RigidTransform([0.0, 0.0, -0.3]))
    with pytest.raises(RuntimeError, match="fell below"):
        settle(simulator, plant, instances, max_time=0.2, table_xy=table_xy)


def test_drop_box_holds_cubes_until_removed():
    inner = 0.16  # walls taller than the spawn stack, so no falling cube is knocked over them
    box_sdf = drop_box_sdf((inner, inner), 0.5, p_WB=(0.0, 0.0, 0.001))
    specs = make_objects("cubes", 10, np.random.default_rng(13))
    region = (-0.075, -0.075), (0.075, 0.075)
    simulator, plant, plant_context, instances, box = _simulate_drop(specs, 14, region, drop_box=box_sdf)
    box_body = plant.GetBodyByName("box", box)
    settle(simulator, plant, instances, max_time=4.0)
    assert plant.EvalBodyPoseInWorld(plant_context, box_body).translation()[2] == pytest.approx(0.001)
    p_WO = _positions(plant, plant_context, instances)
    assert np.all(np.abs(p_WO[:, :2]) < inner / 2)
    assert np.any(p_WO[:, 2] > 0.05)  # ten 5 cm cubes cannot all lie on a 16 cm square floor
    remove_drop_box(plant, plant_context, box)
    t = settle(simulator, plant, instances, max_time=3.0)
    assert t < 3.0
    assert plant.EvalBodyPoseInWorld(plant_context, box_body).translation()[2] == pytest.approx(2.001)
    p_WO = _positions(plant, plant_context, instances)
    assert np.all(p_WO[:, 2] > 0.0) and np.all(np.abs(p_WO[:, :2]) < 0.5)


def test_perturbed_moves_each_pose_by_at_most_its_size_reproducibly():
    from pydrake.math import RollPitchYaw

    poses = [RigidTransform(RollPitchYaw(0.1 * i, 0.2, -0.3 * i), [0.1 * i, -0.2, 0.05]) for i in range(5)]
    moved = perturbed(poses, 1e-6, perturbation_rng(3))
    again = perturbed(poses, 1e-6, perturbation_rng(3))
    other = perturbed(poses, 1e-6, perturbation_rng(4))
    for X, Y, Z, W in zip(poses, moved, again, other):
        dp = Y.translation() - X.translation()
        assert 0 < np.max(np.abs(dp)) <= 1e-6
        assert X.rotation().inverse().multiply(Y.rotation()).ToAngleAxis().angle() <= np.sqrt(3) * 1e-6
        np.testing.assert_array_equal(Y.GetAsMatrix4(), Z.GetAsMatrix4())
        assert not np.array_equal(Y.translation(), W.translation())
