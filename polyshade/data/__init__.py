"""Files shipped inside the package: the bundled default mesh (made by meshes/make_meshes.py)."""
import os

DEFAULT_MESH = "icosphere3.obj"


def default_mesh_path():
    """Absolute path of the bundled default mesh: an icosphere of subdivision level 3 (1,280 triangles)."""
    return os.path.join(os.path.dirname(os.path.abspath(__file__)), DEFAULT_MESH)
