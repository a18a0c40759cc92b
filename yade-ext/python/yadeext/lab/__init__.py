"""lab: the laboratory tests, on either engine.

materials (material and pair cards), psd (size distributions), packing (fill clouds), rigs (the rig
table: one module per rig kind), staged (fill / act / settle runs), repose (repose-test files,
build, run, outputs), angle (angle of repose, bulk density), measurements (measured data).

May import: yadeext.core, yadeext.yade, yadeext.description, the foundation (yadeext.util,
yadeext.models, yadeext._version), the standard library and NumPy/SciPy/matplotlib. Nothing from
calibration, equipment or loop.
"""
