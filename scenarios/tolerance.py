"""The goal tolerance: how near a state must come to a goal to have reached it. One type from the
env config's ``goal_tolerance`` to the planners' settings and the compiled kernels."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class GoalTolerance:
    """Within ``distance`` m and ``heading`` rad of the goal, and ``speed`` m/s of its speed
    (None: at any speed)."""

    distance: float
    heading: float
    speed: float | None = None

    @classmethod
    def of(cls, value: GoalTolerance | dict | tuple | list | np.ndarray) -> GoalTolerance:
        """From the forms users give: a GoalTolerance, the env config's dict (distance, heading,
        speed), or a planner's (m, rad) or (m, rad, m/s) tuple, where a negative or nan speed is any."""
        if isinstance(value, GoalTolerance):
            return value
        if isinstance(value, dict):
            return cls(value["distance"], value["heading"], value.get("speed"))
        distance, heading, *speed = (float(v) if v is not None else None for v in value)
        any_speed = not speed or speed[0] is None or not speed[0] >= 0
        return cls(distance, heading, None if any_speed else speed[0])

    @property
    def pair(self) -> tuple[float, float]:
        """(m, rad): a planner setting's form."""
        return (self.distance, self.heading)

    def config(self) -> dict:
        """The env config's form."""
        return {"distance": self.distance, "heading": self.heading, "speed": self.speed}

    def array(self) -> np.ndarray:
        """The compiled kernels' form (``polamp_env.core.goal_reached``): a speed < 0 is any speed."""
        return np.array([self.distance, self.heading, -1.0 if self.speed is None else self.speed])


PLAN_TOLERANCE = GoalTolerance(0.5, math.pi / 18)  # a plan's success (the paper's: 0.5 m, 10 degrees)
TRAIN_TOLERANCE = GoalTolerance(0.3, math.pi / 18)  # an episode's success in the env by default
