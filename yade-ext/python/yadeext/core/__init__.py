"""core: the native engine's Python face.

scene (Scene: set-up, validation of its arguments, runs, state, checkpoints), errors (PhysicsError),
timestep (the dashpots' stable time step), analytic (closed-form contact mechanics), vtk (VTK
output), mesh_io / mesh_check / geometry_primitives (wall meshes), native_runner (a scene
description run on this engine).

May import: yadeext.description, the foundation (yadeext.util, yadeext.models, yadeext._version),
the compiled modules (yadeext._yadeext, yadeext._meshcheck), the standard library and
NumPy/SciPy/VTK/meshio. Nothing from yade, lab, calibration, equipment or loop.
"""
