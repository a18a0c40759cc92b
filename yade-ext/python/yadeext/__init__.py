"""yade-ext: a native DEM engine for calibrating bulk materials, checked against YADE.

The time loop runs in C++ (module ``_yadeext``); this package builds scenes, validates input,
runs with progress, writes checkpoints and VTK output. SI units throughout.
"""
from ._version import __version__
from .errors import PhysicsError
from .scene import Scene
from . import vtk

__all__ = ["Scene", "PhysicsError", "vtk", "__version__"]
