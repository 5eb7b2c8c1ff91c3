"""The "pybullet_objects" object set: real-object meshes of pybullet's `pybullet_data` (zlib
licence), read from the installed package rather than shipped, each laid as it rests, scaled to a
real-world size, made watertight and written to the project cache; `mesh_objects` then builds
them like any folder of the user's meshes.

The mug, duck, brick and domino files are not watertight, and the teddy is a pile of overlapping
convex hulls, so each mesh is voxelized (VOXELS_ACROSS cells across its largest extent), its
enclosed voids filled and its surface remeshed by marching cubes: one closed solid, gaps under a
voxel closed, open concavities (the mug's inside, the brick's hollow underside) kept.
"""

from __future__ import annotations

import dataclasses as dc
import hashlib
import importlib.metadata
import json
import os
from pathlib import Path

import numpy as np
import trimesh

from drake_manip.cache import cache_dir
from drake_manip.mesh_errors import MeshObjectError

SET_NAME = "pybullet_objects"
EXTRA = "pybullet"        # pip install 'drake-manip[pybullet]'
VOXELS_ACROSS = 40        # voxel grid of the watertight remesh, cells across the largest extent


@dc.dataclass(frozen=True)
class Source:
    """One object: its file under `pybullet_data`, the factor to metres, the roll-pitch-yaw (rad,
    applied before the scale) that stands it as it rests, z up, and what it is, at its size as
    built (the remesh adds up to a voxel, 1-3 mm, to each extent of the scaled file)."""

    file: str
    scale: float
    rpy: tuple[float, float, float]
    real_size: str


_UPRIGHT = (np.pi / 2, 0.0, 0.0)  # the file's y axis up
OBJECTS = {
    "mug": Source("objects/mug.obj", 1.0, (0.0, 0.0, 0.0),
                  "a coffee mug, 8.2 cm across, 12.5 cm with the handle, 10.3 cm tall"),
    "duck": Source("duck.obj", 0.05, _UPRIGHT, "a rubber duck, 8.5 cm long, 8.1 cm tall"),
    "teddy": Source("teddy2_VHACD_CHs.obj", 0.1, (0.0, 0.0, 0.0), "a teddy bear 9.5 cm long, lying on its back"),
    "bunny": Source("bunny.obj", 0.05, (0.0, 0.0, 0.0), "the Stanford bunny as a 10.1 cm tall figurine"),
    "brick": Source("lego/lego.obj", 0.1, _UPRIGHT,
                    "a 2x2 toy brick of Duplo size, 3.3 cm square, 2.4 cm tall with its studs"),
    "domino": Source("domino/domino.obj", 1.0, _UPRIGHT, "a domino, 5.2 x 2.7 x 0.9 cm, lying flat"),
}


def data_dir() -> Path:
    """The installed `pybullet_data` folder; MeshObjectError naming the extra when it is missing."""
    try:
        import pybullet_data
    except ImportError:
        raise MeshObjectError(f"the {SET_NAME} object set reads its meshes from the pybullet package, which is "
                              f"not installed: pip install 'drake-manip[{EXTRA}]'") from None
    return Path(pybullet_data.getDataPath())


def watertight(mesh: trimesh.Trimesh, voxels: int = VOXELS_ACROSS) -> trimesh.Trimesh:
    """The closed surface of the mesh's filled voxelization, `voxels` cells across its largest extent."""
    grid = mesh.voxelized(mesh.extents.max() / voxels).fill()
    solid = grid.marching_cubes
    solid.apply_transform(grid.transform)
    return solid


def object_mesh(source: Source, root: Path) -> trimesh.Trimesh:
    """The watertight mesh of one source, in metres, resting z up; MeshObjectError naming a missing file."""
    path = root / source.file
    if not path.is_file():
        raise MeshObjectError(f"{path}: not in the installed pybullet_data (pybullet {_pybullet_version()}); "
                              f"{SET_NAME} is made from the version that pip install 'drake-manip[{EXTRA}]' pins")
    mesh = trimesh.load(path, force="mesh")
    mesh.apply_transform(trimesh.transformations.euler_matrix(*source.rpy))
    mesh.apply_scale(source.scale)
    return watertight(mesh)


def _pybullet_version() -> str:
    """The installed pybullet's version: its files may change between versions."""
    return importlib.metadata.version("pybullet")


def folder() -> Path:
    """The cache folder holding one OBJ per entry of OBJECTS, written on first use (atomically, so
    processes can share it) and named by the table, the voxel grid and pybullet's version."""
    root = data_dir()
    key = json.dumps([_pybullet_version(), VOXELS_ACROSS, {k: dc.asdict(v) for k, v in OBJECTS.items()}])
    out = cache_dir(SET_NAME) / hashlib.sha256(key.encode()).hexdigest()[:16]
    for name, source in OBJECTS.items():
        path = out / f"{name}.obj"
        if not path.exists():
            out.mkdir(parents=True, exist_ok=True)
            tmp = path.with_name(f"{name}.{os.getpid()}.tmp")
            tmp.write_text(object_mesh(source, root).export(file_type="obj"))
            os.replace(tmp, path)
    return out
