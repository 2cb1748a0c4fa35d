"""Seeing a plan: a PNG of the search tree and the path, and a video of the plan driven
among the moving cars in the pymunk simulator (which also replays it as a check)."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np

from planners.problem import Problem
from planners.result import PlanResult
from scenarios.tolerance import PLAN_TOLERANCE, GoalTolerance


def plot_plan(problem: Problem, result: PlanResult, path: str | Path, npc_horizon: float | None = None) -> Path:
    """The map, the NPCs' paths over the plan's duration, the tree (thin) and the plan (thick)."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    from matplotlib.patches import Polygon as Patch

    from scenarios.kinematics import box_corners, footprint

    w, h = problem.size
    fig, ax = plt.subplots(figsize=(10, 10 * h / w + 0.6))
    ax.add_patch(Patch([(0, 0), (w, 0), (w, h), (0, h)], closed=True, fill=False, lw=1.5, ec="k"))
    for b in problem.scene.boxes:
        ax.add_patch(Patch(box_corners(b.x, b.y, b.theta, b.length, b.width), closed=True, fc="0.6", ec="0.3"))
    for polygon in problem.scene.polygons:
        ax.add_patch(Patch(polygon.points, closed=True, fc="0.6", ec="0.3"))
    horizon = npc_horizon if npc_horizon is not None else (result.time_to_reach or 30.0)
    steps = np.arange(0, int(horizon / problem.dt) + 1)
    if len(problem.npcs):
        poses = problem.npc_poses_at_steps(steps)
        for track in poses:
            ax.plot(track[:, 0], track[:, 1], lw=0.6, color="tab:blue", alpha=0.5)
            ax.add_patch(Patch(box_corners(*track[0], problem.car.length, problem.car.width), closed=True,
                               fc="tab:blue", alpha=0.4))
    for edge in result.tree:
        ax.plot(edge[:, 0], edge[:, 1], lw=0.5, color="tab:orange", alpha=0.7)
    if result.success:
        ax.plot(result.trajectory[:, 1], result.trajectory[:, 2], lw=2.2, color="tab:purple", label="plan")
    for pose, colour in ((problem.start, "tab:green"), (problem.goal, "tab:red")):
        ax.add_patch(Patch(footprint(pose, problem.car), closed=True, fc=colour, alpha=0.5, ec=colour))
        ax.arrow(pose[0], pose[1], 2 * np.cos(pose[2]), 2 * np.sin(pose[2]), width=0.15, color=colour)
    ax.set_xlim(-1, w + 1)
    ax.set_ylim(-1, h + 1)
    ax.set_aspect("equal")
    m = result.metrics()
    ttr = "-" if m["time_to_reach_s"] is None else f"{m['time_to_reach_s']:.1f} s"
    samples = "-" if m["samples"] is None else m["samples"]  # RRTX-Dubins reports none
    ax.set_title(f"{problem.scene.name}, {len(problem.npcs)} NPCs, {m['planner']}: "
                 f"{'success' if m['success'] else 'no plan'}, TTR {ttr}, {samples} samples, "
                 f"{m['runtime_s']:.2f} s", fontsize=9)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def replay(problem: Problem, result: PlanResult, video: str | Path | None = None,
           screen: tuple[int, int] = (960, 576), tolerance: tuple[float, float] = PLAN_TOLERANCE.pair) -> dict:
    """Drive the plan's controls in ``polamp-parking-v0`` (pymunk collision, the scene's NPCs),
    optionally saving the frames as a video; returns how the episode ended. ``tolerance``: the
    goal's (m, rad) the plan was made for (RRT-DWA's takes any heading)."""
    import polamp_env  # noqa: F401  (registers the env)
    from polamp_env.video import save_video

    if not result.success:
        raise ValueError("there is no plan to replay: the planner did not succeed")
    traj = result.trajectory
    limits = problem.limits
    config = {**problem.env_config, "start": problem.start.tolist(), "goal": problem.goal.tolist(),
              "npcs": [{"state": n.state.tolist(), "controls": n.controls.tolist()} for n in problem.npcs],
              "control_period": problem.scene.control_period, "max_steps": len(traj) - 1,
              "goal_tolerance": GoalTolerance.of(tolerance[:2]).config(),
              "screen_width": screen[0], "screen_height": screen[1], "show_lidar": False}
    env = gym.make("polamp-parking-v0", render_mode="rgb_array" if video else None, config=config)
    env.reset(seed=0)
    env.unwrapped.planned_path = traj[:, 1:3].tolist()
    frames = [env.render()] if video else []
    info, steps = {"is_success": False, "is_collision": False}, 0
    worst = 0.0
    for row in range(len(traj) - 1):
        action = traj[row, 6:8] / np.array([limits.a_max, limits.omega_max])
        _, _, terminated, truncated, info = env.step(action)
        steps += 1
        worst = max(worst, float(np.abs(env.unwrapped.state[:3] - traj[row + 1, 1:4]).max()))
        if video:
            frames.append(env.render())
        if terminated or truncated:
            break
    env.close()
    summary = {"steps": steps, "is_success": bool(info["is_success"]), "is_collision": bool(info["is_collision"]),
               "largest_state_difference": worst}
    if video:
        summary["video"] = str(save_video(frames, video, fps=1 / problem.dt))
    return summary
