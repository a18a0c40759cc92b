"""description: the backend-neutral scene description ("one description, two engines").

scene_description (the format and its one validation pass; UnsupportedPhysicsError),
yade_profile (what YADE can run of it: the parity contract both backends share), parity_scenes
(the reference scenes both engines run).

May import: the foundation (yadeext.util, yadeext.models, yadeext._version) and the standard
library. Nothing from core, yade, lab, calibration, equipment or loop: a description knows no engine.
"""
