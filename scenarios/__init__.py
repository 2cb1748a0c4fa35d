"""Maps, task sets and moving-car scripts of POLAMP, as data. Imports nothing of ours."""

from scenarios.kinematics import CarShape, VehicleLimits
from scenarios.scene import Box, NPCScript, Scene, Task

__all__ = ["Box", "CarShape", "NPCScript", "Scene", "Task", "VehicleLimits"]
