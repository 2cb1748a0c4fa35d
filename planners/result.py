"""What a planner returns: the timed trajectory, the metrics of the paper's tables, the tree.

A trajectory is an ``(n, 8)`` array of rows (t, x, y, theta, v, gamma, a, omega): the state at
time t and the controls held from t to the next row (the last row's controls are zero).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from planners.steer import Segment
from planners.verify import STOP_SPEED

COLUMNS = ("t", "x", "y", "theta", "v", "gamma", "a", "omega")


def stitch(segments: list[Segment], dt: float) -> np.ndarray:
    """The trajectory driven along ``segments`` (each starting where the previous one ends)."""
    if not segments:
        return np.zeros((0, len(COLUMNS)))
    first = segments[0].first_step
    states = [segments[0].states[:1]] + [s.states[1:] for s in segments]
    controls = [s.controls for s in segments] + [np.zeros((1, 2))]
    states, controls = np.concatenate(states), np.concatenate(controls)
    t = (first + np.arange(len(states))) * dt
    return np.column_stack([t, states, controls])


def gear_changes(trajectory: np.ndarray) -> int:
    """How often the car changes between forward and reverse gear: the sign changes of v from
    one moving row (|v| > the verifier's stop speed) to the next, the stops between skipped."""
    v = trajectory[:, 4] if len(trajectory) else np.zeros(0)
    moving = np.sign(v[np.abs(v) > STOP_SPEED])
    return int(np.count_nonzero(moving[1:] != moving[:-1]))


@dataclass
class PlanResult:
    """One query's outcome. ``samples`` counts the states the planner generated (RRT: random
    samples; A*: primitive end states), None where the paper reports none (RRTX-Dubins);
    ``rollouts`` counts the candidates RL-Steer drove."""

    planner: str
    success: bool
    trajectory: np.ndarray
    time_to_reach: float | None
    samples: int | None
    rollouts: int
    runtime: float
    message: str = ""
    tree: list[np.ndarray] = field(default_factory=list, repr=False)  # every edge's (x, y) path, for figures
    verification: list[str] = field(default_factory=list)

    def metrics(self) -> dict:
        return {"planner": self.planner, "success": self.success, "time_to_reach_s": self.time_to_reach,
                "samples": self.samples, "rollouts": self.rollouts, "runtime_s": round(self.runtime, 4),
                "trajectory_steps": max(len(self.trajectory) - 1, 0), "gear_changes": gear_changes(self.trajectory),
                "message": self.message}

    def to_json(self, problem, path: str | Path | None = None) -> dict:
        """The plan, the scene's static boxes (and polygons, if any) and every NPC's pose at the
        trajectory's time stamps."""
        traj = self.trajectory
        steps = np.rint(traj[:, 0] / problem.dt).astype(np.int64) if len(traj) else np.zeros(0, dtype=np.int64)
        npcs = problem.npc_poses_at_steps(steps) if len(problem.npcs) else np.zeros((0, len(steps), 3))
        car = problem.car
        record = {
            "metrics": self.metrics(),
            "columns": list(COLUMNS),
            "trajectory": np.round(traj, 6).tolist(),
            "scene": {"name": problem.scene.name, "size": list(problem.size),
                      "boxes": problem.scene.box_array().round(6).tolist(),
                      "box_columns": ["x", "y", "theta", "length", "width"],
                      **({"polygons": [p.points.round(6).tolist() for p in problem.scene.polygons]}
                         if problem.scene.polygons else {})},
            "start": problem.start.tolist(), "goal": problem.goal.tolist(),
            "car": {"length": car.length, "width": car.width, "wheelbase": car.wheelbase,
                    "rear_overhang": car.rear_overhang, "pose": "trajectory rows are rear-axle states"},
            "limits": {"a_max": problem.limits.a_max, "omega_max": problem.limits.omega_max,
                       "v_min": problem.limits.v_min, "v_max": problem.limits.v_max,
                       "gamma_max": problem.limits.gamma_max, "dt": problem.dt},
            "npc_poses": {"columns": ["x", "y", "theta"], "pose": "body centre, at each trajectory row's t",
                          "poses": np.round(npcs, 6).tolist()},
            "verification": self.verification,
        }
        if path is not None:
            Path(path).write_text(json.dumps(record) + "\n")
        return record
