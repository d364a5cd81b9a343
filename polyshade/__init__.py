"""polyshade: a CPU scanline renderer of polygon meshes with the classic shading methods.

    import polyshade
    mesh = polyshade.load_mesh("model.obj")          # loading and normals done once
    scene = polyshade.load_scene({"mode": "phong", "width": 512, "height": 512})
    image = polyshade.render(mesh, scene)            # (H, W, 3) uint8
    polyshade.write_image("model.png", image)

The rendering contract is SPEC.md (camera, fill rule, clipping, normals, illumination, output).
Heavy modules (numpy, numba) load on first use, so importing polyshade is cheap.
"""
from importlib import import_module

__version__ = "0.1.0"

_EXPORTS = {
    "load_mesh": "mesh", "Mesh": "mesh",
    "ShadingMesh": "normals",
    "load_scene": "scene", "Scene": "scene", "Camera": "scene", "Light": "scene", "Material": "scene",
    "resolve_camera": "scene",
    "render": "pipeline", "render_frame": "pipeline", "Frame": "pipeline",
    "write_image": "image",
    "default_mesh_path": "data",
    "PolyshadeError": "errors", "SceneError": "errors", "SceneFileError": "errors",
    "MeshError": "errors", "OutputError": "errors", "ImageFileError": "errors",
}

__all__ = sorted(_EXPORTS) + ["__version__"]


def __getattr__(name):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'polyshade' has no attribute {name!r}")
    value = getattr(import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


def __dir__():
    return __all__
