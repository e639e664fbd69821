"""Scenes: the `Scene` value, JSON files, randomisers and the MuJoCo model."""

from .spec import RobotPose, Scene, SceneError, SceneObject, Shelf, from_dict, load, save, validate

__all__ = ["RobotPose", "Scene", "SceneError", "SceneObject", "Shelf", "from_dict", "load", "save", "validate"]
