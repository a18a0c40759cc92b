"""equipment: equipment studies (chutes, transfer points, ...) on calibrated materials.

Empty for now: the equipment issues add their geometry and runs here. An equipment geometry that is
measured like a rig registers in the rig table (yadeext.lab.rigs, docs/adding_a_rig.md).

May import: yadeext.lab and everything lab may import. Nothing from calibration or loop.
"""
