"""The error of a mesh that cannot become an object: apart from `mesh_objects`, so the sets that
feed it their meshes (`pybullet_objects`) raise it without importing the builder."""


class MeshObjectError(ValueError):
    """A mesh file (or folder) that cannot become an object set; the message names the file."""
