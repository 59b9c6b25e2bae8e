"""Character rigs: the rig file format and loaders for MakeHuman ``.mhskel`` and glTF skins."""

from .format import REQUIRED_DRIVES, SENSOR_POINTS, Landmark, Rig, load_rig

__all__ = ["Landmark", "REQUIRED_DRIVES", "Rig", "SENSOR_POINTS", "load_rig"]
