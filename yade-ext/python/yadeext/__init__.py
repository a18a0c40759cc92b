"""yade-ext: a native DEM engine for calibrating bulk materials, checked against YADE.

The time loop runs in C++ (module ``_yadeext``); this package builds scenes, validates input,
runs with progress, writes checkpoints and VTK output. SI units throughout.

The package's folders are its layers (docs/architecture.md: diagram and import rules), listed from
the bottom up; each imports only layers listed above it (core and yade side by side, neither
importing the other; calibration and equipment likewise):

    (top level)   the foundation: util (atomic writes, TOML, number checks, JSON cleaning, the
                  progress line), models (the engine's model registry), _version
    description/  the backend-neutral scene description and its validation; what YADE can run of it;
                  reference scenes
    core/         the engine's Python face: Scene, errors, time step, VTK, meshes, the native runner
                  of a scene description
    yade/         the YADE backend (runs a description in YADE, in a subprocess)
    lab/          materials, size distributions, packing, rigs, staged runs, repose tests, angles,
                  measured data
    calibration/  study files, the model, surrogates, optimisation, analysis, reports, the run cache
    equipment/    equipment studies (empty for now)
    loop/         the residual loop and its synthetic data
    cli.py        the ``yadeext`` command; demo.py the former main job (entry points: any layer)

This module imports nothing heavy: the names below are loaded on first use, so ``import yadeext``
(e.g. inside YADE's interpreter, which must never load the compiled engine) stays cheap.
``yadeext.Scene``, ``yadeext.PhysicsError``, ``yadeext.vtk`` and the public modules the README and
docs name (``from yadeext import repose``) resolve to their layer's module.
"""
import importlib

from yadeext._version import __version__

# public name -> (module, attribute or None for the module itself)
_PUBLIC = {
    "Scene": ("yadeext.core.scene", "Scene"),
    "PhysicsError": ("yadeext.core.errors", "PhysicsError"),
}
_PUBLIC_MODULES = {
    "core": ("scene", "errors", "timestep", "analytic", "vtk", "mesh_io", "mesh_check", "geometry_primitives",
             "native_runner"),
    "description": ("scene_description", "yade_profile", "parity_scenes"),
    "yade": ("yade_runner",),
    "lab": ("materials", "psd", "packing", "rigs", "staged", "repose", "angle", "measurements"),
    "calibration": ("executor",),
    "loop": ("synthetic",),
}
for _layer, _names in _PUBLIC_MODULES.items():
    for _name in _names:
        _PUBLIC[_name] = ("yadeext.%s.%s" % (_layer, _name), None)
del _layer, _names, _name

__all__ = ["Scene", "PhysicsError", "vtk", "__version__"]


def __getattr__(name):
    try:
        module, attr = _PUBLIC[name]
    except KeyError:
        raise AttributeError("module 'yadeext' has no attribute %r" % name) from None
    value = importlib.import_module(module)
    if attr is not None:
        value = getattr(value, attr)
    globals()[name] = value  # later lookups skip this function
    return value


def __dir__():
    return sorted(set(globals()) | set(_PUBLIC))
